// A trained model is const and is called from several threads at once, each with its own workspace: the results
// must be bitwise those of one thread, and the model's memory must not change.
#include <doctest/doctest.h>

#include <thread>
#include <vector>

#include "freemo/nn/activation.hpp"
#include "freemo/nn/linear.hpp"
#include "freemo/nn/lstm.hpp"
#include "freemo/nn/model.hpp"
#include "freemo/nn/residual.hpp"
#include "freemo/nn/sequential.hpp"

// Everything below is in its own namespace: tests/CMakeLists.txt compiles this file together with others as
// one translation unit, where file-local names of different files must not meet.
namespace test_threads {

using namespace freemo;
using namespace freemo::nn;

namespace {
template <class Net>
void check_concurrent_calls(const Shape& input_shape) {
  const Model<Net> model(Net{}, 11);
  const std::vector<float> params_before(model.parameters().begin(), model.parameters().end());
  constexpr int threads = 4, calls = 8;

  std::vector<Tensor<float>> inputs, expected;
  Rng rng(3);
  for (int k = 0; k < threads; ++k) {
    Tensor<float> x = Tensor<float>::from_shape(input_shape);
    for (auto& v : x) v = static_cast<float>(rng.normal());
    Tensor<float> y;
    workspace_t<Net> ws;
    model.forward({}, x, y, ws);
    inputs.push_back(x);
    expected.push_back(y);
  }

  std::vector<int> mismatches(threads, 0);
  std::vector<std::thread> pool;
  for (int k = 0; k < threads; ++k)
    pool.emplace_back([&, k] {
      workspace_t<Net> ws;  // one workspace per thread; the model is shared
      Tensor<float> y;
      for (int c = 0; c < calls; ++c) {
        const int which = (k + c) % threads;
        model.forward({}, inputs[which], y, ws);
        if (!(y == expected[which])) ++mismatches[k];
      }
    });
  for (auto& t : pool) t.join();
  for (int k = 0; k < threads; ++k) CHECK(mismatches[k] == 0);
  CHECK(std::equal(params_before.begin(), params_before.end(), model.parameters().begin()));
}
}  // namespace

TEST_CASE("a const ResBlock network is shared by threads") {
  check_concurrent_calls<Sequential<ResBlock<32, 64>, Linear<64, 16>>>({8, 32});
}

TEST_CASE("a const LSTM is shared by threads") {
  check_concurrent_calls<LSTM<12, 24>>({7, 5, 12});
}

}  // namespace test_threads
