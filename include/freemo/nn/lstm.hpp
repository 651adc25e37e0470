// LSTM<In, H>: one unidirectional LSTM layer with biases, as torch.nn.LSTM(In, H) (num_layers=1, batch_first=False).
//
//   i = sigmoid(W_ii x + b_ii + W_hi h + b_hi)      gates in PyTorch's order i, f, g, o (rows of weight_ih_l0 etc.)
//   f = sigmoid(W_if x + b_if + W_hf h + b_hf)
//   g = tanh   (W_ig x + b_ig + W_hg h + b_hg)
//   o = sigmoid(W_io x + b_io + W_ho h + b_ho)
//   c' = f * c + i * g,   h' = o * tanh(c')
//
// x (T, B, In) time-major; y (T, B, H) holds every h_t. The Layer-contract forward starts from zeros; the extended
// forward takes an initial (h0, c0) and returns the final (h_T, c_T), and the extended backward takes the gradient
// of the loss w.r.t. that final state and returns it w.r.t. the initial state (full backpropagation through time).
// FreeMo paper model (Oct-2021 nets/seq_encoder.py, seq_decoder.py): LSTM(108, 1024) encoder, LSTM(512, 1024)
// decoder started from (h0, c0).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>

#include "freemo/nn/flops.hpp"
#include "freemo/nn/recurrent.hpp"

namespace freemo::nn {

template <std::size_t In, std::size_t H, class T = float>
struct LSTM {
  static_assert(In > 0 && H > 0, "freemo::nn::LSTM: In and H must be positive");
  using scalar_type = T;
  using core = detail::RecurrentCore<In, H, 4, T>;
  static constexpr std::size_t input_size = In;
  static constexpr std::size_t hidden_size = H;
  static constexpr std::size_t parameter_count = core::parameter_count;

  /// What forward keeps for backward; every tensor keeps its memory across calls of the same size.
  struct workspace_type {
    Tensor<T> gates;      ///< (T*B, 4H) activated gates i, f, g, o of every step
    Tensor<T> cell;       ///< ((T+1)*B, H): c_0 (the initial cell) then c_1 .. c_T
    Tensor<T> tanh_cell;  ///< (T*B, H) tanh(c_t)
    Tensor<T> h0;         ///< (B, H) the initial hidden state
    bool zero_h0 = true;  ///< h0 was not given: the first step skips its W_hh product
    Tensor<T> dgates;     ///< (T*B, 4H) backward: gradient w.r.t. the gate pre-activations
    Tensor<T> dh, dc;     ///< (B, H) backward: running gradients w.r.t. h_t and c_t
    Tensor<T> dsum;       ///< (B, 4H) backward_repeated: dgates summed over the steps
    detail::StepWeight<T> whh;  ///< W_hh packed for the step products (forward: h W_hh^T, backward: dG W_hh)
  };

  static std::string type_name() { return "LSTM<" + std::to_string(In) + "," + std::to_string(H) + ">"; }
  /// Nominal forward FLOPs of `steps` steps of `batch` sequences (flops.hpp): 2 T B 4H (In + H).
  static constexpr std::uint64_t flops(std::size_t steps, std::size_t batch) {
    return 2 * static_cast<std::uint64_t>(steps) * batch * 4 * H * (In + H);
  }

  void describe(ParameterTable& table, const Scope& scope) const { core::describe(table, scope); }
  void initialize(T* params, T*, Rng& rng) const { core::initialize(params, rng); }

  /// Layer contract: zero initial state, the final state is not returned.
  void forward(const Context& ctx, Weights<T> w, const Tensor<T>& x, Tensor<T>& y, workspace_type& ws) const {
    forward(ctx, w, x, nullptr, y, nullptr, ws);
  }

  /// y = all hidden states from `initial` (null: zeros; h and c each (B, H), an empty member counts as zeros);
  /// `final_state` (when not null) receives (h_T, c_T). With T = 0 the final state is the initial one.
  void forward(const Context&, Weights<T> w, const Tensor<T>& x, const RecurrentState<T>* initial, Tensor<T>& y,
               RecurrentState<T>* final_state, workspace_type& ws) const {
    static const std::string who = type_name();
    const auto [steps, batch] = core::check_input(who, x);
    prepare(who, steps, batch, initial, y, ws);
    count_flops(flops(steps, batch));
    core::input_projection(w.params, x, ws.gates, 4 * H);  // all four hidden biases are plain sums: fold them all
    run_steps(w.params, steps, batch, y, final_state, ws);
  }

  /// The same input x (B, In) at every one of `steps` steps (FreeMo's decoder, official seq_decoder.py feeds the
  /// one style code at each step): exactly forward() on x repeated `steps` times along time, but the input
  /// projection x W_ih^T + b is computed once instead of `steps` times. y is (steps, B, H).
  void forward_repeated(const Context&, Weights<T> w, const Tensor<T>& x, std::size_t steps,
                        const RecurrentState<T>* initial, Tensor<T>& y, RecurrentState<T>* final_state,
                        workspace_type& ws) const {
    static const std::string who = type_name();
    if (x.dimension() != 2 || x.shape()[1] != In) require_shape(who, "repeated input", x, {0, In});
    const std::size_t batch = x.shape()[0];
    prepare(who, steps, batch, initial, y, ws);
    count_flops(flops(steps, batch));  // as forward() on the repeated input (flops.hpp)
    if (steps > 0) {
      auto A = as_matrix(ws.gates);
      const auto rows = static_cast<Eigen::Index>(batch);
      core::project(w.params, as_matrix(x), A.topRows(rows), 4 * H);  // step 0, then copied to the others
      for (std::size_t t = 1; t < steps; ++t)
        A.middleRows(static_cast<Eigen::Index>(t) * rows, rows) = A.topRows(rows);
    }
    run_steps(w.params, steps, batch, y, final_state, ws);
  }

  /// Layer contract: no gradient w.r.t. the final state, none returned for the (zero) initial state.
  void backward(Weights<T> w, T* grads, const Tensor<T>& x, const Tensor<T>& y, const Tensor<T>& gy, Tensor<T>* gx,
                workspace_type& ws) const {
    backward(w, grads, x, y, gy, nullptr, gx, nullptr, ws);
  }

  /// Backpropagation through time after `forward(x) -> y` with the same workspace. gy always has y's shape (T, B, H)
  /// (pass zeros when the loss does not read y). `grad_final` is d(loss)/d(h_T, c_T) beyond what gy[T-1] already
  /// carries (null or empty members: zero). Parameter gradients accumulate into `grads`; `*gx` and `*grad_initial`
  /// (d(loss)/d(h0, c0)) are written when not null.
  void backward(Weights<T> w, T* grads, const Tensor<T>& x, const Tensor<T>& y, const Tensor<T>& gy,
                const RecurrentState<T>* grad_final, Tensor<T>* gx, RecurrentState<T>* grad_initial,
                workspace_type& ws) const {
    static const std::string who = type_name();
    core::check_backward(who, x, y, gy, ws.gates.dimension() == 2 ? ws.gates.shape()[0] : 0);
    const std::size_t steps = x.shape()[0], batch = x.shape()[1];
    backprop_steps(who, w.params, steps, batch, gy, grad_final, grad_initial, ws);
    core::parameter_gradients(w.params, grads, x, y, ws.zero_h0 ? nullptr : ws.h0.data(), ws.dgates, ws.dgates, gx);
  }

  /// Backpropagation through time after `forward_repeated(x, steps) -> y` with the same workspace; x is the
  /// (B, In) input given at every step and `*gx` (when not null) receives d(loss)/dx (B, In), the sum over the
  /// steps. Otherwise as backward(); the weight_ih and input gradients are one product each with the summed
  /// pre-activation gradient instead of one over all steps.
  void backward_repeated(Weights<T> w, T* grads, const Tensor<T>& x, const Tensor<T>& y, const Tensor<T>& gy,
                         const RecurrentState<T>* grad_final, Tensor<T>* gx, RecurrentState<T>* grad_initial,
                         workspace_type& ws) const {
    static const std::string who = type_name();
    if (x.dimension() != 2 || x.shape()[1] != In) require_shape(who, "repeated input", x, {0, In});
    const std::size_t batch = x.shape()[0];
    if (y.dimension() != 3 || y.shape()[1] != batch || y.shape()[2] != H)
      require_shape(who, "output", y, {0, batch, H});
    const std::size_t steps = y.shape()[0];
    if (gy.shape() != y.shape()) require_same_shape(who, "output gradient", gy, "output", y);
    const std::size_t rows = ws.gates.dimension() == 2 ? ws.gates.shape()[0] : 0;
    if (rows != steps * batch)
      throw value_error(who + ": backward_repeated needs the workspace of a forward_repeated on this input (output " +
                        shape_string(y.shape()) + ", workspace holds " + std::to_string(rows) + " time-batch rows)");
    backprop_steps(who, w.params, steps, batch, gy, grad_final, grad_initial, ws);
    core::parameter_gradients_repeated(w.params, grads, x, y, ws.zero_h0 ? nullptr : ws.h0.data(), ws.dgates,
                                       ws.dsum, gx);
  }

 private:
  // Sizes the outputs and the workspace and stores the initial state.
  static void prepare(const std::string& who, std::size_t steps, std::size_t batch, const RecurrentState<T>* initial,
                      Tensor<T>& y, workspace_type& ws) {
    if (initial) {
      core::check_state(who, "initial h", initial->h, batch);
      core::check_state(who, "initial c", initial->c, batch);
    }
    const auto B = static_cast<Eigen::Index>(batch);
    detail::ensure_dims(y, std::array<std::size_t, 3>{steps, batch, H});
    detail::ensure_dims(ws.gates, std::array<std::size_t, 2>{steps * batch, 4 * H});
    detail::ensure_dims(ws.cell, std::array<std::size_t, 2>{(steps + 1) * batch, H});
    detail::ensure_dims(ws.tanh_cell, std::array<std::size_t, 2>{steps * batch, H});
    detail::ensure_dims(ws.h0, std::array<std::size_t, 2>{batch, H});
    auto H0 = as_matrix(ws.h0);
    auto C = as_matrix(ws.cell);
    ws.zero_h0 = !(initial && detail::state_given(initial->h));
    if (ws.zero_h0)
      H0.setZero();
    else
      H0 = as_matrix(initial->h);
    if (initial && detail::state_given(initial->c))
      C.topRows(B) = as_matrix(initial->c);
    else
      C.topRows(B).setZero();
  }

  // The time loop after the input projection is in ws.gates.
  static void run_steps(const T* p, std::size_t steps, std::size_t batch, Tensor<T>& y,
                        RecurrentState<T>* final_state, workspace_type& ws) {
    const auto B = static_cast<Eigen::Index>(batch);
    const auto nH = static_cast<Eigen::Index>(H);
    auto H0 = as_matrix(ws.h0);
    auto C = as_matrix(ws.cell);
    auto A = as_matrix(ws.gates);
    auto Y = as_matrix(y);
    auto TC = as_matrix(ws.tanh_cell);
    const auto Whh = core::weight_hh(p);
    detail::StepWeight<T>* packed = nullptr;
    if (detail::pack_step_weight<T>(batch, steps - (ws.zero_h0 && steps ? 1 : 0))) {
      ws.whh.pack_rows(Whh.data(), 4 * nH, nH, B);
      packed = &ws.whh;
    }
    using Arr = detail::ArrayMap<T>;
    for (std::size_t t = 0; t < steps; ++t) {
      const auto r0 = static_cast<Eigen::Index>(t) * B;
      auto At = A.middleRows(r0, B);
      if (t > 0)
        detail::step_times_transposed(At, Y.middleRows(r0 - B, B), Whh, packed);
      else if (!ws.zero_h0)
        detail::step_times_transposed(At, H0, Whh, packed);
      for (Eigen::Index b = 0; b < B; ++b) {
        Arr a(At.row(b).data(), 4 * nH);
        a.head(2 * nH) = a.head(2 * nH).logistic();  // i, f
        a.segment(2 * nH, nH) = a.segment(2 * nH, nH).tanh();
        a.tail(nH) = a.tail(nH).logistic();
        Arr c(C.row(r0 + B + b).data(), nH);
        Arr tc(TC.row(r0 + b).data(), nH);
        c = a.segment(nH, nH) * Arr(C.row(r0 + b).data(), nH) + a.head(nH) * a.segment(2 * nH, nH);
        tc = c.tanh();
        Arr(Y.row(r0 + b).data(), nH) = a.tail(nH) * tc;
      }
    }
    if (final_state) {
      detail::ensure_dims(final_state->h, std::array<std::size_t, 2>{batch, H});
      detail::ensure_dims(final_state->c, std::array<std::size_t, 2>{batch, H});
      if (steps)
        as_matrix(final_state->h) = Y.bottomRows(B);
      else
        as_matrix(final_state->h) = H0;
      as_matrix(final_state->c) = C.bottomRows(B);
    }
  }

  // The backward time loop: ws.dgates (T*B, 4H) and, with grad_initial, d(loss)/d(h0, c0).
  static void backprop_steps(const std::string& who, const T* p, std::size_t steps, std::size_t batch,
                             const Tensor<T>& gy, const RecurrentState<T>* grad_final,
                             RecurrentState<T>* grad_initial, workspace_type& ws) {
    if (grad_final) {
      core::check_state(who, "final h gradient", grad_final->h, batch);
      core::check_state(who, "final c gradient", grad_final->c, batch);
    }
    detail::ensure_dims(ws.dgates, std::array<std::size_t, 2>{steps * batch, 4 * H});
    detail::ensure_dims(ws.dh, std::array<std::size_t, 2>{batch, H});
    detail::ensure_dims(ws.dc, std::array<std::size_t, 2>{batch, H});
    auto DH = as_matrix(ws.dh);
    auto DC = as_matrix(ws.dc);
    if (grad_final && detail::state_given(grad_final->h))
      DH = as_matrix(grad_final->h);
    else
      DH.setZero();
    if (grad_final && detail::state_given(grad_final->c))
      DC = as_matrix(grad_final->c);
    else
      DC.setZero();

    const auto B = static_cast<Eigen::Index>(batch);
    const auto A = as_matrix(ws.gates);
    const auto C = as_matrix(ws.cell);
    const auto TC = as_matrix(ws.tanh_cell);
    const auto GY = as_matrix(gy);
    auto D = as_matrix(ws.dgates);
    const auto Whh = core::weight_hh(p);
    detail::StepWeight<T>* packed = nullptr;
    if (detail::pack_step_weight<T>(batch, steps ? steps - 1 + (grad_initial ? 1 : 0) : 0)) {
      ws.whh.pack_cols(Whh.data(), 4 * static_cast<Eigen::Index>(H), static_cast<Eigen::Index>(H), B);
      packed = &ws.whh;
    }
    for (std::size_t t = steps; t-- > 0;) {
      const auto r0 = static_cast<Eigen::Index>(t) * B;
      for (Eigen::Index b = 0; b < B; ++b) {
        const T* a = A.row(r0 + b).data();
        const T* cp = C.row(r0 + b).data();  // c_{t-1}
        const T* tc = TC.row(r0 + b).data();
        const T* g_out = GY.row(r0 + b).data();
        T* d = D.row(r0 + b).data();
        T* dh = DH.row(b).data();
        T* dc = DC.row(b).data();
        for (std::size_t j = 0; j < H; ++j) {  // plain loop: the compiler vectorises it
          const T i = a[j], f = a[H + j], g = a[2 * H + j], o = a[3 * H + j];
          const T dhv = g_out[j] + dh[j];
          const T dcv = dc[j] + dhv * o * (T(1) - tc[j] * tc[j]);
          d[j] = dcv * g * i * (T(1) - i);
          d[H + j] = dcv * cp[j] * f * (T(1) - f);
          d[2 * H + j] = dcv * i * (T(1) - g * g);
          d[3 * H + j] = dhv * tc[j] * o * (T(1) - o);
          dc[j] = dcv * f;
        }
      }
      if (t > 0 || grad_initial) {
        DH.setZero();  // dh_{t-1} = dG_t W_hh (the step's product overwrites the gradient just consumed)
        detail::step_times(DH, D.middleRows(r0, B), Whh, packed);
      }
    }
    if (grad_initial) {
      detail::ensure_dims(grad_initial->h, std::array<std::size_t, 2>{batch, H});
      detail::ensure_dims(grad_initial->c, std::array<std::size_t, 2>{batch, H});
      as_matrix(grad_initial->h) = DH;
      as_matrix(grad_initial->c) = DC;
    }
  }
};

}  // namespace freemo::nn
