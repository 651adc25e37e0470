// PackedWeight: the once-packed weight times many right-hand sides equals a plain Eigen product, for both
// orientations (in W^T and in W), shapes off every block and packet multiple, batch 1..70, float and double.
#include <doctest/doctest.h>

#include <Eigen/Core>
#include <array>
#include <cstddef>
#include <random>

#include "freemo/nn/packed_gemm.hpp"

// Everything below is in its own namespace: tests/CMakeLists.txt compiles this file together with others as
// one translation unit, where file-local names of different files must not meet.
namespace test_packed_gemm {

using freemo::nn::detail::PackedWeight;
using Index = Eigen::Index;

namespace {

template <class T>
using RowMat = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

template <class T>
RowMat<T> random_matrix(Index rows, Index cols, std::mt19937& gen) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  RowMat<T> m(rows, cols);
  for (Index i = 0; i < m.size(); ++i) m.data()[i] = static_cast<T>(u(gen));
  return m;
}

// Checks out (B, M) += in (B, D) * op(W)^T for every batch in `batches`, with padded strides and a non-zero start
// (the product accumulates), against the same product evaluated by Eigen in double.
template <class T>
void check_shape(Index m, Index d, bool transposed, typename PackedWeight<T>::Blocking blocking, double tol) {
  std::mt19937 gen(static_cast<unsigned>(m * 131 + d * 7 + transposed));
  // transposed: W is (D, M) and the product is in * W; otherwise W is (M, D) and the product is in * W^T.
  const RowMat<T> w = transposed ? random_matrix<T>(d, m, gen) : random_matrix<T>(m, d, gen);
  Eigen::MatrixXd l = w.template cast<double>();  // the kernel's left-hand side L (M, D)
  if (transposed) l.transposeInPlace();
  PackedWeight<T> packed;
  if (transposed)
    packed.pack_cols(w.data(), d, m, 64, blocking);
  else
    packed.pack_rows(w.data(), m, d, 64, blocking);
  CHECK(packed.rows() == m);
  CHECK(packed.depth() == d);
  for (Index batch : std::array<Index, 12>{1, 2, 3, 4, 5, 7, 8, 13, 16, 33, 64, 70}) {
    const RowMat<T> in = random_matrix<T>(batch, d + 3, gen);  // 3 padding columns: in_stride != D
    RowMat<T> out = random_matrix<T>(batch, m + 5, gen);
    const RowMat<T> start = out;
    packed.multiply_add(in.data(), d + 3, batch, out.data(), m + 5);
    const Eigen::MatrixXd expected =
        start.template cast<double>().leftCols(m) + in.template cast<double>().leftCols(d) * l.transpose();
    const double err = (out.template cast<double>().leftCols(m) - expected).cwiseAbs().maxCoeff();
    INFO("M=" << m << " D=" << d << " B=" << batch << " transposed=" << transposed << " kc=" << blocking.kc
              << " err=" << err);
    CHECK(err <= tol * static_cast<double>(d));
    // the padding columns of out are untouched
    CHECK((out.rightCols(5).array() == start.rightCols(5).array()).all());
  }
}

template <class T>
void check_all(double tol) {
  const std::array<std::array<Index, 2>, 7> shapes{
      {{1, 1}, {5, 3}, {48, 16}, {97, 130}, {129, 1}, {1, 77}, {300, 531}}};
  for (bool transposed : {false, true}) {
    for (const auto& s : shapes) {
      check_shape<T>(s[0], s[1], transposed, {}, tol);            // Eigen's blocking
      check_shape<T>(s[0], s[1], transposed, {7, 13, 5}, tol);    // tiny blocks: every boundary crossed
      check_shape<T>(s[0], s[1], transposed, {64, 50, 16}, tol);  // blocks off the packet multiples
    }
  }
}

}  // namespace

TEST_CASE("PackedWeight matches a plain product, float") { check_all<float>(1e-6); }

TEST_CASE("PackedWeight matches a plain product, double") { check_all<double>(1e-14); }

TEST_CASE("PackedWeight repacks for a new weight and shape, and batch 0 leaves the output alone") {
  std::mt19937 gen(3);
  PackedWeight<double> packed;
  const RowMat<double> w1 = random_matrix<double>(40, 30, gen);
  packed.pack_rows(w1.data(), 40, 30, 8);
  const RowMat<double> w2 = random_matrix<double>(20, 10, gen);
  packed.pack_rows(w2.data(), 20, 10, 8);
  const RowMat<double> in = random_matrix<double>(4, 10, gen);
  RowMat<double> out = RowMat<double>::Zero(4, 20);
  packed.multiply_add(in.data(), 10, 4, out.data(), 20);
  CHECK((out - in * w2.transpose()).cwiseAbs().maxCoeff() < 1e-12);
  const RowMat<double> before = out;
  packed.multiply_add(in.data(), 10, 0, out.data(), 20);
  CHECK((out.array() == before.array()).all());
}

}  // namespace test_packed_gemm
