// PyTorch parity of the dense layers: Linear, the activations and FreeMo's ResBlock, against the goldens of
// tests/reference/make_goldens.py (float and double; tolerance rule in tests/golden_util.hpp).
#include <doctest/doctest.h>

#include "freemo/nn/activation.hpp"
#include "freemo/nn/linear.hpp"
#include "freemo/nn/model.hpp"
#include "freemo/nn/residual.hpp"
#include "golden_util.hpp"

// Everything below is in its own namespace: tests/CMakeLists.txt compiles this file together with others as
// one translation unit, where file-local names of different files must not meet.
namespace test_parity_dense {

using namespace freemo;
using namespace freemo::nn;
using freemo::golden::check_layer_case;

TEST_CASE_TEMPLATE("parity: Linear matches torch.nn.Linear", T, float, double) {
  check_layer_case<Linear<7, 5, T>>("linear");
  check_layer_case<Linear<6, 4, T>>("linear_3d");
}

TEST_CASE_TEMPLATE("parity: activations match torch.nn (including the derivative at 0)", T, float, double) {
  check_layer_case<ReLU<T>>("relu");
  check_layer_case<LeakyReLU<T>>("leaky_relu");  // PyTorch's default slope 0.01
  check_layer_case("leaky_relu_0.2", LeakyReLU<T>{T(0.2)});
  check_layer_case<Tanh<T>>("tanh");
  check_layer_case<Sigmoid<T>>("sigmoid");
}

TEST_CASE_TEMPLATE("parity: ResBlock matches the torch module with the same state_dict names", T, float, double) {
  check_layer_case<ResBlock<6, 8, T>>("resblock");
}

TEST_CASE("parity: a missing golden file fails with its name") {
  try {
    (void)golden::load_double("linear", "no_such_file");
    FAIL("no exception for a missing golden file");
  } catch (const std::runtime_error& e) {
    const std::string msg = e.what();
    CHECK(msg.find("no_such_file.npy") != std::string::npos);
    CHECK(msg.find("missing golden file") != std::string::npos);
  }
}

TEST_CASE("parity: the tolerance rule rejects a wrong element and accepts rounding") {
  const Tensor<double> g = {1.0, -2.0, 1e-9};
  const Tensor<double> close = {1.0 + 1e-11, -2.0, 1e-9 + 1e-11};  // within 1e-10 * (|g| + 2)
  CHECK(golden::compare("close", close, g, 1e-10).ok);
  const Tensor<double> off = {1.0, -2.0 * (1 + 1e-8), 1e-9};
  const auto c = golden::compare("off", off, g, 1e-10);
  CHECK_FALSE(c.ok);
  CHECK(c.message.find("[1]") != std::string::npos);
  const Tensor<double> nan = {1.0, std::nan(""), 1e-9};
  CHECK_FALSE(golden::compare("nan", nan, g, 1e-5).ok);
  const Tensor<double> wrong_shape = {{1.0, -2.0, 1e-9}};
  CHECK_FALSE(golden::compare("shape", wrong_shape, g, 1e-5).ok);
}

}  // namespace test_parity_dense
