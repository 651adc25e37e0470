// LayerNorm<N> (torch.nn.LayerNorm(N): the last dimension, any leading dimensions) and BatchNorm1d<C>
// (torch.nn.BatchNorm1d(C) on (batch, C) or (batch, C, length)). Both use the biased variance to normalise, eps 1e-5,
// weight 1 and bias 0 at initialisation.
// FreeMo: LayerNorm follows every ResBlock and the style paths of the latent encoder/decoder (src/nets/layers.py,
// freeMo_dev.py L173-413); BatchNorm1d is the norm of ConvNormRelu in SeqTranslator1D (src/nets/layers.py L21-136).
#pragma once

#include <cmath>
#include <cstddef>
#include <string>
#include <vector>

#include "freemo/nn/init.hpp"
#include "freemo/nn/layer.hpp"

namespace freemo::nn {

/// y = (x - mean) / sqrt(var + eps) * weight + bias, mean and biased var over the last dimension of each row.
template <std::size_t N, class T = float>
struct LayerNorm {
  static_assert(N > 0, "freemo::nn::LayerNorm: N must be positive");
  using scalar_type = T;
  static constexpr std::size_t normalized_shape = N;
  static constexpr std::size_t weight_offset = 0;
  static constexpr std::size_t bias_offset = N;
  static constexpr std::size_t parameter_count = 2 * N;

  T eps = T(1e-5);

  struct workspace_type {
    AlignedVector<T> mean, rstd;  ///< per row, for backward
  };

  static std::string type_name() { return "LayerNorm<" + std::to_string(N) + ">"; }

  void describe(ParameterTable& table, const Scope& scope) const {
    scope.add_parameter(table, "weight", {N}, weight_offset);
    scope.add_parameter(table, "bias", {N}, bias_offset);
  }

  void initialize(T* params, T*, Rng&) const {
    fill_constant(params + weight_offset, N, T(1));
    fill_constant(params + bias_offset, N, T(0));
  }

  void forward(const Context&, Weights<T> w, const Tensor<T>& x, Tensor<T>& y, workspace_type& ws) const {
    if (!(eps >= T(0))) throw value_error(type_name() + ": eps must be >= 0, got " + std::to_string(eps));
    if (x.dimension() == 0 || x.shape().back() != N) require_last_dim(type_name(), "input", x, N);
    const std::size_t rows = x.size() / N;
    ensure_shape_like(y, x);
    ws.mean.resize(rows);
    ws.rstd.resize(rows);
    const T* gamma = w.params + weight_offset;
    const T* beta = w.params + bias_offset;
    for (std::size_t r = 0; r < rows; ++r) {
      const T* xr = x.data() + r * N;
      T* yr = y.data() + r * N;
      T sum = T(0);
      for (std::size_t i = 0; i < N; ++i) sum += xr[i];
      const T mean = sum / T(N);
      T sq = T(0);
      for (std::size_t i = 0; i < N; ++i) sq += (xr[i] - mean) * (xr[i] - mean);
      const T rstd = T(1) / std::sqrt(sq / T(N) + eps);
      ws.mean[r] = mean;
      ws.rstd[r] = rstd;
      for (std::size_t i = 0; i < N; ++i) yr[i] = (xr[i] - mean) * rstd * gamma[i] + beta[i];
    }
  }

  // With xhat = (x - mean) * rstd and g = gy * weight:  gx = rstd * (g - mean(g) - xhat * mean(g * xhat)).
  void backward(Weights<T> w, T* grads, const Tensor<T>& x, const Tensor<T>& y, const Tensor<T>& gy, Tensor<T>* gx,
                workspace_type& ws) const {
    if (gy.shape() != y.shape()) require_same_shape(type_name(), "output gradient", gy, "output", y);
    const std::size_t rows = x.size() / N;
    if (ws.mean.size() != rows || x.shape() != gy.shape())
      throw value_error(type_name() + ": backward needs the workspace of a forward on the input of shape " +
                        shape_string(x.shape()));
    const T* gamma = w.params + weight_offset;
    T* g_gamma = grads + weight_offset;
    T* g_beta = grads + bias_offset;
    if (gx) ensure_shape_like(*gx, x);
    for (std::size_t r = 0; r < rows; ++r) {
      const T* xr = x.data() + r * N;
      const T* gr = gy.data() + r * N;
      const T mean = ws.mean[r], rstd = ws.rstd[r];
      T sum_g = T(0), sum_gx = T(0);
      for (std::size_t i = 0; i < N; ++i) {
        const T xhat = (xr[i] - mean) * rstd;
        g_gamma[i] += gr[i] * xhat;
        g_beta[i] += gr[i];
        const T g = gr[i] * gamma[i];
        sum_g += g;
        sum_gx += g * xhat;
      }
      if (!gx) continue;
      const T mg = sum_g / T(N), mgx = sum_gx / T(N);
      T* out = gx->data() + r * N;
      for (std::size_t i = 0; i < N; ++i) {
        const T xhat = (xr[i] - mean) * rstd;
        out[i] = rstd * (gr[i] * gamma[i] - mg - xhat * mgx);
      }
    }
  }
};

/// Batch normalisation over the batch (and length) of each channel.
///   training (ctx.training): normalise with the batch mean and biased variance; when `Weights::running` is set,
///     update it in place as torch does: running_mean = (1 - momentum) running_mean + momentum mean and
///     running_var = (1 - momentum) running_var + momentum var * n / (n - 1) (the unbiased variance).
///   evaluation: normalise with the running statistics in `Weights::buffers` (an affine map).
/// Buffers "running_mean" (C) then "running_var" (C). torch's "num_batches_tracked" is not kept: it only matters
/// for momentum=None (cumulative averaging), which this layer does not offer.
template <std::size_t C, class T = float>
struct BatchNorm1d {
  static_assert(C > 0, "freemo::nn::BatchNorm1d: C must be positive");
  using scalar_type = T;
  static constexpr std::size_t num_features = C;
  static constexpr std::size_t weight_offset = 0;
  static constexpr std::size_t bias_offset = C;
  static constexpr std::size_t parameter_count = 2 * C;
  static constexpr std::size_t running_mean_offset = 0;
  static constexpr std::size_t running_var_offset = C;
  static constexpr std::size_t buffer_count = 2 * C;

  T eps = T(1e-5);
  T momentum = T(0.1);

  struct workspace_type {
    AlignedVector<T> mean, rstd;  ///< per channel: the statistics forward normalised with
    bool batch_statistics = false;  ///< forward ran in training mode (the statistics depend on x)
    std::size_t count = 0;          ///< values per channel in that forward
  };

  static std::string type_name() { return "BatchNorm1d<" + std::to_string(C) + ">"; }

  void describe(ParameterTable& table, const Scope& scope) const {
    scope.add_parameter(table, "weight", {C}, weight_offset);
    scope.add_parameter(table, "bias", {C}, bias_offset);
    scope.add_buffer(table, "running_mean", {C}, running_mean_offset);
    scope.add_buffer(table, "running_var", {C}, running_var_offset);
  }

  void initialize(T* params, T* buffers, Rng&) const {
    fill_constant(params + weight_offset, C, T(1));
    fill_constant(params + bias_offset, C, T(0));
    if (buffers) {
      fill_constant(buffers + running_mean_offset, C, T(0));
      fill_constant(buffers + running_var_offset, C, T(1));
    }
  }

  void forward(const Context& ctx, Weights<T> w, const Tensor<T>& x, Tensor<T>& y, workspace_type& ws) const {
    if (!(eps >= T(0))) throw value_error(type_name() + ": eps must be >= 0, got " + std::to_string(eps));
    if (!(momentum >= T(0) && momentum <= T(1)))
      throw value_error(type_name() + ": momentum must be in [0, 1], got " + std::to_string(momentum));
    check_input(x);
    const std::size_t B = x.shape()[0], L = length_of(x), n = B * L;
    ensure_shape_like(y, x);
    ws.mean.resize(C);
    ws.rstd.resize(C);
    ws.batch_statistics = ctx.training;
    ws.count = n;
    if (ctx.training) {
      if (n <= 1)
        throw shape_error(type_name() + ": input has shape " + shape_string(x.shape()) +
                          ", but training needs more than one value per channel");
      for (std::size_t c = 0; c < C; ++c) {
        T sum = T(0);
        for (std::size_t b = 0; b < B; ++b) {
          const T* p = x.data() + (b * C + c) * L;
          for (std::size_t t = 0; t < L; ++t) sum += p[t];
        }
        const T mean = sum / T(n);
        T sq = T(0);
        for (std::size_t b = 0; b < B; ++b) {
          const T* p = x.data() + (b * C + c) * L;
          for (std::size_t t = 0; t < L; ++t) sq += (p[t] - mean) * (p[t] - mean);
        }
        const T var = sq / T(n);
        ws.mean[c] = mean;
        ws.rstd[c] = T(1) / std::sqrt(var + eps);
        if (w.running) {
          T& rm = w.running[running_mean_offset + c];
          T& rv = w.running[running_var_offset + c];
          rm = (T(1) - momentum) * rm + momentum * mean;
          rv = (T(1) - momentum) * rv + momentum * (sq / T(n - 1));
        }
      }
    } else {
      if (!w.buffers)
        throw value_error(type_name() + ": evaluation mode needs the running statistics (Weights::buffers is null)");
      for (std::size_t c = 0; c < C; ++c) {
        ws.mean[c] = w.buffers[running_mean_offset + c];
        ws.rstd[c] = T(1) / std::sqrt(w.buffers[running_var_offset + c] + eps);
      }
    }
    const T* gamma = w.params + weight_offset;
    const T* beta = w.params + bias_offset;
    for (std::size_t b = 0; b < B; ++b)
      for (std::size_t c = 0; c < C; ++c) {
        const T scale = ws.rstd[c] * gamma[c], shift = beta[c] - ws.mean[c] * scale;
        const T* p = x.data() + (b * C + c) * L;
        T* q = y.data() + (b * C + c) * L;
        for (std::size_t t = 0; t < L; ++t) q[t] = p[t] * scale + shift;
      }
  }

  // Training: gx = weight * rstd * (gy - mean(gy) - xhat * mean(gy * xhat)) over each channel's n values.
  // Evaluation: the statistics are constants, gx = weight * rstd * gy.
  void backward(Weights<T> w, T* grads, const Tensor<T>& x, const Tensor<T>& y, const Tensor<T>& gy, Tensor<T>* gx,
                workspace_type& ws) const {
    if (gy.shape() != y.shape()) require_same_shape(type_name(), "output gradient", gy, "output", y);
    check_input(x);
    const std::size_t B = x.shape()[0], L = length_of(x), n = B * L;
    if (ws.mean.size() != C || ws.count != n || x.shape() != gy.shape())
      throw value_error(type_name() + ": backward needs the workspace of a forward on the input of shape " +
                        shape_string(x.shape()));
    const T* gamma = w.params + weight_offset;
    if (gx) ensure_shape_like(*gx, x);
    for (std::size_t c = 0; c < C; ++c) {
      const T mean = ws.mean[c], rstd = ws.rstd[c];
      T sum_g = T(0), sum_gx = T(0);
      for (std::size_t b = 0; b < B; ++b) {
        const T* p = x.data() + (b * C + c) * L;
        const T* g = gy.data() + (b * C + c) * L;
        for (std::size_t t = 0; t < L; ++t) {
          sum_g += g[t];
          sum_gx += g[t] * (p[t] - mean) * rstd;
        }
      }
      grads[weight_offset + c] += sum_gx;
      grads[bias_offset + c] += sum_g;
      if (!gx) continue;
      const T k = gamma[c] * rstd;
      const T mg = ws.batch_statistics ? sum_g / T(n) : T(0);
      const T mgx = ws.batch_statistics ? sum_gx / T(n) : T(0);
      for (std::size_t b = 0; b < B; ++b) {
        const T* p = x.data() + (b * C + c) * L;
        const T* g = gy.data() + (b * C + c) * L;
        T* out = gx->data() + (b * C + c) * L;
        for (std::size_t t = 0; t < L; ++t) out[t] = k * (g[t] - mg - (p[t] - mean) * rstd * mgx);
      }
    }
  }

 private:
  static std::size_t length_of(const Tensor<T>& x) { return x.dimension() == 3 ? x.shape()[2] : 1; }

  static void check_input(const Tensor<T>& x) {
    if ((x.dimension() == 2 || x.dimension() == 3) && x.shape()[1] == C) return;
    throw shape_error(type_name() + ": input has shape " + shape_string(x.shape()) + ", expected (*, " +
                      std::to_string(C) + ") or (*, " + std::to_string(C) + ", *)");
  }
};

}  // namespace freemo::nn
