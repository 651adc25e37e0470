// PackedWeight<T>: a constant weight matrix packed ONCE into the panel format of Eigen's GEMM kernel, then multiplied
// by many small right-hand sides (the per-step products h_{t-1} W_hh^T of a recurrent layer).
//
// An Eigen product `out.noalias() += in * W.transpose()` re-packs W into its kernel's panel format on every call; for
// a recurrent layer at batch 64 that packing (a full pass over the 16 MB W_hh of LSTM(., 1024)) costs about a third
// of the kernel's time, 25 times per forward. This helper runs the same building blocks Eigen's
// general_matrix_matrix_product::run drives (Eigen/src/Core/products/GeneralMatrixMatrix.h, sequential path):
// gemm_pack_lhs for the weight, gemm_pack_rhs for the small operand, gebp_kernel for the panel-times-block products,
// with Eigen's own blocking sizes (computeProductBlockingSizes), but keeps the packed weight between products.
//
// The product is written, as Eigen does for a row-major result, in its column-major transpose:
//   out^T (M, B) += L (M, D) * in^T (D, B),   L = W (forward: out += in W^T) or L = W^T (backward: out += in W),
// so the weight is the kernel's left-hand side (packed once) and the batch of row vectors its right-hand side.
// Uses Eigen 3.4's internal API (Eigen::internal); the packed buffer lives in a workspace (no allocation once sized).
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cstddef>
#include <vector>

namespace freemo::nn::detail {

template <class T>
class PackedWeight {
 public:
  using Index = Eigen::Index;

  /// Cache block sizes along D (kc), M (mc) and B (nc); a zero takes Eigen's choice. Any positive sizes give the
  /// same product (tests use tiny ones to cross every block boundary).
  struct Blocking {
    Index kc = 0, mc = 0, nc = 0;
  };

  /// Packs L = W for products out (B, M) += in (B, D) * W^T, with W (M, D) row-major (row stride D).
  /// `batch` is the B the products will use (it only tunes the blocking; any B works afterwards).
  void pack_rows(const T* w, Index m, Index d, Index batch, Blocking blocking = {}) {
    pack<Eigen::RowMajor>(w, m, d, d, batch, blocking);
  }

  /// Packs L = W^T for products out (B, M) += in (B, D) * W, with W (D, M) row-major (row stride M).
  void pack_cols(const T* w, Index d, Index m, Index batch, Blocking blocking = {}) {
    pack<Eigen::ColMajor>(w, m, d, m, batch, blocking);
  }

  Index rows() const { return m_; }   ///< M: the width of `out`
  Index depth() const { return d_; }  ///< D: the width of `in`

  /// out (B, M) += in (B, D) * L^T for the packed L: row b of `in` starts at in + b * in_stride, row b of `out` at
  /// out + b * out_stride (both row-major, unit column stride). `in` and `out` must not overlap.
  void multiply_add(const T* in, Index in_stride, Index batch, T* out, Index out_stride) {
    if (batch <= 0 || m_ == 0) return;
    const RhsMapper rhs(in, in_stride);  // in^T (D, B) column-major: element (k, b) at in[b * in_stride + k]
    const ResMapper res(out, out_stride);
    const Index nc = std::min(batch, nc_);
    rhs_block_.resize(static_cast<std::size_t>(kc_ * nc));
    RhsPack pack_rhs;
    Kernel gebp;
    for (Index j2 = 0; j2 < batch; j2 += nc) {
      const Index cols = std::min(j2 + nc, batch) - j2;
      for (Index k2 = 0; k2 < d_; k2 += kc_) {
        const Index kc = std::min(k2 + kc_, d_) - k2;
        pack_rhs(rhs_block_.data(), rhs.getSubMapper(k2, j2), kc, cols);
        for (Index i2 = 0; i2 < m_; i2 += mc_) {
          const Index mc = std::min(i2 + mc_, m_) - i2;
          gebp(res.getSubMapper(i2, j2), lhs_block(i2, k2), rhs_block_.data(), mc, kc, cols, T(1));
        }
      }
    }
  }

 private:
  using Traits = Eigen::internal::gebp_traits<T, T>;
  using RhsMapper = Eigen::internal::const_blas_data_mapper<T, Index, Eigen::ColMajor>;
  using ResMapper = Eigen::internal::blas_data_mapper<T, Index, Eigen::ColMajor, Eigen::Unaligned, 1>;
  template <int Order>
  using LhsPack = Eigen::internal::gemm_pack_lhs<T, Index, Eigen::internal::const_blas_data_mapper<T, Index, Order>,
                                                 Traits::mr, Traits::LhsProgress,
                                                 typename Traits::LhsPacket4Packing, Order>;
  using RhsPack = Eigen::internal::gemm_pack_rhs<T, Index, RhsMapper, Traits::nr, Eigen::ColMajor>;
  using Kernel = Eigen::internal::gebp_kernel<T, T, Index, ResMapper, Traits::mr, Traits::nr, false, false>;
  using Buffer = std::vector<T, Eigen::aligned_allocator<T>>;

  // The kernel loads packed panels with aligned packet loads: every (i2, k2) block starts on an aligned offset.
  static constexpr Index align = EIGEN_MAX_ALIGN_BYTES / sizeof(T) > 0 ? EIGEN_MAX_ALIGN_BYTES / sizeof(T) : 1;
  static Index round_up(Index n) { return (n + align - 1) / align * align; }

  // Block (i2, k2) of L, packed by gemm_pack_lhs: mc x kc values. Blocks are stored i2-major, then k2.
  Index lhs_offset(Index i2, Index k2) const { return ((i2 / mc_) * k_blocks_ + k2 / kc_) * block_stride_; }
  const T* lhs_block(Index i2, Index k2) const { return packed_.data() + lhs_offset(i2, k2); }

  template <int Order>
  void pack(const T* w, Index m, Index d, Index stride, Index batch, Blocking blocking) {
    m_ = m;
    d_ = d;
    // Eigen's own blocking for this (depth, rows, cols) problem, as gemm_blocking_space computes it.
    Index kc = d, mc = m, nc = std::max<Index>(batch, 1);
    Eigen::internal::computeProductBlockingSizes<T, T, 1, Index>(kc, mc, nc, Index(1));
    kc_ = std::max<Index>(blocking.kc > 0 ? blocking.kc : kc, 1);
    mc_ = std::max<Index>(blocking.mc > 0 ? blocking.mc : mc, 1);
    nc_ = std::max<Index>(blocking.nc > 0 ? blocking.nc : nc, 1);
    k_blocks_ = (d + kc_ - 1) / kc_;
    block_stride_ = round_up(kc_ * mc_);
    const Index row_blocks = (m + mc_ - 1) / mc_;
    packed_.resize(static_cast<std::size_t>(row_blocks * k_blocks_ * block_stride_));
    const Eigen::internal::const_blas_data_mapper<T, Index, Order> lhs(w, stride);
    LhsPack<Order> pack_lhs;
    for (Index i2 = 0; i2 < m; i2 += mc_)
      for (Index k2 = 0; k2 < d; k2 += kc_)
        pack_lhs(packed_.data() + lhs_offset(i2, k2), lhs.getSubMapper(i2, k2), std::min(k2 + kc_, d) - k2,
                 std::min(i2 + mc_, m) - i2);
  }

  Buffer packed_;
  Buffer rhs_block_;
  Index m_ = 0, d_ = 0, kc_ = 1, mc_ = 1, nc_ = 1, k_blocks_ = 0, block_stride_ = 0;
};

}  // namespace freemo::nn::detail
