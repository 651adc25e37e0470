// ReflectionPad1d, AvgPool1d and Upsample1d: forward on known sequences, PyTorch's nearest-neighbour index rule,
// gradient checks and shape errors.
#include <doctest/doctest.h>

#include <string>
#include <vector>

#include "freemo/nn/gradcheck.hpp"
#include "freemo/nn/pad.hpp"
#include "freemo/nn/pool.hpp"
#include "freemo/nn/upsample.hpp"

// Everything below is in its own namespace: tests/CMakeLists.txt compiles this file together with others as
// one translation unit, where file-local names of different files must not meet.
namespace test_resample {

using namespace freemo;
using namespace freemo::nn;

namespace {

/// (batch, channels, length) tensor whose row r holds values[...] + 100 * r, so rows are distinguishable.
Tensor<double> rows_of(std::size_t batch, std::size_t channels, const std::vector<double>& values) {
  Tensor<double> t = Tensor<double>::from_shape({batch, channels, values.size()});
  for (std::size_t r = 0; r < batch * channels; ++r)
    for (std::size_t i = 0; i < values.size(); ++i) t.data()[r * values.size() + i] = values[i] + 100.0 * double(r);
  return t;
}

template <class L>
Tensor<double> run(const Tensor<double>& x) {
  Tensor<double> y;
  workspace_t<L> ws;
  L{}.forward({}, {}, x, y, ws);
  return y;
}

template <class L>
void check_rows(const Tensor<double>& y, std::size_t rows, const std::vector<double>& expected) {
  REQUIRE(y.dimension() == 3);
  REQUIRE(y.shape()[2] == expected.size());
  REQUIRE(y.shape()[0] * y.shape()[1] == rows);
  for (std::size_t r = 0; r < rows; ++r)
    for (std::size_t i = 0; i < expected.size(); ++i) {
      INFO(L::type_name() << " row " << r << " index " << i);
      CHECK(y.data()[r * expected.size() + i] == doctest::Approx(expected[i] + 100.0 * double(r)));
    }
}

template <class L>
void check_gradients(const Shape& shape) {
  auto r = gradcheck(L{}, shape);
  INFO(L::type_name() << " " << shape_string(shape) << ": " << r);
  CHECK(r.passed);
  CHECK(r.checked == element_count(shape));
}

template <class L>
std::string shape_message(const Shape& shape) {
  try {
    (void)run<L>(Tensor<double>::from_shape(shape));
  } catch (const shape_error& e) {
    return e.what();
  }
  return "no shape_error";
}

}  // namespace

TEST_CASE("ReflectionPad1d mirrors without repeating the edge") {
  const auto x = rows_of(2, 3, {1, 2, 3, 4});
  check_rows<ReflectionPad1d<2, 2, double>>(run<ReflectionPad1d<2, 2, double>>(x), 6, {3, 2, 1, 2, 3, 4, 3, 2});
  check_rows<ReflectionPad1d<1, 3, double>>(run<ReflectionPad1d<1, 3, double>>(x), 6, {2, 1, 2, 3, 4, 3, 2, 1});
  check_rows<ReflectionPad1d<0, 1, double>>(run<ReflectionPad1d<0, 1, double>>(x), 6, {1, 2, 3, 4, 3});
  check_rows<ReflectionPad1d<3, 3, double>>(run<ReflectionPad1d<3, 3, double>>(x), 6,
                                            {4, 3, 2, 1, 2, 3, 4, 3, 2, 1});
  CHECK(ReflectionPad1d<2>::type_name() == "ReflectionPad1d<2>");
  CHECK(ReflectionPad1d<1, 3>::type_name() == "ReflectionPad1d<1,3>");
}

TEST_CASE("ReflectionPad1d gradients fold back onto the mirrored elements") {
  check_gradients<ReflectionPad1d<2, 2, double>>({2, 3, 5});
  check_gradients<ReflectionPad1d<1, 3, double>>({2, 2, 4});
  check_gradients<ReflectionPad1d<3, 3, double>>({1, 2, 4});
  // Ones in: [3, 2, 1, 2, 3, 4, 3, 2] reads x[1] and x[2] three times, x[0] and x[3] once.
  const auto x = rows_of(1, 1, {1, 2, 3, 4});
  Tensor<double> y, gx;
  NoWorkspace ws;
  ReflectionPad1d<2, 2, double>{}.forward({}, {}, x, y, ws);
  Tensor<double> gy = y;
  gy.fill(1.0);
  ReflectionPad1d<2, 2, double>{}.backward({}, nullptr, x, y, gy, &gx, ws);
  CHECK(gx(0, 0, 0) == 1.0);
  CHECK(gx(0, 0, 1) == 3.0);
  CHECK(gx(0, 0, 2) == 3.0);
  CHECK(gx(0, 0, 3) == 1.0);
}

TEST_CASE("ReflectionPad1d needs padding smaller than the length") {
  const std::string m = shape_message<ReflectionPad1d<2, 2, double>>({1, 3, 2});
  CHECK(m.find("ReflectionPad1d<2>") != std::string::npos);
  CHECK(m.find("(1, 3, 2)") != std::string::npos);
  CHECK(shape_message<ReflectionPad1d<2, 2, double>>({1, 3, 3}) == "no shape_error");
  CHECK(shape_message<ReflectionPad1d<0, 3, double>>({1, 3, 3}) != "no shape_error");
  CHECK(shape_message<ReflectionPad1d<2, 2, double>>({3, 5}).find("(3, 5)") != std::string::npos);
}

TEST_CASE("AvgPool1d averages windows, counting zero padding") {
  const auto x = rows_of(2, 2, {1, 2, 3, 4, 5, 6});
  check_rows<AvgPool1d<2, 2, 0, double>>(run<AvgPool1d<2, 2, 0, double>>(x), 4, {1.5, 3.5, 5.5});
  // Windows of [0, 1, 2, 3, 4, 5, 6, 0] starting at 0, 2, 4, each divided by 3 (one row: the padding is 0 in all).
  const auto one = rows_of(1, 1, {1, 2, 3, 4, 5, 6});
  check_rows<AvgPool1d<3, 2, 1, double>>(run<AvgPool1d<3, 2, 1, double>>(one), 1, {1, 3, 5});
  check_rows<AvgPool1d<3, 1, 0, double>>(run<AvgPool1d<3, 1, 0, double>>(x), 4, {2, 3, 4, 5});
  // ceil_mode=False drops the incomplete last window: 7 -> 3.
  const auto odd = rows_of(1, 1, {1, 2, 3, 4, 5, 6, 7});
  check_rows<AvgPool1d<2, 2, 0, double>>(run<AvgPool1d<2, 2, 0, double>>(odd), 1, {1.5, 3.5, 5.5});
  // Padding 1 with kernel 2 and stride 1: [0, 1, ..., 7, 0] -> 8 windows, the first and last half zero.
  check_rows<AvgPool1d<2, 1, 1, double>>(run<AvgPool1d<2, 1, 1, double>>(odd), 1,
                                         {0.5, 1.5, 2.5, 3.5, 4.5, 5.5, 6.5, 3.5});
  CHECK(AvgPool1d<2>::type_name() == "AvgPool1d<2>");
  CHECK(AvgPool1d<3, 2, 1>::type_name() == "AvgPool1d<3,2,1>");
  static_assert(AvgPool1d<2>::output_length(98) == 49);
}

TEST_CASE("AvgPool1d passes gradient checks and rejects short inputs") {
  check_gradients<AvgPool1d<2, 2, 0, double>>({2, 3, 7});
  check_gradients<AvgPool1d<3, 2, 1, double>>({2, 3, 8});
  check_gradients<AvgPool1d<4, 1, 2, double>>({1, 2, 5});
  check_gradients<AvgPool1d<5, 3, 0, double>>({2, 1, 12});
  const std::string m = shape_message<AvgPool1d<3, 3, 0, double>>({2, 4, 2});
  CHECK(m.find("AvgPool1d<3>") != std::string::npos);
  CHECK(m.find("(2, 4, 2)") != std::string::npos);
  CHECK(shape_message<AvgPool1d<3, 3, 1, double>>({2, 4, 1}) == "no shape_error");
  CHECK(shape_message<AvgPool1d<2, 2, 0, double>>({2, 4}) != "no shape_error");
}

TEST_CASE("Upsample1d by a factor repeats every element") {
  const auto x = rows_of(2, 2, {1, 2, 3});
  check_rows<UpsampleBy<2, double>>(run<UpsampleBy<2, double>>(x), 4, {1, 1, 2, 2, 3, 3});
  check_rows<UpsampleBy<3, double>>(run<UpsampleBy<3, double>>(x), 4, {1, 1, 1, 2, 2, 2, 3, 3, 3});
  CHECK(UpsampleBy<2>::type_name() == "Upsample1d<2>");
  CHECK(UpsampleTo<25>::type_name() == "Upsample1d<0,25>");
  static_assert(std::is_same_v<UpsampleTo<25, double>, Upsample1d<0, 25, double>>);
}

TEST_CASE("Upsample1d to a size picks the elements PyTorch 1.13 picks") {
  // Indices printed by torch 1.13.1: F.interpolate(torch.arange(L).view(1, 1, L), size=S, mode='nearest').
  auto arange = [](std::size_t n) {
    std::vector<double> v(n);
    for (std::size_t i = 0; i < n; ++i) v[i] = double(i);
    return v;
  };
  check_rows<UpsampleTo<25, double>>(run<UpsampleTo<25, double>>(rows_of(1, 2, arange(40))), 2,
                                     {0,  1,  3,  4,  6,  8,  9,  11, 12, 14, 16, 17, 19,
                                      20, 22, 24, 25, 27, 28, 30, 32, 33, 35, 36, 38});
  check_rows<UpsampleTo<7, double>>(run<UpsampleTo<7, double>>(rows_of(1, 1, arange(10))), 1,
                                    {0, 1, 2, 4, 5, 7, 8});
  check_rows<UpsampleTo<10, double>>(run<UpsampleTo<10, double>>(rows_of(1, 1, arange(7))), 1,
                                     {0, 0, 1, 2, 2, 3, 4, 4, 5, 6});
  check_rows<UpsampleTo<25, double>>(run<UpsampleTo<25, double>>(rows_of(1, 1, arange(10))), 1,
                                     {0, 0, 0, 1, 1, 2, 2, 2, 3, 3, 4, 4, 4, 5, 5, 6, 6, 6, 7, 7, 8, 8, 8, 9, 9});
  check_rows<UpsampleTo<25, double>>(run<UpsampleTo<25, double>>(rows_of(1, 1, arange(23))), 1,
                                     {0,  0,  1,  2,  3,  4,  5,  6,  7,  8,  9,  10, 11,
                                      11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22});
  check_rows<UpsampleTo<4, double>>(run<UpsampleTo<4, double>>(rows_of(1, 1, arange(4))), 1, {0, 1, 2, 3});
}

TEST_CASE("Upsample1d backward sums the gradients of repeated sources") {
  check_gradients<UpsampleBy<2, double>>({2, 3, 5});
  check_gradients<UpsampleTo<25, double>>({2, 2, 10});
  check_gradients<UpsampleTo<7, double>>({1, 2, 10});
  check_gradients<UpsampleTo<10, double>>({1, 2, 7});
  // 7 -> 10 reads [0, 0, 1, 2, 2, 3, 4, 4, 5, 6]: a gradient of ones counts the reads.
  const auto x = rows_of(1, 1, {0, 1, 2, 3, 4, 5, 6});
  Tensor<double> y, gx;
  workspace_t<UpsampleTo<10, double>> ws;
  UpsampleTo<10, double>{}.forward({}, {}, x, y, ws);
  Tensor<double> gy = y;
  gy.fill(1.0);
  UpsampleTo<10, double>{}.backward({}, nullptr, x, y, gy, &gx, ws);
  const std::vector<double> counts = {2, 1, 2, 1, 2, 1, 1};
  for (std::size_t i = 0; i < counts.size(); ++i) CHECK(gx(0, 0, i) == counts[i]);
}

TEST_CASE("Upsample1d shape errors") {
  CHECK(shape_message<UpsampleBy<2, double>>({2, 3}).find("Upsample1d<2>") != std::string::npos);
  CHECK(shape_message<UpsampleTo<25, double>>({2, 3, 0}).find("(2, 3, 0)") != std::string::npos);
  CHECK(shape_message<UpsampleTo<25, double>>({2, 3, 1}) == "no shape_error");
}

}  // namespace test_resample
