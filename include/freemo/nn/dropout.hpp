// Dropout: torch.nn.Dropout(p). In training mode (ctx.training, `enabled`, p > 0) each element is kept with
// probability 1 - p and scaled by 1 / (1 - p); otherwise the layer is the identity.
// The mask comes from freemo::Rng seeded by ctx.seed, so the same context draws the same mask (reproducible runs,
// gradient checks); composites give each child its own seed (Context::child). p = 1 is accepted, as in torch: every
// element is dropped and the output (and gradient) is zero.
// FreeMo: Audio2Pose's decoder uses Dropout(0.2) (Oct-2021 nets/audio2pose.py); SeqTranslator1D uses p = 0.
#pragma once

#include <cmath>
#include <string>
#include <vector>

#include "freemo/core/random.hpp"
#include "freemo/nn/layer.hpp"

namespace freemo::nn {

template <class T = float>
struct Dropout {
  using scalar_type = T;

  T p = T(0.5);         ///< probability of zeroing an element, in [0, 1]
  bool enabled = true;  ///< false makes the layer the identity in every mode

  struct workspace_type {
    AlignedVector<T> mask;  ///< 0 or 1 / (1 - p) per element, from the last active forward
    bool active = false;  ///< the last forward applied a mask
  };

  static std::string type_name() { return "Dropout"; }

  /// Whether a forward with `ctx` applies a mask.
  [[nodiscard]] bool active(const Context& ctx) const { return ctx.training && enabled && p > T(0); }

  void forward(const Context& ctx, Weights<T>, const Tensor<T>& x, Tensor<T>& y, workspace_type& ws) const {
    if (!(p >= T(0) && p <= T(1)))
      throw value_error("Dropout: p must be in [0, 1], got " + std::to_string(static_cast<double>(p)));
    ensure_shape_like(y, x);
    const std::size_t n = x.size();
    ws.active = active(ctx);
    if (!ws.active) {
      for (std::size_t i = 0; i < n; ++i) y.data()[i] = x.data()[i];
      return;
    }
    const T scale = p < T(1) ? T(1) / (T(1) - p) : T(0);  // p = 1 drops everything (no 1/0)
    const double drop = static_cast<double>(p);
    Rng rng(ctx.seed);
    ws.mask.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
      const T m = rng.uniform01() >= drop ? scale : T(0);
      ws.mask[i] = m;
      y.data()[i] = x.data()[i] * m;
    }
  }

  void backward(Weights<T>, T*, const Tensor<T>& x, const Tensor<T>& y, const Tensor<T>& gy, Tensor<T>* gx,
                workspace_type& ws) const {
    if (!gx) return;
    if (gy.shape() != y.shape()) require_same_shape("Dropout", "output gradient", gy, "output", y);
    const std::size_t n = gy.size();
    if (ws.active && ws.mask.size() != n)
      throw value_error("Dropout: backward needs the workspace of a forward on the input of shape " +
                        shape_string(x.shape()));
    ensure_shape_like(*gx, x);
    for (std::size_t i = 0; i < n; ++i) gx->data()[i] = ws.active ? gy.data()[i] * ws.mask[i] : gy.data()[i];
  }
};

}  // namespace freemo::nn
