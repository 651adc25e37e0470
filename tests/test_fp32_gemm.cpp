// The kit's fp32 product kernel (nn/fp32_gemm.hpp) against products in double: every orientation, every edge of
// its 8 x 48 tiles and 128-deep blocks, accumulate or not, strided operands; the packed recurrent weight (Fp32Weight);
// a row's result independent of the rows around it; and nn::EigenFp32Products giving Eigen's results bit for bit.
#include <doctest/doctest.h>

#include <cmath>
#include <cstddef>
#include <vector>

#include "freemo/core/random.hpp"
#include "freemo/core/tensor.hpp"
#include "freemo/nn/fp32_gemm.hpp"
#include "freemo/nn/products.hpp"

namespace {
using namespace freemo;
namespace f32 = nn::detail::f32;
using Mat = RowMatrix<float>;

Mat random_matrix(Eigen::Index rows, Eigen::Index cols, std::uint64_t seed) {
  Mat m(rows, cols);
  Rng rng(seed);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = static_cast<float>(rng.normal());
  return m;
}

/// Element (i, j) of op(A) op(B) + add (add may be null) in double, and the sum of the magnitudes of its terms.
struct Exact {
  double value = 0, magnitude = 0;
};
Exact exact_element(const Mat& A, bool ta, const Mat& B, bool tb, Eigen::Index k, Eigen::Index i, Eigen::Index j,
                    const Mat* add) {
  Exact e;
  for (Eigen::Index p = 0; p < k; ++p) {
    const double t = double(ta ? A(p, i) : A(i, p)) * double(tb ? B(j, p) : B(p, j));
    e.value += t;
    e.magnitude += std::abs(t);
  }
  if (add) {
    e.value += double((*add)(i, j));
    e.magnitude += std::abs(double((*add)(i, j)));
  }
  return e;
}

/// Largest |C - exact| / (sum of the magnitudes of its terms) over C's first n columns.
double worst_relative(const Mat& C, Eigen::Index n, const Mat& A, bool ta, const Mat& B, bool tb, Eigen::Index k,
                      const Mat* add) {
  double worst = 0;
  for (Eigen::Index i = 0; i < C.rows(); ++i)
    for (Eigen::Index j = 0; j < n; ++j) {
      const Exact e = exact_element(A, ta, B, tb, k, i, j, add);
      worst = std::max(worst, std::abs(double(C(i, j)) - e.value) / (e.magnitude + 1e-30));
    }
  return worst;
}
}  // namespace

TEST_CASE("fp32 kernel: every orientation and tile edge against double, accumulating or not") {
  if (!f32::fp32_kernel_supported()) {
    MESSAGE("this CPU has no AVX-512F: fp32 products are Eigen's (checked below)");
    CHECK_FALSE(nn::detail::own_fp32_products());
    return;
  }
  int cases = 0;
  for (Eigen::Index m : {1, 2, 7, 8, 9, 23, 200})
    for (Eigen::Index n : {1, 16, 47, 48, 49, 130})
      for (Eigen::Index k : {1, 15, 16, 17, 128, 129, 300})
        for (int orient = 0; orient < 4; ++orient) {
          const bool ta = orient & 1, tb = orient & 2;
          const std::uint64_t seed = static_cast<std::uint64_t>(m * 100000 + n * 1000 + k * 4 + orient);
          // stored with a wider row than needed, so the strides are exercised
          const Mat A = random_matrix(ta ? k : m, (ta ? m : k) + 3, seed);
          const Mat B = random_matrix(tb ? n : k, (tb ? k : n) + 5, seed + 1);
          const Mat C0 = random_matrix(m, n + 2, seed + 2);
          for (bool accumulate : {false, true}) {
            Mat C = C0;
            f32::gemm(static_cast<std::size_t>(m), static_cast<std::size_t>(n), static_cast<std::size_t>(k), A.data(),
                      static_cast<std::size_t>(A.cols()), ta, B.data(), static_cast<std::size_t>(B.cols()), tb,
                      C.data(), static_cast<std::size_t>(C.cols()), accumulate);
            CAPTURE(m);
            CAPTURE(n);
            CAPTURE(k);
            CAPTURE(orient);
            CAPTURE(accumulate);
            // float rounding of a sum of k products: well within k * 2^-24 of the sum of magnitudes
            CHECK(worst_relative(C, n, A, ta, B, tb, k, accumulate ? &C0 : nullptr) <=
                  static_cast<double>(k + 1) * 6e-8);
            CHECK(C.rightCols(2) == C0.rightCols(2));  // nothing written past column n
            ++cases;
          }
        }
  CHECK(cases == 7 * 6 * 7 * 4 * 2);
}

TEST_CASE("fp32 kernel: more rows than one conversion strip (1024), every orientation") {
  if (!f32::fp32_kernel_supported()) return;
  const Eigen::Index m = 1030, n = 53, k = 21;
  for (int orient = 0; orient < 4; ++orient) {
    const bool ta = orient & 1, tb = orient & 2;
    const Mat A = random_matrix(ta ? k : m, (ta ? m : k) + 3, 70 + orient);
    const Mat B = random_matrix(tb ? n : k, (tb ? k : n) + 5, 80 + orient);
    Mat C(m, n);
    f32::gemm(static_cast<std::size_t>(m), static_cast<std::size_t>(n), static_cast<std::size_t>(k), A.data(),
              static_cast<std::size_t>(A.cols()), ta, B.data(), static_cast<std::size_t>(B.cols()), tb, C.data(),
              static_cast<std::size_t>(C.cols()), false);
    CAPTURE(orient);
    CHECK(worst_relative(C, n, A, ta, B, tb, k, nullptr) <= static_cast<double>(k + 1) * 6e-8);
  }
}

TEST_CASE("fp32 kernel: a row's result does not depend on the rows computed with it, nor on the thread") {
  if (!f32::fp32_kernel_supported()) return;
  const Mat A = random_matrix(37, 300, 1), B = random_matrix(300, 100, 2);
  Mat all(37, 100), one(1, 100);
  f32::gemm(37, 100, 300, A.data(), 300, false, B.data(), 100, false, all.data(), 100, false);
  for (Eigen::Index r : {0, 5, 8, 31, 36}) {
    f32::gemm(1, 100, 300, A.row(r).data(), 300, false, B.data(), 100, false, one.data(), 100, false);
    CHECK(one.row(0) == all.row(r));
    Mat part(9, 100);  // rows r .. r + 8 wrapped: the row at another place in a tile
    Mat A9(9, 300);
    for (Eigen::Index i = 0; i < 9; ++i) A9.row(i) = A.row((r + i) % 37);
    f32::gemm(9, 100, 300, A9.data(), 300, false, B.data(), 100, false, part.data(), 100, false);
    CHECK(part.row(0) == all.row(r));
  }
}

TEST_CASE("fp32 kernel: the packed recurrent weight, W^T and W, strided rows, accumulating") {
  if (!f32::fp32_kernel_supported()) return;
  for (Eigen::Index batch : {1, 8, 13}) {
    const Mat W = random_matrix(200, 70, 3);  // (M, D) for pack_rows; (D, M) = (200, 70) for pack_cols
    const Mat X = random_matrix(batch, 200 + 4, 4);
    const Mat Y0 = random_matrix(batch, 200 + 6, 5);
    // out += in W^T, W (M = 200, D = 70): in (B, 70)
    {
      f32::Fp32Weight w;
      w.pack_rows(W.data(), 200, 70);
      CHECK(w.rows() == 200);
      CHECK(w.depth() == 70);
      Mat Y = Y0;
      w.multiply_add(X.data(), static_cast<std::size_t>(X.cols()), static_cast<std::size_t>(batch), Y.data(),
                     static_cast<std::size_t>(Y.cols()));
      CHECK(worst_relative(Y, 200, X, false, W, true, 70, &Y0) < 71 * 6e-8);
      CHECK(Y.rightCols(6) == Y0.rightCols(6));
    }
    // out += in W, W (D = 200, M = 70): in (B, 200)
    {
      f32::Fp32Weight w;
      w.pack_cols(W.data(), 200, 70);
      CHECK(w.rows() == 70);
      CHECK(w.depth() == 200);
      Mat Y = Y0;
      w.multiply_add(X.data(), static_cast<std::size_t>(X.cols()), static_cast<std::size_t>(batch), Y.data(),
                     static_cast<std::size_t>(Y.cols()));
      CHECK(worst_relative(Y, 70, X, false, W, false, 200, &Y0) < 201 * 6e-8);
      CHECK(Y.rightCols(Y.cols() - 70) == Y0.rightCols(Y.cols() - 70));
    }
  }
}

TEST_CASE("products: the kit's fp32 kernel by default, Eigen's bit for bit under EigenFp32Products") {
  const Mat A = random_matrix(40, 90, 7), B = random_matrix(60, 90, 8);
  Mat eigen(40, 60), product(40, 60), scoped(40, 60);
  eigen.noalias() = A * B.transpose();
  nn::detail::product<nn::detail::Op::none, nn::detail::Op::transpose>(product, A, B, false);
  {
    const nn::EigenFp32Products use_eigen;
    CHECK(nn::EigenFp32Products::active());
    nn::detail::product<nn::detail::Op::none, nn::detail::Op::transpose>(scoped, A, B, false);
  }
  CHECK_FALSE(nn::EigenFp32Products::active());
  CHECK(scoped == eigen);
  const double rel = (product - eigen).norm() / eigen.norm();
  MESSAGE("kit kernel against Eigen's: relative difference " << rel);
  CHECK(rel < 1e-6);
  if (f32::fp32_kernel_supported()) {
    CHECK(nn::detail::own_fp32_products());
    Mat own(40, 60);
    f32::gemm(40, 60, 90, A.data(), 90, false, B.data(), 90, true, own.data(), 60, false);
    CHECK(product == own);  // product() ran the kit's kernel
  } else {
    CHECK(product == eigen);
  }
}

TEST_CASE("products: a right operand written block by block gives the stored operand's product, bit for bit") {
  // product_generated_b (Conv1d's unfolded input) against product() on the same B stored whole: in fp32 on the
  // kit's kernel, in bf16, and on Eigen's (where B is written whole first), over panel edges and depth blocks.
  const auto fill_from = [](const Mat& B, int* calls) {
    return [&B, calls](std::size_t j0, std::size_t cols, float* dst, std::size_t ld) {
      ++*calls;
      for (Eigen::Index p = 0; p < B.rows(); ++p)
        for (std::size_t j = 0; j < cols; ++j) dst[static_cast<std::size_t>(p) * ld + j] = B(p, Eigen::Index(j0 + j));
    };
  };
  const auto check_all = [&](const char* what, bool kit_kernel) {
    int cases = 0;
    for (Eigen::Index m : {1, 8, 13, 130})
      for (Eigen::Index n : {1, 47, 48, 49, 145})
        for (Eigen::Index k : {1, 17, 91, 300})
          for (bool accumulate : {false, true}) {
            const Mat A = random_matrix(m, k, 40 + m), B = random_matrix(k, n, 50 + n), C0 = random_matrix(m, n, 60);
            Mat stored = C0, generated = C0;
            nn::detail::product<nn::detail::Op::none, nn::detail::Op::none>(stored, A, B, accumulate);
            std::vector<float, Eigen::aligned_allocator<float>> whole;
            int calls = 0;
            const bool kept = nn::detail::product_generated_b(generated, A, fill_from(B, &calls), whole, accumulate);
            INFO(what << ": m " << m << " n " << n << " k " << k << " accumulate " << accumulate);
            CHECK(generated == stored);
            const bool blockwise = kit_kernel && (nn::detail::bf16_products<float>() ||
                                                  nn::detail::eigen_runs_gemm(m, n, k));
            CHECK(kept == !blockwise);
            CHECK(calls == (blockwise ? int((n + 47) / 48) : 1));
            if (kept) CHECK(whole.size() == static_cast<std::size_t>(k * n));
            ++cases;
          }
    CHECK(cases == 160);
  };
  check_all("fp32", f32::fp32_kernel_supported());
  {
    const nn::EigenFp32Products use_eigen;
    check_all("fp32 on Eigen's kernel", false);
  }
  if (nn::bf16_supported()) {
    const nn::ProductPrecision bf16(nn::Precision::bf16);
    check_all("bf16", true);
  } else {
    MESSAGE("this CPU has no AVX512_BF16: the bf16 case is left to CPUs that have it");
  }
}
