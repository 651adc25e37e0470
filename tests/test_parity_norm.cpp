// PyTorch parity of LayerNorm, BatchNorm1d (training mode with the running-statistics update, and eval mode, for
// (B, C) and (B, C, L)) and Dropout's identity cases, against the goldens of tests/reference/make_goldens.py
// (float and double; tolerance rule in tests/golden_util.hpp).
#include <doctest/doctest.h>

#include "freemo/nn/dropout.hpp"
#include "freemo/nn/model.hpp"
#include "freemo/nn/norm.hpp"
#include "golden_util.hpp"

// Everything below is in its own namespace: tests/CMakeLists.txt compiles this file together with others as
// one translation unit, where file-local names of different files must not meet.
namespace test_parity_norm {

using namespace freemo;
using namespace freemo::nn;
using freemo::golden::check_layer_case;

TEST_CASE_TEMPLATE("parity: LayerNorm matches torch.nn.LayerNorm (eps 1e-5)", T, float, double) {
  check_layer_case<LayerNorm<8, T>>("layer_norm");
  check_layer_case<LayerNorm<6, T>>("layer_norm_3d");
}

TEST_CASE_TEMPLATE("parity: BatchNorm1d in training mode matches torch, running statistics included", T, float,
                   double) {
  // Model::train_forward in training mode: batch statistics, buffers updated with momentum 0.1 (unbiased variance).
  check_layer_case<BatchNorm1d<5, T>>("batch_norm_train_2d", {}, true);
  check_layer_case<BatchNorm1d<5, T>>("batch_norm_train_3d", {}, true);
}

TEST_CASE_TEMPLATE("parity: BatchNorm1d in eval mode matches torch (running statistics, unchanged)", T, float,
                   double) {
  check_layer_case<BatchNorm1d<5, T>>("batch_norm_eval_2d");
  check_layer_case<BatchNorm1d<5, T>>("batch_norm_eval_3d");
}

TEST_CASE_TEMPLATE("parity: Dropout is the identity where torch's is (eval mode, p = 0, disabled)", T, float,
                   double) {
  check_layer_case("dropout_eval", Dropout<T>{T(0.2), true}, false);
  check_layer_case("dropout_eval", Dropout<T>{T(0.2), false}, true);  // disabled: identity in training mode too
  check_layer_case("dropout_p0_train", Dropout<T>{T(0), true}, true);
}

}  // namespace test_parity_norm
