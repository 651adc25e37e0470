// PyTorch parity of the convolution family: Conv1d (zeros / reflect padding, stride, no bias), ReflectionPad1d,
// AvgPool1d, nearest Upsample, and FreeMo's Audio2Pose stack composed of them, against the goldens of
// tests/reference/make_goldens.py (float and double; tolerance rule in tests/golden_util.hpp).
#include <doctest/doctest.h>

#include "freemo/nn/activation.hpp"
#include "freemo/nn/conv1d.hpp"
#include "freemo/nn/dropout.hpp"
#include "freemo/nn/model.hpp"
#include "freemo/nn/pad.hpp"
#include "freemo/nn/pool.hpp"
#include "freemo/nn/sequential.hpp"
#include "freemo/nn/upsample.hpp"
#include "golden_util.hpp"

// Everything below is in its own namespace: tests/CMakeLists.txt compiles this file together with others as
// one translation unit, where file-local names of different files must not meet.
namespace test_parity_conv {

using namespace freemo;
using namespace freemo::nn;
using freemo::golden::check_layer_case;

TEST_CASE_TEMPLATE("parity: Conv1d matches torch.nn.Conv1d", T, float, double) {
  check_layer_case<Conv1d<5, 6, 3, 1, 1, PadMode::zeros, T>>("conv1d_zeros");
  check_layer_case<Conv1d<5, 6, 5, 1, 2, PadMode::reflect, T>>("conv1d_reflect");
  check_layer_case<Conv1d<4, 6, 4, 2, 1, PadMode::zeros, T>>("conv1d_stride2");
  check_layer_case<Conv1d<5, 7, 7, 1, 0, PadMode::zeros, T>>("conv1d_k7");
  check_layer_case<Conv1d<4, 5, 3, 1, 1, PadMode::zeros, T, false>>("conv1d_nobias");
}

TEST_CASE_TEMPLATE("parity: ReflectionPad1d matches torch.nn.ReflectionPad1d", T, float, double) {
  check_layer_case<ReflectionPad1d<3, 3, T>>("reflection_pad1d");
  check_layer_case<ReflectionPad1d<2, 1, T>>("reflection_pad1d_2_1");
}

TEST_CASE_TEMPLATE("parity: AvgPool1d matches torch.nn.AvgPool1d (odd length, padding)", T, float, double) {
  check_layer_case<AvgPool1d<2, 2, 0, T>>("avg_pool1d");
  check_layer_case<AvgPool1d<3, 2, 1, T>>("avg_pool1d_pad");
}

TEST_CASE_TEMPLATE("parity: nearest Upsample matches torch.nn.Upsample", T, float, double) {
  check_layer_case<UpsampleBy<2, T>>("upsample_by2");
  check_layer_case<UpsampleTo<25, T>>("upsample_to25");  // 40 -> 25
  check_layer_case<UpsampleTo<7, T>>("upsample_to7");    // 10 -> 7
}

// FreeMo's Audio2Pose (official Oct-2021 nets/audio2pose.py) at small widths, laid out as the flat nn.Sequential of
// make_goldens.py `audio2pose_small`, so the state_dict names ("1.weight", ..., "24.bias") are the same.
template <class T>
using Audio2PoseSmall =
    Sequential<ReflectionPad1d<2, 2, T>, Conv1d<4, 6, 7, 1, 0, PadMode::zeros, T>, LeakyReLU<T>, AvgPool1d<2, 2, 0, T>,
               ReflectionPad1d<2, 2, T>, Conv1d<6, 8, 7, 1, 0, PadMode::zeros, T>, LeakyReLU<T>, AvgPool1d<2, 2, 0, T>,
               ReflectionPad1d<2, 2, T>, Conv1d<8, 8, 7, 1, 0, PadMode::zeros, T>, LeakyReLU<T>, AvgPool1d<2, 2, 0, T>,
               UpsampleBy<2, T>, ReflectionPad1d<3, 3, T>, Conv1d<8, 8, 7, 1, 0, PadMode::zeros, T>, Dropout<T>,
               LeakyReLU<T>, UpsampleBy<2, T>, ReflectionPad1d<3, 3, T>, Conv1d<8, 6, 7, 1, 0, PadMode::zeros, T>,
               Dropout<T>, LeakyReLU<T>, UpsampleTo<25, T>, ReflectionPad1d<3, 3, T>,
               Conv1d<6, 5, 7, 1, 0, PadMode::zeros, T>>;

template <class T>
Audio2PoseSmall<T> make_audio2pose_small() {
  using Net = Audio2PoseSmall<T>;
  Net net;
  const LeakyReLU<T> lrelu{T(0.2)};
  std::get<2>(net.layers) = lrelu;
  std::get<6>(net.layers) = lrelu;
  std::get<10>(net.layers) = lrelu;
  std::get<16>(net.layers) = lrelu;
  std::get<21>(net.layers) = lrelu;
  std::get<15>(net.layers) = Dropout<T>{T(0.2), true};
  std::get<20>(net.layers) = Dropout<T>{T(0.2), true};
  return net;
}

TEST_CASE_TEMPLATE("parity: FreeMo's Audio2Pose stack (small widths) matches torch in eval mode", T, float, double) {
  const auto net = make_audio2pose_small<T>();
  static_assert(Audio2PoseSmall<T>::size == 25);
  check_layer_case("audio2pose_small", net);  // eval mode: Dropout(0.2) is the identity, as in torch
}

}  // namespace test_parity_conv
