// The user-written layer of docs/layers-and-models.md composes with the kit's layers and passes the gradient check.
#include <doctest/doctest.h>

#include <xtensor/xmath.hpp>

#include "freemo/nn/activation.hpp"
#include "freemo/nn/gradcheck.hpp"
#include "freemo/nn/linear.hpp"
#include "freemo/nn/model.hpp"
#include "freemo/nn/sequential.hpp"

// Everything below is in its own namespace: tests/CMakeLists.txt compiles this file together with others as
// one translation unit, where file-local names of different files must not meet.
namespace test_user_layer {

template <class T>
struct Scale {  // y = a * x, one trainable scalar
  using scalar_type = T;
  using workspace_type = freemo::nn::NoWorkspace;
  static constexpr std::size_t parameter_count = 1;
  void describe(freemo::nn::ParameterTable& t, const freemo::nn::Scope& s) const { s.add_parameter(t, "a", {1}, 0); }
  void initialize(T* p, T*, freemo::Rng&) const { p[0] = T(1); }
  void forward(const freemo::nn::Context&, freemo::nn::Weights<T> w, const freemo::Tensor<T>& x, freemo::Tensor<T>& y,
               workspace_type&) const {
    y = w.params[0] * x;
  }
  void backward(freemo::nn::Weights<T> w, T* g, const freemo::Tensor<T>& x, const freemo::Tensor<T>&,
                const freemo::Tensor<T>& gy, freemo::Tensor<T>* gx, workspace_type&) const {
    g[0] += xt::sum(gy * x)();
    if (gx) *gx = w.params[0] * gy;
  }
};

TEST_CASE("a user-written layer satisfies the contract, composes and is named") {
  using namespace freemo::nn;
  static_assert(Layer<Scale<float>>);
  using Net = Sequential<Linear<3, 4, double>, Scale<double>, Tanh<double>>;
  Model<Net> model;
  REQUIRE(model.table().parameters.size() == 3);
  CHECK(model.table().parameters[2].name == "1.a");
  CHECK(model.parameter("1.a").values[0] == 1.0);
  CHECK(Model<Net>::type_name() == "Sequential<Linear<3,4>,custom,Tanh>");
  auto r = gradcheck(Net{}, {2, 3});
  INFO(r);
  CHECK(r.passed);
}

TEST_CASE("the gradient check catches a wrong backward") {
  struct WrongScale : Scale<double> {
    void backward(freemo::nn::Weights<double> w, double* g, const freemo::Tensor<double>& x,
                  const freemo::Tensor<double>&, const freemo::Tensor<double>& gy, freemo::Tensor<double>* gx,
                  freemo::nn::NoWorkspace&) const {
      g[0] += 0.5 * xt::sum(gy * x)();  // half the true gradient
      if (gx) *gx = w.params[0] * gy;
    }
  };
  auto r = freemo::nn::gradcheck(WrongScale{}, {2, 3});
  CHECK_FALSE(r.passed);
  CHECK(r.worst.find("a[0]") != std::string::npos);
}

}  // namespace test_user_layer
