// The roles of the FreeMo model as C++20 concepts, one per policy a user may swap:
//
//   MotionEncoder     f_enc: motion chunk (B, P, T) -> embedding e (B, E) = [content (B, C) | style (B, S)]
//   PosteriorEncoder  h_enc: (his style, fut style) -> (mu, logvar), each (B, L)
//   LatentDecoder     h_dec: (z, his embedding) -> DecoderCode (initial state + decoder input); also the
//                     reconstruction path (embedding -> DecoderCode) used by L_reg
//   MotionDecoder     f_dec: DecoderCode -> motion chunk (B, P, T)
//   Prior             p(z): sampling z (B, L) from a seeded freemo::Rng
//   RhythmGenerator   G_r: audio chunk (B, A, La) -> rhythmic motion (B, P, T)
//   SwitchDetector    c_i per chunk (1: pose-mode transition, 0: same mode)
//
// Paper: FreeMo (CVPR 2022) sec. 3.1-3.3, Fig. 2; official code: Oct-2021 nets/Core.py (the paper model "(A)").
// Each `check_*<P>()` states, requirement by requirement, what a policy lacks (as freemo::nn::check_layer does), so
// a wrong policy gives one readable sentence at the composition point instead of a page of instantiations.
//
// Conventions shared by every role (those of the nn layer contract, freemo/nn/layer.hpp): a policy is an immutable
// description with compile-time sizes; its parameters live in the model's one flat buffer and reach it as
// `Weights<T>` (params pointer at the policy's offset); per-call state lives in the policy's `workspace_type`;
// parameter gradients ACCUMULATE into `grads` (+=); input gradients are WRITTEN (=), a null pointer skips them.
// A policy with parameters names them with `describe(ParameterTable&, const Scope&)` and initialises them with
// `initialize(T* params, T* buffers, Rng&)`.
#pragma once

#include <concepts>
#include <cstddef>
#include <type_traits>
#include <vector>

#include "freemo/core/random.hpp"
#include "freemo/core/tensor.hpp"
#include "freemo/nn/layer.hpp"
#include "freemo/nn/recurrent.hpp"

namespace freemo::model {

using nn::Context;
using nn::ParameterTable;
using nn::Scope;
using nn::Weights;

/// What the latent decoder hands the motion decoder: an initial recurrent state (h, c; each (B, H)) and the
/// decoder's per-step input (B, I) (the paper model feeds the new style code at every step). In a gradient, an
/// empty member stands for zeros.
template <class T>
struct DecoderCode {
  nn::RecurrentState<T> state;
  Tensor<T> input;
};

/// A part of the model: scalar type, workspace, and (when it has parameters) describe/initialize.
template <class P>
concept Part = requires {
  typename P::scalar_type;
  typename P::workspace_type;
} && std::floating_point<typename P::scalar_type> && std::default_initializable<typename P::workspace_type> &&
               (nn::parameter_count_v<P> == 0 || (nn::detail::has_describe<P> && nn::detail::has_initialize<P>));

/// f_enc. An nn::Layer from a motion chunk (B, pose_dim, T) to the embedding (B, content_dim + style_dim), whose
/// style half is already normalised (the paper model applies LayerNorm to it), plus its sizes.
template <class E>
concept MotionEncoder = nn::Layer<E> && requires {
  { E::pose_dim } -> std::convertible_to<std::size_t>;
  { E::content_dim } -> std::convertible_to<std::size_t>;
  { E::style_dim } -> std::convertible_to<std::size_t>;
};

/// h_enc: forward(ctx, w, his_style (B,S), fut_style (B,S), mu (B,L), logvar (B,L), ws);
/// backward(w, grads, grad_mu, grad_logvar, grad_his* , grad_fut*, ws) after a forward with the same workspace.
template <class H, class T = typename H::scalar_type, class W = typename H::workspace_type>
concept PosteriorEncoder =
    Part<H> && requires(const H& h, const Context& ctx, Weights<T> w, T* g, const Tensor<T>& x, Tensor<T>& y,
                        Tensor<T>* gx, W& ws) {
      { H::style_dim } -> std::convertible_to<std::size_t>;
      { H::latent_dim } -> std::convertible_to<std::size_t>;
      h.forward(ctx, w, x, x, y, y, ws);
      h.backward(w, g, x, x, gx, gx, ws);
    };

/// h_dec: forward(ctx, w, z (B,L), his_embedding (B,E), DecoderCode&, ws) and its backward(w, grads, grad_code,
/// grad_z*, grad_his_embedding*, ws); reconstruct(ctx, w, embedding (B,E), DecoderCode&, ws) (the reconstruction
/// path without z) and reconstruct_backward(w, grads, grad_code, grad_embedding*, ws).
template <class D, class T = typename D::scalar_type, class W = typename D::workspace_type>
concept LatentDecoder =
    Part<D> && requires(const D& d, const Context& ctx, Weights<T> w, T* g, const Tensor<T>& x, Tensor<T>* gx,
                        DecoderCode<T>& code, const DecoderCode<T>& gcode, W& ws) {
      { D::latent_dim } -> std::convertible_to<std::size_t>;
      { D::content_dim } -> std::convertible_to<std::size_t>;
      { D::style_dim } -> std::convertible_to<std::size_t>;
      d.forward(ctx, w, x, x, code, ws);
      d.backward(w, g, gcode, gx, gx, ws);
      d.reconstruct(ctx, w, x, code, ws);
      d.reconstruct_backward(w, g, gcode, gx, ws);
    };

/// f_dec: forward(ctx, w, const DecoderCode&, steps, motion (B, pose_dim, steps), ws) and
/// backward(w, grads, grad_motion, DecoderCode& grad_code, ws) (the code's gradient is written).
template <class F, class T = typename F::scalar_type, class W = typename F::workspace_type>
concept MotionDecoder =
    Part<F> && requires(const F& f, const Context& ctx, Weights<T> w, T* g, const DecoderCode<T>& code,
                        DecoderCode<T>& gcode, const Tensor<T>& x, Tensor<T>& y, std::size_t steps, W& ws) {
      { F::pose_dim } -> std::convertible_to<std::size_t>;
      f.forward(ctx, w, code, steps, y, ws);
      f.backward(w, g, x, gcode, ws);
    };

/// p(z): sample(z, batch, rng) fills z with shape (batch, latent_dim). Priors hold no trainable parameters.
template <class P, class T = typename P::scalar_type>
concept Prior = std::floating_point<T> && nn::parameter_count_v<P> == 0 &&
                requires(const P& p, Tensor<T>& z, std::size_t batch, Rng& rng) {
                  { P::latent_dim } -> std::convertible_to<std::size_t>;
                  p.sample(z, batch, rng);
                };

/// G_r: an nn::Layer from an audio chunk (B, audio_dim, La) to rhythmic motion (B, pose_dim, T).
template <class G>
concept RhythmGenerator = nn::Layer<G> && requires {
  { G::audio_dim } -> std::convertible_to<std::size_t>;
  { G::pose_dim } -> std::convertible_to<std::size_t>;
};

/// c_i per chunk: codes(n_chunks) gives one 0/1 per chunk (paper sec. 3.1; official src/nets/utils.py parse_audio).
template <class S>
concept SwitchDetector = requires(const S& s) {
  { s.codes(std::size_t{}) } -> std::convertible_to<std::vector<int>>;
};

// ---- readable checks ------------------------------------------------------------------------------------------------

template <class E>
consteval bool check_motion_encoder() {
  static_assert(nn::check_layer<E>(), "freemo MotionEncoder: the policy must satisfy freemo::nn::Layer");
  static_assert(requires { E::pose_dim; E::content_dim; E::style_dim; },
                "freemo MotionEncoder: missing `static constexpr std::size_t pose_dim, content_dim, style_dim`");
  return MotionEncoder<E>;
}

template <class H>
consteval bool check_posterior_encoder() {
  static_assert(Part<H>, "freemo PosteriorEncoder: needs scalar_type, a default-constructible workspace_type and, "
                         "with parameters, describe/initialize");
  static_assert(requires { H::style_dim; H::latent_dim; },
                "freemo PosteriorEncoder: missing `static constexpr std::size_t style_dim, latent_dim`");
  static_assert(PosteriorEncoder<H>,
                "freemo PosteriorEncoder: missing `void forward(const Context&, Weights<T>, const Tensor<T>& his, "
                "const Tensor<T>& fut, Tensor<T>& mu, Tensor<T>& logvar, workspace_type&) const` or `void "
                "backward(Weights<T>, T* grads, const Tensor<T>& grad_mu, const Tensor<T>& grad_logvar, "
                "Tensor<T>* grad_his, Tensor<T>* grad_fut, workspace_type&) const`");
  return PosteriorEncoder<H>;
}

template <class D>
consteval bool check_latent_decoder() {
  static_assert(Part<D>, "freemo LatentDecoder: needs scalar_type, a default-constructible workspace_type and, "
                         "with parameters, describe/initialize");
  static_assert(requires { D::latent_dim; D::content_dim; D::style_dim; },
                "freemo LatentDecoder: missing `static constexpr std::size_t latent_dim, content_dim, style_dim`");
  static_assert(LatentDecoder<D>,
                "freemo LatentDecoder: missing forward(ctx, w, z, his_embedding, DecoderCode<T>&, ws), "
                "backward(w, grads, const DecoderCode<T>&, Tensor<T>* grad_z, Tensor<T>* grad_his, ws), "
                "reconstruct(ctx, w, embedding, DecoderCode<T>&, ws) or reconstruct_backward(w, grads, "
                "const DecoderCode<T>&, Tensor<T>* grad_embedding, ws)");
  return LatentDecoder<D>;
}

template <class F>
consteval bool check_motion_decoder() {
  static_assert(Part<F>, "freemo MotionDecoder: needs scalar_type, a default-constructible workspace_type and, "
                         "with parameters, describe/initialize");
  static_assert(requires { F::pose_dim; }, "freemo MotionDecoder: missing `static constexpr std::size_t pose_dim`");
  static_assert(MotionDecoder<F>,
                "freemo MotionDecoder: missing `void forward(const Context&, Weights<T>, const DecoderCode<T>&, "
                "std::size_t steps, Tensor<T>& motion, workspace_type&) const` or `void backward(Weights<T>, T* "
                "grads, const Tensor<T>& grad_motion, DecoderCode<T>& grad_code, workspace_type&) const`");
  return MotionDecoder<F>;
}

template <class P>
consteval bool check_prior() {
  static_assert(requires { typename P::scalar_type; }, "freemo Prior: missing `using scalar_type = float;`");
  static_assert(nn::parameter_count_v<P> == 0, "freemo Prior: a prior holds no trainable parameters");
  static_assert(requires { P::latent_dim; }, "freemo Prior: missing `static constexpr std::size_t latent_dim`");
  static_assert(Prior<P>, "freemo Prior: missing `void sample(Tensor<T>& z, std::size_t batch, Rng&) const`");
  return Prior<P>;
}

template <class G>
consteval bool check_rhythm_generator() {
  static_assert(nn::check_layer<G>(), "freemo RhythmGenerator: the policy must satisfy freemo::nn::Layer");
  static_assert(requires { G::audio_dim; G::pose_dim; },
                "freemo RhythmGenerator: missing `static constexpr std::size_t audio_dim, pose_dim`");
  return RhythmGenerator<G>;
}

template <class S>
consteval bool check_switch_detector() {
  static_assert(SwitchDetector<S>,
                "freemo SwitchDetector: missing `codes(std::size_t n_chunks) const` returning std::vector<int>");
  return SwitchDetector<S>;
}

}  // namespace freemo::model
