// GRU<In, H>: one unidirectional GRU layer with biases, as torch.nn.GRU(In, H) (num_layers=1, batch_first=False).
//
//   r = sigmoid(W_ir x + b_ir + W_hr h + b_hr)      gates in PyTorch's order r, z, n (rows of weight_ih_l0 etc.)
//   z = sigmoid(W_iz x + b_iz + W_hz h + b_hz)
//   n = tanh(W_in x + b_in + r * (W_hn h + b_hn))
//   h' = (1 - z) * n + z * h
//
// x (T, B, In) time-major; y (T, B, H) holds every h_t. The Layer-contract forward starts from zeros; the extended
// forward takes an initial h0 and returns the final h_T, and the extended backward takes d(loss)/d(h_T) and returns
// d(loss)/d(h0) (full backpropagation through time). GRU has no cell: the `c` of every RecurrentState is ignored on
// input and left empty on output.
// FreeMo dev model (src/nets/layers.py SeqEncoderRNN, freeMo_dev.py SeqDecoderWrapper v2): GRU(108, 1024), the
// decoder started from h0 = tanh(Linear(code)).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>

#include "freemo/nn/flops.hpp"
#include "freemo/nn/recurrent.hpp"

namespace freemo::nn {

template <std::size_t In, std::size_t H, class T = float>
struct GRU {
  static_assert(In > 0 && H > 0, "freemo::nn::GRU: In and H must be positive");
  using scalar_type = T;
  using core = detail::RecurrentCore<In, H, 3, T>;
  static constexpr std::size_t input_size = In;
  static constexpr std::size_t hidden_size = H;
  static constexpr std::size_t parameter_count = core::parameter_count;

  /// What forward keeps for backward; every tensor keeps its memory across calls of the same size.
  struct workspace_type {
    Tensor<T> gates;      ///< (T*B, 3H) activated r, z, n of every step
    Tensor<T> hn;         ///< (T*B, H) W_hn h_{t-1} + b_hn (inside r * (...), so not foldable into the projection)
    Tensor<T> h0;         ///< (B, H) the initial hidden state
    bool zero_h0 = true;  ///< h0 was not given: the first step skips its W_hh product
    Tensor<T> d_ih;       ///< (T*B, 3H) backward: gradient w.r.t. W_ih x + b_ih
    Tensor<T> d_hh;       ///< (T*B, 3H) backward: gradient w.r.t. W_hh h + b_hh
    Tensor<T> dh;         ///< (B, H) backward: running gradient w.r.t. h_t
    detail::StepWeight<T> whh_rz;  ///< rows r, z of W_hh packed for the forward steps; all of W_hh for backward's
    detail::StepWeight<T> whh_n;   ///< rows n of W_hh packed for the forward steps
  };

  static std::string type_name() { return "GRU<" + std::to_string(In) + "," + std::to_string(H) + ">"; }
  /// Nominal forward FLOPs of `steps` steps of `batch` sequences (flops.hpp): 2 T B 3H (In + H).
  static constexpr std::uint64_t flops(std::size_t steps, std::size_t batch) {
    return 2 * static_cast<std::uint64_t>(steps) * batch * 3 * H * (In + H);
  }

  void describe(ParameterTable& table, const Scope& scope) const { core::describe(table, scope); }
  void initialize(T* params, T*, Rng& rng) const { core::initialize(params, rng); }

  /// Layer contract: zero initial state, the final state is not returned.
  void forward(const Context& ctx, Weights<T> w, const Tensor<T>& x, Tensor<T>& y, workspace_type& ws) const {
    forward(ctx, w, x, nullptr, y, nullptr, ws);
  }

  /// y = all hidden states from `initial->h` (null or empty: zeros; else (B, H)); `final_state->h` (when not null)
  /// receives h_T. With T = 0 the final state is the initial one.
  void forward(const Context&, Weights<T> w, const Tensor<T>& x, const RecurrentState<T>* initial, Tensor<T>& y,
               RecurrentState<T>* final_state, workspace_type& ws) const {
    static const std::string who = type_name();
    const auto [steps, batch] = core::check_input(who, x);
    if (initial) core::check_state(who, "initial h", initial->h, batch);
    count_flops(flops(steps, batch));
    const auto B = static_cast<Eigen::Index>(batch);
    const auto nH = static_cast<Eigen::Index>(H);
    const T* p = w.params;
    detail::ensure_dims(y, std::array<std::size_t, 3>{steps, batch, H});
    detail::ensure_dims(ws.gates, std::array<std::size_t, 2>{steps * batch, 3 * H});
    detail::ensure_dims(ws.hn, std::array<std::size_t, 2>{steps * batch, H});
    detail::ensure_dims(ws.h0, std::array<std::size_t, 2>{batch, H});
    auto H0 = as_matrix(ws.h0);
    ws.zero_h0 = !(initial && detail::state_given(initial->h));
    if (ws.zero_h0)
      H0.setZero();
    else
      H0 = as_matrix(initial->h);

    core::input_projection(p, x, ws.gates, 2 * H);  // b_hr, b_hz are plain sums; b_hn sits inside r * (...)
    auto A = as_matrix(ws.gates);
    auto HN = as_matrix(ws.hn);
    auto Y = as_matrix(y);
    const auto Whh = core::weight_hh(p);
    const auto Whh_rz = Whh.topRows(2 * nH);
    const auto Whh_n = Whh.bottomRows(nH);
    const auto bhn = detail::ConstArrayMap<T>(p + core::bias_hh_offset + 2 * H, nH);
    detail::StepWeight<T>* packed_rz = nullptr;
    detail::StepWeight<T>* packed_n = nullptr;
    if (detail::pack_step_weight<T>(batch, steps - (ws.zero_h0 && steps ? 1 : 0))) {
      ws.whh_rz.pack_rows(Whh_rz.data(), 2 * nH, nH, B);
      ws.whh_n.pack_rows(Whh_n.data(), nH, nH, B);
      packed_rz = &ws.whh_rz;
      packed_n = &ws.whh_n;
    }
    using Arr = detail::ArrayMap<T>;
    for (std::size_t t = 0; t < steps; ++t) {
      const auto r0 = static_cast<Eigen::Index>(t) * B;
      auto At = A.middleRows(r0, B);
      auto HNt = HN.middleRows(r0, B);
      for (Eigen::Index b = 0; b < B; ++b) HNt.row(b) = bhn.matrix().transpose();  // the product accumulates onto b_hn
      if (t > 0 || !ws.zero_h0) {
        const auto Hprev = t > 0 ? Y.middleRows(r0 - B, B) : H0.middleRows(0, B);
        detail::step_times_transposed(At.leftCols(2 * nH), Hprev, Whh_rz, packed_rz);
        detail::step_times_transposed(HNt, Hprev, Whh_n, packed_n);
      }
      for (Eigen::Index b = 0; b < B; ++b) {
        Arr a(At.row(b).data(), 3 * nH);
        Arr hn(HNt.row(b).data(), nH);
        a.head(2 * nH) = a.head(2 * nH).logistic();  // r, z
        a.tail(nH) = (a.tail(nH) + a.head(nH) * hn).tanh();
        Arr h(Y.row(r0 + b).data(), nH);
        const T* hp = t > 0 ? Y.row(r0 - B + b).data() : H0.row(b).data();
        h = a.tail(nH) + a.segment(nH, nH) * (detail::ConstArrayMap<T>(hp, nH) - a.tail(nH));
      }
    }
    if (final_state) {
      detail::ensure_dims(final_state->h, std::array<std::size_t, 2>{batch, H});
      if (steps)
        as_matrix(final_state->h) = Y.bottomRows(B);
      else
        as_matrix(final_state->h) = H0;
      detail::ensure_dims(final_state->c, std::array<std::size_t, 1>{0});
    }
  }

  /// Layer contract: no gradient w.r.t. the final state, none returned for the (zero) initial state.
  void backward(Weights<T> w, T* grads, const Tensor<T>& x, const Tensor<T>& y, const Tensor<T>& gy, Tensor<T>* gx,
                workspace_type& ws) const {
    backward(w, grads, x, y, gy, nullptr, gx, nullptr, ws);
  }

  /// Backpropagation through time after `forward(x) -> y` with the same workspace. gy always has y's shape (T, B, H)
  /// (pass zeros when the loss does not read y). `grad_final->h` is d(loss)/d(h_T) beyond what gy[T-1] already
  /// carries (null or empty: zero). Parameter gradients accumulate into `grads`; `*gx` and `grad_initial->h`
  /// (d(loss)/d(h0)) are written when not null.
  void backward(Weights<T> w, T* grads, const Tensor<T>& x, const Tensor<T>& y, const Tensor<T>& gy,
                const RecurrentState<T>* grad_final, Tensor<T>* gx, RecurrentState<T>* grad_initial,
                workspace_type& ws) const {
    static const std::string who = type_name();
    core::check_backward(who, x, y, gy, ws.gates.dimension() == 2 ? ws.gates.shape()[0] : 0);
    const std::size_t steps = x.shape()[0], batch = x.shape()[1];
    if (grad_final) core::check_state(who, "final h gradient", grad_final->h, batch);
    const T* p = w.params;
    detail::ensure_dims(ws.d_ih, std::array<std::size_t, 2>{steps * batch, 3 * H});
    detail::ensure_dims(ws.d_hh, std::array<std::size_t, 2>{steps * batch, 3 * H});
    detail::ensure_dims(ws.dh, std::array<std::size_t, 2>{batch, H});
    auto DH = as_matrix(ws.dh);
    if (grad_final && detail::state_given(grad_final->h))
      DH = as_matrix(grad_final->h);
    else
      DH.setZero();

    const auto B = static_cast<Eigen::Index>(batch);
    const auto A = as_matrix(ws.gates);
    const auto HN = as_matrix(ws.hn);
    const auto H0 = as_matrix(ws.h0);
    const auto Y = as_matrix(y);
    const auto GY = as_matrix(gy);
    auto DI = as_matrix(ws.d_ih);
    auto DHH = as_matrix(ws.d_hh);
    const auto Whh = core::weight_hh(p);
    detail::StepWeight<T>* packed = nullptr;
    if (detail::pack_step_weight<T>(batch, steps ? steps - 1 + (grad_initial ? 1 : 0) : 0)) {
      ws.whh_rz.pack_cols(Whh.data(), 3 * static_cast<Eigen::Index>(H), static_cast<Eigen::Index>(H), B);
      packed = &ws.whh_rz;
    }
    for (std::size_t t = steps; t-- > 0;) {
      const auto r0 = static_cast<Eigen::Index>(t) * B;
      for (Eigen::Index b = 0; b < B; ++b) {
        const T* a = A.row(r0 + b).data();
        const T* hn = HN.row(r0 + b).data();
        const T* hp = t > 0 ? Y.row(r0 - B + b).data() : H0.row(b).data();
        const T* g_out = GY.row(r0 + b).data();
        T* di = DI.row(r0 + b).data();
        T* dhh = DHH.row(r0 + b).data();
        T* dh = DH.row(b).data();
        for (std::size_t j = 0; j < H; ++j) {  // plain loop: the compiler vectorises it
          const T r = a[j], z = a[H + j], n = a[2 * H + j];
          const T dhv = g_out[j] + dh[j];
          const T dan = dhv * (T(1) - z) * (T(1) - n * n);  // w.r.t. the pre-activation of n
          const T dar = dan * hn[j] * r * (T(1) - r);
          const T daz = dhv * (hp[j] - n) * z * (T(1) - z);
          di[j] = dar;
          di[H + j] = daz;
          di[2 * H + j] = dan;
          dhh[j] = dar;
          dhh[H + j] = daz;
          dhh[2 * H + j] = dan * r;
          dh[j] = dhv * z;  // the direct path h' = ... + z * h
        }
      }
      if (t > 0 || grad_initial) detail::step_times(DH, DHH.middleRows(r0, B), Whh, packed);
    }
    if (grad_initial) {
      detail::ensure_dims(grad_initial->h, std::array<std::size_t, 2>{batch, H});
      as_matrix(grad_initial->h) = DH;
      detail::ensure_dims(grad_initial->c, std::array<std::size_t, 1>{0});
    }
    core::parameter_gradients(p, grads, x, y, ws.zero_h0 ? nullptr : ws.h0.data(), ws.d_ih, ws.d_hh, gx);
  }
};

}  // namespace freemo::nn
