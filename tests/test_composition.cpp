// Sequential, Residual and ResBlock: names, offsets, shapes and exact gradients.
#include <doctest/doctest.h>

#include <type_traits>

#include "freemo/nn/activation.hpp"
#include "freemo/nn/gradcheck.hpp"
#include "freemo/nn/linear.hpp"
#include "freemo/nn/model.hpp"
#include "freemo/nn/residual.hpp"
#include "freemo/nn/sequential.hpp"

// Everything below is in its own namespace: tests/CMakeLists.txt compiles this file together with others as
// one translation unit, where file-local names of different files must not meet.
namespace test_composition {

using namespace freemo;
using namespace freemo::nn;

TEST_CASE("Sequential lays parameters out contiguously with torch.nn.Sequential names") {
  using Net = Sequential<Linear<3, 4, double>, ReLU<double>, Linear<4, 2, double>>;
  static_assert(Net::parameter_count == 3 * 4 + 4 + 4 * 2 + 2);
  static_assert(Net::param_offsets[2] == 16);
  Model<Net> model(Net{}, 7);
  const auto& t = model.table();
  REQUIRE(t.parameters.size() == 4);
  CHECK(t.parameters[0].name == "0.weight");
  CHECK(t.parameters[0].shape == Shape{4, 3});
  CHECK(t.parameters[1].name == "0.bias");
  CHECK(t.parameters[1].offset == 12);
  CHECK(t.parameters[2].name == "2.weight");
  CHECK(t.parameters[2].offset == 16);
  CHECK(t.parameters[3].name == "2.bias");
  CHECK(model.parameter("2.bias").values.size() == 2);
  CHECK_THROWS_AS((void)model.parameter("1.weight"), value_error);
  CHECK(Model<Net>::type_name() == "Sequential<Linear<3,4>,ReLU,Linear<4,2>>");
}

TEST_CASE("Sequential and Residual pass central-difference gradient checks") {
  using Net = Sequential<Linear<5, 6, double>, Tanh<double>, Linear<6, 3, double>, Sigmoid<double>>;
  auto r = gradcheck(Net{}, {4, 5});
  INFO(r);
  CHECK(r.passed);
  CHECK(r.checked == 4 * 5 + Net::parameter_count);

  using Res = Residual<Sequential<Linear<4, 4, double>, Tanh<double>>>;
  auto r2 = gradcheck(Res{}, {3, 4});
  INFO(r2);
  CHECK(r2.passed);
}

TEST_CASE("ResBlock matches its definition and its gradients") {
  using Block = ResBlock<6, 8, double>;
  static_assert(Block::parameter_count == (6 * 4 + 4) + (4 * 4 + 4) + (4 * 8 + 8) + (6 * 8 + 8));
  Model<Block> model(Block{}, 3);
  const auto& t = model.table();
  REQUIRE(t.parameters.size() == 8);
  CHECK(t.parameters[0].name == "body.0.weight");
  CHECK(t.parameters[4].name == "body.4.weight");
  CHECK(t.parameters[6].name == "shortcut.0.weight");

  // y = ReLU(L3 ReLU(L2 ReLU(L1 x))) + ReLU(Ls x), computed here by hand with Eigen.
  Tensor<double> x = Tensor<double>::from_shape({2, 6});
  Rng rng(5);
  for (auto& v : x) v = rng.normal();
  Tensor<double> y;
  workspace_t<Block> ws;
  model.forward({}, x, y, ws);
  auto lin = [&](const char* name, const RowMatrix<double>& in) {
    std::string n(name);
    auto W = model.parameter(n + ".weight");
    auto b = model.parameter(n + ".bias");
    const auto rows = static_cast<Eigen::Index>(W.info->shape[0]), cols = static_cast<Eigen::Index>(W.info->shape[1]);
    ConstMatrixMap<double> Wm(W.values.data(), rows, cols);
    RowMatrix<double> out = in * Wm.transpose();
    out.rowwise() += ConstVectorMap<double>(b.values.data(), rows).transpose();
    return RowMatrix<double>(out.cwiseMax(0.0));
  };
  RowMatrix<double> X = as_matrix(x);
  RowMatrix<double> expected = lin("body.4", lin("body.2", lin("body.0", X))) + lin("shortcut.0", X);
  CHECK((as_matrix(y) - expected).cwiseAbs().maxCoeff() < 1e-12);

  auto r = gradcheck(Block{}, {3, 6});
  INFO(r);
  CHECK(r.passed);
}

TEST_CASE("composed types are flat and not polymorphic") {
  CHECK_FALSE(std::is_polymorphic_v<ResBlock<8, 8>>);
  CHECK_FALSE(std::is_polymorphic_v<Model<ResBlock<8, 8>>>);
  CHECK(Layer<ResBlock<8, 8>>);
}

TEST_CASE("shape mismatches name the layer and both shapes") {
  Model<Linear<3, 2>> model;
  Tensor<float> x = Tensor<float>::from_shape({4, 5});
  Tensor<float> y;
  NoWorkspace ws;
  try {
    model.forward({}, x, y, ws);
    FAIL("no shape_error");
  } catch (const shape_error& e) {
    const std::string msg = e.what();
    CHECK(msg.find("Linear<3,2>") != std::string::npos);
    CHECK(msg.find("(4, 5)") != std::string::npos);
    CHECK(msg.find("(..., 3)") != std::string::npos);
  }
}

}  // namespace test_composition
