// The matrix products of the built-in layers, in the calling thread's product precision (precision.hpp):
//   product<OpA, OpB>(C, A, B, accumulate):  C (+)= op(A) op(B)
// for row-major Eigen matrices or blocks of them (a unit inner stride). In fp32 on a CPU with AVX-512, a product of
// more than one row runs the kit's fp32 kernel (fp32_gemm.hpp), and a matrix-vector product Eigen's; elsewhere, for a
// double model, or inside an EigenFp32Products scope, it is exactly the Eigen expression `C.noalias() (+)= A * B`
// with the transposes. In bf16 the operands are rounded to bfloat16 and the sums kept in float (bf16_gemm.hpp).
//
// Eigen's own `C.noalias() = A * B` takes its GEMM packing buffers from the heap on every call past its 128 KB stack
// limit (gemm_blocking_space, Eigen/src/Core/products/GeneralMatrixMatrix.h). The Eigen products here run the same
// general_matrix_matrix_product with the same blocking sizes, but in packing buffers each thread keeps between
// calls (ThreadGemmBuffers), so a layer's steady state allocates nothing; the result is Eigen's, bit for bit. The
// kit's kernels keep their packed operands in per-thread buffers too.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <type_traits>
#include <vector>

#include "freemo/nn/bf16_gemm.hpp"
#include "freemo/nn/fp32_gemm.hpp"
#include "freemo/nn/packed_gemm.hpp"
#include "freemo/nn/precision.hpp"

namespace freemo::nn::detail {

enum class Op { none, transpose };

/// Whether products of scalar type T run in bf16 on this thread now.
template <class T>
bool bf16_products() {
  if constexpr (std::is_same_v<T, float>)
    return product_precision() == Precision::bf16;
  else
    return false;
}

using bf16::WeightOperand;

/// The GEMM packing buffers of the calling thread: grown to the largest product it has run, then reused.
template <class T>
struct ThreadGemmBuffers {
  std::vector<T, Eigen::aligned_allocator<T>> lhs, rhs;

  static ThreadGemmBuffers& get() {
    thread_local ThreadGemmBuffers buffers;
    return buffers;
  }
};

/// Eigen's level-3 blocking (the sizes gemm_blocking_space computes for one thread) over the thread's buffers.
template <class T>
class ReusedGemmBlocking : public Eigen::internal::level3_blocking<T, T> {
 public:
  ReusedGemmBlocking(Eigen::Index rows, Eigen::Index cols, Eigen::Index depth) {
    // a row-major result is computed as its column-major transpose: Eigen swaps the roles of rows and cols
    this->m_mc = cols;
    this->m_nc = rows;
    this->m_kc = depth;
    Eigen::internal::computeProductBlockingSizes<T, T, 1>(this->m_kc, this->m_mc, this->m_nc, Eigen::Index(1));
    auto& buffers = ThreadGemmBuffers<T>::get();
    const auto grow = [](auto& v, Eigen::Index n) {
      if (v.size() < static_cast<std::size_t>(n)) v.resize(static_cast<std::size_t>(n));
    };
    grow(buffers.lhs, this->m_mc * this->m_kc);
    grow(buffers.rhs, this->m_kc * this->m_nc);
    this->m_blockA = buffers.lhs.data();
    this->m_blockB = buffers.rhs.data();
  }
};

/// Whether float products in fp32 run the kit's AVX-512 kernel (fp32_gemm.hpp): on a CPU with AVX-512F, unless the
/// calling thread asked for Eigen's (nn::EigenFp32Products).
inline bool& eigen_products_slot() {
  thread_local bool eigen = false;
  return eigen;
}
inline bool own_fp32_products() { return f32::fp32_kernel_supported() && !eigen_products_slot(); }

/// Whether Eigen runs `C (+)= A * B` of these sizes as a blocked GEMM (GeneralMatrixMatrix.h's generic_product_impl:
/// not the coefficient-based product of tiny sizes, not a matrix-vector product).
inline bool eigen_runs_gemm(Eigen::Index rows, Eigen::Index cols, Eigen::Index depth) {
  return rows > 1 && cols > 1 && depth > 0 && depth + rows + cols >= EIGEN_GEMM_TO_COEFFBASED_THRESHOLD;
}

/// C (+)= op(A) op(B) through Eigen's GEMM in the thread's buffers, for row-major C, A and B with unit inner stride.
template <Op OpA, Op OpB, class CM, class AM, class BM>
void reused_buffer_gemm(CM& C, const AM& A, const BM& B, bool accumulate) {
  using T = typename std::remove_cvref_t<CM>::Scalar;
  constexpr int lhs_order = OpA == Op::none ? Eigen::RowMajor : Eigen::ColMajor;
  constexpr int rhs_order = OpB == Op::none ? Eigen::RowMajor : Eigen::ColMajor;
  const Eigen::Index rows = C.rows(), cols = C.cols(), depth = OpA == Op::none ? A.cols() : A.rows();
  if (!accumulate) C.setZero();
  ReusedGemmBlocking<T> blocking(rows, cols, depth);
  Eigen::internal::general_matrix_matrix_product<Eigen::Index, T, lhs_order, false, T, rhs_order, false,
                                                 Eigen::RowMajor, 1>::run(rows, cols, depth, A.data(),
                                                                          A.outerStride(), B.data(), B.outerStride(),
                                                                          C.data(), 1, C.outerStride(), T(1),
                                                                          blocking);
}

/// C (+)= op(A) op(B); `accumulate` adds to C, else C is overwritten. C must not alias A or B. `weight` names the
/// operand that is the layer's weight (in bf16, a Generator's weight cache converts it once for all calls).
template <Op OpA, Op OpB, class CM, class AM, class BM>
void product(CM&& C, const AM& A, const BM& B, bool accumulate,
             [[maybe_unused]] WeightOperand weight = WeightOperand::none) {
  using T = typename std::remove_cvref_t<CM>::Scalar;
  if constexpr (std::is_same_v<T, float>) {
    if (bf16_products<T>()) {
      const auto k = static_cast<std::size_t>(OpA == Op::none ? A.cols() : A.rows());
      bf16::gemm(static_cast<std::size_t>(C.rows()), static_cast<std::size_t>(C.cols()), k, A.data(),
                 static_cast<std::size_t>(A.outerStride()), OpA == Op::transpose, B.data(),
                 static_cast<std::size_t>(B.outerStride()), OpB == Op::transpose, C.data(),
                 static_cast<std::size_t>(C.outerStride()), accumulate, weight);
      return;
    }
    if (own_fp32_products() && eigen_runs_gemm(C.rows(), C.cols(), OpA == Op::none ? A.cols() : A.rows()) &&
        C.innerStride() == 1 && A.innerStride() == 1 && B.innerStride() == 1) {
      const auto k = static_cast<std::size_t>(OpA == Op::none ? A.cols() : A.rows());
      f32::gemm(static_cast<std::size_t>(C.rows()), static_cast<std::size_t>(C.cols()), k, A.data(),
                static_cast<std::size_t>(A.outerStride()), OpA == Op::transpose, B.data(),
                static_cast<std::size_t>(B.outerStride()), OpB == Op::transpose, C.data(),
                static_cast<std::size_t>(C.outerStride()), accumulate);
      return;
    }
  }
  static_assert(std::remove_cvref_t<CM>::IsRowMajor && AM::IsRowMajor && BM::IsRowMajor,
                "product: C, A and B are row-major matrices or blocks of them");
  if (eigen_runs_gemm(C.rows(), C.cols(), OpA == Op::none ? A.cols() : A.rows()) && C.innerStride() == 1 &&
      A.innerStride() == 1 && B.innerStride() == 1)
    return reused_buffer_gemm<OpA, OpB>(C, A, B, accumulate);
  const auto run = [&](const auto& a, const auto& b) {
    if (accumulate)
      C.noalias() += a * b;
    else
      C.noalias() = a * b;
  };
  if constexpr (OpA == Op::none && OpB == Op::none)
    run(A, B);
  else if constexpr (OpA == Op::none)
    run(A, B.transpose());
  else if constexpr (OpB == Op::none)
    run(A.transpose(), B);
  else
    run(A.transpose(), B.transpose());
}

/// C (+)= A B for A (M, K) row-major and B (K, N) generated rather than stored: `fill(j0, cols, dst, ld)` writes
/// B's columns [j0, j0 + cols) as K rows of row stride ld. The kit's kernels (bf16, and fp32 with AVX-512) take B
/// one 48-column block at a time (gemm_generated_b); Eigen's product (a double model, EigenFp32Products, no AVX-512,
/// products too small for a GEMM) needs it whole, so it is written into `whole` (resized to K * N) first. Returns
/// whether `whole` holds B afterwards. The result is product()'s on the stored B, bit for bit, either way.
template <class CM, class AM, class Fill, class Store>
bool product_generated_b(CM&& C, const AM& A, Fill&& fill, Store& whole, bool accumulate,
                         [[maybe_unused]] WeightOperand weight = WeightOperand::none) {
  using T = typename std::remove_cvref_t<CM>::Scalar;
  const auto m = static_cast<std::size_t>(C.rows()), n = static_cast<std::size_t>(C.cols()),
             k = static_cast<std::size_t>(A.cols());
  if constexpr (std::is_same_v<T, float>) {
    if (C.innerStride() == 1 && A.innerStride() == 1) {
      if (bf16_products<T>()) {
        bf16::gemm_generated_b(m, n, k, A.data(), static_cast<std::size_t>(A.outerStride()), false, fill, C.data(),
                               static_cast<std::size_t>(C.outerStride()), accumulate, weight);
        return false;
      }
      if (own_fp32_products() && eigen_runs_gemm(C.rows(), C.cols(), A.cols())) {
        f32::gemm_generated_b(m, n, k, A.data(), static_cast<std::size_t>(A.outerStride()), false, fill, C.data(),
                              static_cast<std::size_t>(C.outerStride()), accumulate);
        return false;
      }
    }
  }
  whole.resize(k * n);
  fill(std::size_t{0}, n, whole.data(), n);
  using Stored = Eigen::Map<const Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>;
  product<Op::none, Op::none>(C, A, Stored(whole.data(), static_cast<Eigen::Index>(k), static_cast<Eigen::Index>(n)),
                              accumulate, weight);
  return true;
}

/// A weight multiplied by many small left-hand sides in a time loop, packed once per call in the precision of the
/// call: Eigen's panel format (PackedWeight) for fp32 or double, the bf16 layout (Bf16Weight) for bf16.
template <class T>
struct StepWeight {
  PackedWeight<T> fp;
  bf16::Bf16Weight half;
  f32::Fp32Weight single;
  bool use_half = false, use_single = false;

  /// Batches from which the kit's fp32 kernel takes the per-step products; below (a matrix-vector product, bound by
  /// reading the weight) Eigen's kernel streams the weight faster.
  static constexpr Eigen::Index own_kernel_batch = 8;

  /// For products out (B, M) += in (B, D) W^T, W (M, D) row-major.
  void pack_rows(const T* w, Eigen::Index m, Eigen::Index d, Eigen::Index batch) {
    choose(batch);
    if constexpr (std::is_same_v<T, float>) {
      if (use_half) return half.pack_rows(w, static_cast<std::size_t>(m), static_cast<std::size_t>(d));
      if (use_single) return single.pack_rows(w, static_cast<std::size_t>(m), static_cast<std::size_t>(d));
    }
    fp.pack_rows(w, m, d, batch);
  }
  /// For products out (B, M) += in (B, D) W, W (D, M) row-major.
  void pack_cols(const T* w, Eigen::Index d, Eigen::Index m, Eigen::Index batch) {
    choose(batch);
    if constexpr (std::is_same_v<T, float>) {
      if (use_half) return half.pack_cols(w, static_cast<std::size_t>(d), static_cast<std::size_t>(m));
      if (use_single) return single.pack_cols(w, static_cast<std::size_t>(d), static_cast<std::size_t>(m));
    }
    fp.pack_cols(w, d, m, batch);
  }
  void multiply_add(const T* in, Eigen::Index in_stride, Eigen::Index batch, T* out, Eigen::Index out_stride) {
    if constexpr (std::is_same_v<T, float>) {
      if (use_half)
        return half.multiply_add(in, static_cast<std::size_t>(in_stride), static_cast<std::size_t>(batch), out,
                                 static_cast<std::size_t>(out_stride));
      if (use_single)
        return single.multiply_add(in, static_cast<std::size_t>(in_stride), static_cast<std::size_t>(batch), out,
                                   static_cast<std::size_t>(out_stride));
    }
    fp.multiply_add(in, in_stride, batch, out, out_stride);
  }

 private:
  void choose(Eigen::Index batch) {
    use_half = bf16_products<T>();
    use_single = false;
    if constexpr (std::is_same_v<T, float>) use_single = !use_half && batch >= own_kernel_batch && own_fp32_products();
  }
};

}  // namespace freemo::nn::detail

namespace freemo::nn {

/// bf16 copies of weights kept across products (bf16_gemm.hpp's WeightCache). In bf16, a layer's products take
/// their weight from the calling thread's active cache (UseBf16WeightCache), converting it at the first request;
/// call invalidate() after every change to the weights (an optimiser step). model::Generator and model::Trainer keep
/// their own; this is for loops of one's own, such as Parameters::train_objective twice and an optimiser step.
using Bf16WeightCache = detail::bf16::WeightCache;
/// Makes a Bf16WeightCache the calling thread's for the object's lifetime (null: none), then restores the previous.
using UseBf16WeightCache = detail::bf16::UseWeightCache;

/// While it lives, the calling thread's float products in fp32 run Eigen's kernel instead of the kit's AVX-512 one
/// (fp32_gemm.hpp): Eigen's results bit for bit, as before the kit had its own kernel, at Eigen's speed. Threads the
/// trainer starts for a step follow the thread that starts them.
class EigenFp32Products {
 public:
  explicit EigenFp32Products(bool eigen = true) : previous_(detail::eigen_products_slot()) {
    detail::eigen_products_slot() = eigen;
  }
  ~EigenFp32Products() { detail::eigen_products_slot() = previous_; }
  EigenFp32Products(const EigenFp32Products&) = delete;
  EigenFp32Products& operator=(const EigenFp32Products&) = delete;

  /// Whether the calling thread's fp32 products run Eigen's kernel now.
  [[nodiscard]] static bool active() { return detail::eigen_products_slot(); }

 private:
  bool previous_;
};

}  // namespace freemo::nn
