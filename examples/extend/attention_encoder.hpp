// The motion encoder f_enc of the attention_encoder extension (attention_encoder.cpp walks through it), built on
// self-attention from the kit's layers:
//   motion (B, P, T) -> per frame Linear(P -> E) + sinusoidal positional encoding -> 2 x nn::TransformerEncoderLayer
//   -> mean over time -> Linear(E -> C + S) -> e = [content | LayerNorm(S)(style)]
// It models freemo::model::MotionEncoder, so FreeMo takes it in place of LstmMotionEncoder. A header of its own, so
// other programs (bench/bench_generators.cpp) compose it too.
#pragma once

#include <cmath>
#include <cstddef>
#include <string>
#include <xtensor/xmanipulation.hpp>

#include "freemo/core/random.hpp"
#include "freemo/core/tensor.hpp"
#include "freemo/nn/layer.hpp"
#include "freemo/nn/linear.hpp"
#include "freemo/nn/norm.hpp"
#include "freemo/nn/sequential.hpp"
#include "freemo/nn/transformer.hpp"

namespace extension {

namespace nn = freemo::nn;
using freemo::Tensor;

template <std::size_t P, std::size_t E, std::size_t Heads, std::size_t FF, std::size_t C, std::size_t S, class T>
struct AttentionMotionEncoder {
  using scalar_type = T;
  static constexpr std::size_t pose_dim = P, content_dim = C, style_dim = S;
  static constexpr Eigen::Index style_cols = S;
  using Input = nn::Linear<P, E, T>;
  using Layers = nn::Sequential<nn::TransformerEncoderLayer<E, Heads, FF, T>,  // "layers.0.*", "layers.1.*", as
                                nn::TransformerEncoderLayer<E, Heads, FF, T>>;  // torch's nn.TransformerEncoder
  using Fc = nn::Linear<E, C + S, T>;
  using Norm = nn::LayerNorm<S, T>;
  static constexpr std::size_t layers_at = Input::parameter_count, fc_at = layers_at + Layers::parameter_count,
                               norm_at = fc_at + Fc::parameter_count, parameter_count = norm_at + Norm::parameter_count;

  Layers layers{};  // torch's defaults: post-norm, dropout 0.1

  struct workspace_type {
    typename Layers::workspace_type layers;
    typename Norm::workspace_type norm;
    nn::NoWorkspace plain;
    Tensor<T> x, h0, h, pooled, raw, style_raw, style, g_style, g_style_raw, g_raw, g_pooled, g_h, g_h0, g_x;
  };

  static std::string type_name() {
    return "AttentionMotionEncoder<" + std::to_string(P) + "," + std::to_string(E) + ">";
  }

  void describe(nn::ParameterTable& t, const nn::Scope& s) const {
    Input{}.describe(t, s.child("input", 0, 0));
    layers.describe(t, s.child("layers", layers_at, 0));
    Fc{}.describe(t, s.child("fc", fc_at, 0));
    Norm{}.describe(t, s.child("style_norm", norm_at, 0));
  }
  void initialize(T* p, T*, freemo::Rng& rng) const {
    Input{}.initialize(p, nullptr, rng);
    layers.initialize(p + layers_at, nullptr, rng);
    Fc{}.initialize(p + fc_at, nullptr, rng);
    Norm{}.initialize(p + norm_at, nullptr, rng);
  }

  void forward(const nn::Context& ctx, nn::Weights<T> w, const Tensor<T>& motion, Tensor<T>& e,
               workspace_type& ws) const {
    if (motion.dimension() != 3 || motion.shape()[1] != P || motion.shape()[2] == 0)
      freemo::require_shape(type_name(), "motion", motion, {0, P, 1});
    const std::size_t B = motion.shape()[0], L = motion.shape()[2];
    ws.x = xt::transpose(motion, {2, 0, 1});  // (L, B, P): the attention layers are time-major
    Input{}.forward(ctx, w, ws.x, ws.h0, ws.plain);
    for (std::size_t t = 0; t < L; ++t)  // PE(t, 2i) = sin(t / 10000^(2i/E)), PE(t, 2i+1) = cos(...)
      for (std::size_t b = 0; b < B; ++b)
        for (std::size_t i = 0; i < E; ++i) {
          const double angle = static_cast<double>(t) / std::pow(10000.0, static_cast<double>(i - i % 2) / E);
          ws.h0(t, b, i) += static_cast<T>(i % 2 ? std::cos(angle) : std::sin(angle));
        }
    layers.forward(ctx.child(0), w.at(layers_at, 0), ws.h0, ws.h, ws.layers);
    freemo::ensure_shape(ws.pooled, {B, E});  // the mean over time: rows of the (L, B E) matrix
    freemo::as_vector(ws.pooled) = freemo::matrix_at(ws.h.data(), L, B * E).colwise().mean().transpose();
    Fc{}.forward(ctx, w.at(fc_at, 0), ws.pooled, ws.raw, ws.plain);
    freemo::ensure_shape(ws.style_raw, {B, S});
    freemo::as_matrix(ws.style_raw) = freemo::as_matrix(ws.raw).rightCols(style_cols);
    Norm{}.forward(ctx, w.at(norm_at, 0), ws.style_raw, ws.style, ws.norm);
    e = ws.raw;
    freemo::as_matrix(e).rightCols(style_cols) = freemo::as_matrix(ws.style);
  }

  // After forward with the same workspace (which holds the motion, time-major, in ws.x).
  void backward(nn::Weights<T> w, T* grads, const Tensor<T>&, const Tensor<T>& e, const Tensor<T>& ge,
                Tensor<T>* gmotion, workspace_type& ws) const {
    freemo::require_same_shape(type_name(), "embedding gradient", ge, "embedding", e);
    const std::size_t B = ws.pooled.shape()[0], L = ws.h.shape()[0];
    freemo::ensure_shape(ws.g_style, {B, S});
    freemo::as_matrix(ws.g_style) = freemo::as_matrix(ge).rightCols(style_cols);
    Norm{}.backward(w.at(norm_at, 0), grads + norm_at, ws.style_raw, ws.style, ws.g_style, &ws.g_style_raw, ws.norm);
    ws.g_raw = ge;
    freemo::as_matrix(ws.g_raw).rightCols(style_cols) = freemo::as_matrix(ws.g_style_raw);
    Fc{}.backward(w.at(fc_at, 0), grads + fc_at, ws.pooled, ws.raw, ws.g_raw, &ws.g_pooled, ws.plain);
    freemo::ensure_shape_like(ws.g_h, ws.h);  // every time step gets 1/L of the mean's gradient
    freemo::matrix_at(ws.g_h.data(), L, B * E).rowwise() = freemo::as_vector(ws.g_pooled).transpose() / T(L);
    layers.backward(w.at(layers_at, 0), grads + layers_at, ws.h0, ws.h, ws.g_h, &ws.g_h0, ws.layers);
    Input{}.backward(w, grads, ws.x, ws.h0, ws.g_h0, gmotion ? &ws.g_x : nullptr, ws.plain);
    if (gmotion) *gmotion = xt::transpose(ws.g_x, {1, 2, 0});
  }
};

}  // namespace extension
