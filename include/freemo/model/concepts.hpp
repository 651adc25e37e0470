// The roles of the FreeMo model as C++20 concepts, one per policy a user may swap:
//
//   MotionEncoder     f_enc: motion chunk (B, P, T) -> embedding e (B, E) = [content (B, C) | style (B, S)]
//   PosteriorEncoder  h_enc: (his style, fut style) -> (mu, logvar), each (B, L)
//   LatentDecoder     h_dec: (z, his embedding) -> a decoder code of the policy's own type (`code_type`; the paper
//                     model's DecoderCode: an LSTM state and the decoder input); also the reconstruction path
//                     (embedding -> code) used by L_reg
//   MotionDecoder     f_dec: the latent decoder's code -> motion chunk (B, P, T)
//   Prior             p(z): sampling z (B, L) from a seeded freemo::Rng, and the divergence of the posterior from it
//                     (the c = 1 term of L_vae) with its gradients; may have trainable parameters
//   RhythmGenerator   G_r: audio chunk (B, A, La) -> rhythmic motion (B, P, T)
//   SwitchDetector    c_i per chunk (1: pose-mode transition, 0: same mode)
//
// Paper: FreeMo (CVPR 2022) sec. 3.1-3.3, Fig. 2; official code: Oct-2021 nets/Core.py (the paper model "(A)").
// Each `check_*<P>()` tests the requirements in order and stops at the first one a policy lacks, with one sentence
// naming it (an `if constexpr` chain, so no other message of the role follows); the composition points
// (PoseModeBranch, RhythmicBranch, FreeMo) call them.
//
// Conventions shared by every role (those of the nn layer contract, freemo/nn/layer.hpp): a policy is an immutable
// description with compile-time sizes; its parameters live in the model's one flat buffer and reach it as
// `Weights<T>` (params pointer at the policy's offset); per-call state lives in the policy's `workspace_type`;
// parameter gradients ACCUMULATE into `grads` (+=); input gradients are WRITTEN (=), a null pointer skips them.
// A policy with parameters names them with `describe(ParameterTable&, const Scope&)` and initialises them with
// `initialize(T* params, T* buffers, Rng&)`.
#pragma once

#include <algorithm>
#include <cmath>
#include <concepts>
#include <cstddef>
#include <string>
#include <type_traits>
#include <vector>

#include "freemo/core/random.hpp"
#include "freemo/core/tensor.hpp"
#include "freemo/core/traits.hpp"
#include "freemo/nn/layer.hpp"
#include "freemo/nn/loss.hpp"
#include "freemo/nn/recurrent.hpp"

namespace freemo::model {

using nn::Context;
using nn::ParameterTable;
using nn::Scope;
using nn::Weights;

/// What the paper model's latent decoder hands its motion decoder: an initial recurrent state (h, c; each (B, H))
/// and the decoder's per-step input (B, I) (the paper model feeds the new style code at every step). In a gradient,
/// an empty member stands for zeros. Another latent decoder may hand any default-constructible type of its own
/// (its `code_type`), which its motion decoder then takes.
template <class T>
struct DecoderCode {
  nn::RecurrentState<T> state;
  Tensor<T> input;
};

/// The code type a latent decoder hands the motion decoder: `D::code_type`, or DecoderCode<T> when it names none.
template <class D>
struct latent_code {
  using type = DecoderCode<typename D::scalar_type>;
};
template <class D>
  requires requires { typename D::code_type; }
struct latent_code<D> {
  using type = typename D::code_type;
};
template <class D>
using latent_code_t = typename latent_code<D>::type;

/// Settings of a prior's divergence term that come from the objective (LossOptions).
struct DivergenceOptions {
  double tolerance = 0.0;  ///< the standard normal prior's KL gate (official KLLoss); other priors may ignore it
};

/// Gradients of a divergence with respect to the posterior's mean, log-variance and reparameterised draw z (each
/// (B, L), written; an empty `z` stands for zeros, as for a closed-form divergence that does not use the draw).
template <class T>
struct DivergenceGradients {
  Tensor<T> mu, logvar, z;
};

/// A part of the model: scalar type, workspace, and (when it has parameters) describe/initialize.
template <class P>
concept Part = requires {
  typename P::scalar_type;
  typename P::workspace_type;
} && std::floating_point<typename P::scalar_type> && std::default_initializable<typename P::workspace_type> &&
               (nn::parameter_count_v<P> == 0 || (nn::detail::has_describe<P> && nn::detail::has_initialize<P>));

namespace role_detail {

template <class P>
concept has_scalar = requires { typename P::scalar_type; } && std::floating_point<typename P::scalar_type>;
template <class P>
concept has_workspace =
    requires { typename P::workspace_type; } && std::default_initializable<typename P::workspace_type>;
template <class P>
concept named_if_trained =
    nn::parameter_count_v<P> == 0 || (nn::detail::has_describe<P> && nn::detail::has_initialize<P>);

template <class H, class T = typename H::scalar_type, class W = typename H::workspace_type>
concept posterior_forward = requires(const H& h, const Context& ctx, Weights<T> w, const Tensor<T>& x, Tensor<T>& y,
                                     W& ws) { h.forward(ctx, w, x, x, y, y, ws); };
template <class H, class T = typename H::scalar_type, class W = typename H::workspace_type>
concept posterior_backward = requires(const H& h, Weights<T> w, T* g, const Tensor<T>& x, Tensor<T>* gx, W& ws) {
  h.backward(w, g, x, x, gx, gx, ws);
};

template <class D, class C = latent_code_t<D>, class T = typename D::scalar_type, class W = typename D::workspace_type>
concept latent_forward = requires(const D& d, const Context& ctx, Weights<T> w, const Tensor<T>& x, C& code, W& ws) {
  d.forward(ctx, w, x, x, code, ws);
};
template <class D, class C = latent_code_t<D>, class T = typename D::scalar_type, class W = typename D::workspace_type>
concept latent_backward = requires(const D& d, Weights<T> w, T* g, const C& gcode, Tensor<T>* gx, W& ws) {
  d.backward(w, g, gcode, gx, gx, ws);
};
template <class D, class C = latent_code_t<D>, class T = typename D::scalar_type, class W = typename D::workspace_type>
concept latent_reconstruct = requires(const D& d, const Context& ctx, Weights<T> w, const Tensor<T>& x, C& code,
                                      W& ws) { d.reconstruct(ctx, w, x, code, ws); };
template <class D, class C = latent_code_t<D>, class T = typename D::scalar_type, class W = typename D::workspace_type>
concept latent_reconstruct_backward = requires(const D& d, Weights<T> w, T* g, const C& gcode, Tensor<T>* gx,
                                               W& ws) { d.reconstruct_backward(w, g, gcode, gx, ws); };

template <class F, class C, class T = typename F::scalar_type, class W = typename F::workspace_type>
concept decoder_forward = requires(const F& f, const Context& ctx, Weights<T> w, const C& code, Tensor<T>& y,
                                   std::size_t steps, W& ws) { f.forward(ctx, w, code, steps, y, ws); };
template <class F, class C, class T = typename F::scalar_type, class W = typename F::workspace_type>
concept decoder_backward = requires(const F& f, Weights<T> w, T* g, const Tensor<T>& gy, C& gcode, W& ws) {
  f.backward(w, g, gy, gcode, ws);
};

template <class P, class T = typename P::scalar_type>
concept prior_sample = requires(const P& p, Weights<T> w, Tensor<T>& z, std::size_t batch, Rng& rng) {
  p.sample(w, z, batch, rng);
};
template <class P, class T = typename P::scalar_type>
concept prior_divergence = requires(const P& p, Weights<T> w, const Tensor<T>& x, const DivergenceOptions& o,
                                    DivergenceGradients<T>* g, T* grads) {
  { p.divergence(w, x, x, x, o, g, grads) } -> std::convertible_to<double>;
};
}  // namespace role_detail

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
/// mu and logvar parameterise the diagonal Gaussian posterior q(z | tau) = N(mu, exp(logvar)) (paper eq. 4).
template <class H>
concept PosteriorEncoder = Part<H> && requires {
  { H::style_dim } -> std::convertible_to<std::size_t>;
  { H::latent_dim } -> std::convertible_to<std::size_t>;
} && role_detail::posterior_forward<H> && role_detail::posterior_backward<H>;

/// q(z | tau): the distribution the posterior encoder's two outputs parameterise (mu, logvar: each (B, L)), as
/// the objective uses it: sample(mu, logvar, eps, z) draws z from the noise eps ~ N(0, I) (the reparameterisation),
/// sample_backward(mu, logvar, eps, grad_z, grad_mu*, grad_logvar*) writes its gradients. The prior's divergence
/// (Prior::divergence) receives the same two tensors and the draw.
template <class Q, class T>
concept PosteriorDistribution = requires(const Q& q, const Tensor<T>& x, Tensor<T>& y, Tensor<T>* gx) {
  q.sample(x, x, x, y);
  q.sample_backward(x, x, x, x, gx, gx);
};

/// The diagonal Gaussian N(mu, exp(logvar)), the paper's posterior (eq. 4): z = mu + exp(logvar / 2) eps (official
/// `reparameterize`), and its log-density for Monte Carlo divergences.
struct DiagonalGaussian {
  static std::string type_name() { return "DiagonalGaussian"; }
  template <class T>
  void sample(const Tensor<T>& mu, const Tensor<T>& logvar, const Tensor<T>& eps, Tensor<T>& z) const {
    nn::reparameterize(mu, logvar, eps, z);
  }
  template <class T>
  void sample_backward(const Tensor<T>& mu, const Tensor<T>& logvar, const Tensor<T>& eps, const Tensor<T>& g_z,
                       Tensor<T>* g_mu, Tensor<T>* g_logvar) const {
    nn::reparameterize_backward(mu, logvar, eps, g_z, g_mu, g_logvar);
  }
  /// log q(z) per row (B,): sum_j -((z - mu)^2 / exp(logvar) + logvar + log 2 pi) / 2.
  template <class T>
  Tensor<T> log_density(const Tensor<T>& z, const Tensor<T>& mu, const Tensor<T>& logvar) const {
    require_same_shape("DiagonalGaussian::log_density", "z", z, "mu", mu);
    require_same_shape("DiagonalGaussian::log_density", "logvar", logvar, "mu", mu);
    const std::size_t B = mu.shape()[0], L = mu.size() / std::max<std::size_t>(B, 1);
    Tensor<T> out = Tensor<T>::from_shape({B});
    for (std::size_t b = 0; b < B; ++b) {
      double s = 0;
      for (std::size_t j = 0; j < L; ++j) {
        const double d = static_cast<double>(z.data()[b * L + j]) - static_cast<double>(mu.data()[b * L + j]);
        const double lv = static_cast<double>(logvar.data()[b * L + j]);
        s += -0.5 * (d * d * std::exp(-lv) + lv + std::log(2 * 3.14159265358979323846));
      }
      out.data()[b] = static_cast<T>(s);
    }
    return out;
  }
};

/// h_dec: forward(ctx, w, z (B,L), his_embedding (B,E), code_type&, ws) and its backward(w, grads, grad_code,
/// grad_z*, grad_his_embedding*, ws); reconstruct(ctx, w, embedding (B,E), code_type&, ws) (the reconstruction
/// path without z) and reconstruct_backward(w, grads, grad_code, grad_embedding*, ws). `code_type` (optional,
/// default DecoderCode<T>) is what the motion decoder receives; a gradient of it has the same type.
template <class D>
concept LatentDecoder = Part<D> && std::default_initializable<latent_code_t<D>> && requires {
  { D::latent_dim } -> std::convertible_to<std::size_t>;
  { D::content_dim } -> std::convertible_to<std::size_t>;
  { D::style_dim } -> std::convertible_to<std::size_t>;
} && role_detail::latent_forward<D> && role_detail::latent_backward<D> && role_detail::latent_reconstruct<D> &&
                        role_detail::latent_reconstruct_backward<D>;

/// f_dec over code type `Code`: forward(ctx, w, const Code&, steps, motion (B, pose_dim, steps), ws) and
/// backward(w, grads, grad_motion, Code& grad_code, ws) (the code's gradient is written).
template <class F, class Code = DecoderCode<typename F::scalar_type>>
concept MotionDecoder = Part<F> && requires {
  { F::pose_dim } -> std::convertible_to<std::size_t>;
} && role_detail::decoder_forward<F, Code> && role_detail::decoder_backward<F, Code>;

/// p(z). sample(w, z, batch, rng) fills z (batch, latent_dim); divergence(w, mu, logvar, z, options, g*, grads*)
/// returns the c = 1 term of L_vae, the divergence of the posterior q = N(mu, exp(logvar)) (B, L) from the prior
/// (closed form, or Monte Carlo from the reparameterised draw z), and with `g` writes its gradients with respect to
/// mu, logvar and z and ACCUMULATES the gradients of its own parameters (if any) into `grads`. A prior may have
/// trainable parameters (then describe/initialize, as any part); `w` is its slice of the model's memory.
template <class P>
concept Prior = role_detail::has_scalar<P> && role_detail::named_if_trained<P> && requires {
  { P::latent_dim } -> std::convertible_to<std::size_t>;
} && role_detail::prior_sample<P> && role_detail::prior_divergence<P>;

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

// ---- readable checks: the first missing requirement, in one sentence ----------------------------------------------

#define FREEMO_ROLE_FAIL(P, message)                         \
  static_assert(freemo::always_false<P>, message); \
  return false

template <class E>
consteval bool check_motion_encoder() {
  if constexpr (!nn::check_layer<E>()) {
    FREEMO_ROLE_FAIL(E, "freemo MotionEncoder: the policy must satisfy freemo::nn::Layer (see the message above)");
  } else if constexpr (!requires { E::pose_dim; E::content_dim; E::style_dim; }) {
    FREEMO_ROLE_FAIL(E, "freemo MotionEncoder: missing `static constexpr std::size_t pose_dim, content_dim, "
                        "style_dim`");
  } else {
    return MotionEncoder<E>;
  }
}

template <class H>
consteval bool check_posterior_encoder() {
  if constexpr (!role_detail::has_scalar<H>) {
    FREEMO_ROLE_FAIL(H, "freemo PosteriorEncoder: missing `using scalar_type = float;` (or double)");
  } else if constexpr (!role_detail::has_workspace<H>) {
    FREEMO_ROLE_FAIL(H, "freemo PosteriorEncoder: missing a default-constructible `workspace_type`");
  } else if constexpr (!role_detail::named_if_trained<H>) {
    FREEMO_ROLE_FAIL(H, "freemo PosteriorEncoder: a policy with parameters needs `describe(ParameterTable&, const "
                        "Scope&) const` and `initialize(T* params, T* buffers, Rng&) const`");
  } else if constexpr (!requires { H::style_dim; H::latent_dim; }) {
    FREEMO_ROLE_FAIL(H, "freemo PosteriorEncoder: missing `static constexpr std::size_t style_dim, latent_dim`");
  } else if constexpr (!role_detail::posterior_forward<H>) {
    FREEMO_ROLE_FAIL(H, "freemo PosteriorEncoder: missing `void forward(const Context&, Weights<T>, const Tensor<T>& "
                        "his, const Tensor<T>& fut, Tensor<T>& mu, Tensor<T>& logvar, workspace_type&) const`");
  } else if constexpr (!role_detail::posterior_backward<H>) {
    FREEMO_ROLE_FAIL(H, "freemo PosteriorEncoder: missing `void backward(Weights<T>, T* grads, const Tensor<T>& "
                        "grad_mu, const Tensor<T>& grad_logvar, Tensor<T>* grad_his, Tensor<T>* grad_fut, "
                        "workspace_type&) const`");
  } else {
    return PosteriorEncoder<H>;
  }
}

template <class D>
consteval bool check_latent_decoder() {
  if constexpr (!role_detail::has_scalar<D>) {
    FREEMO_ROLE_FAIL(D, "freemo LatentDecoder: missing `using scalar_type = float;` (or double)");
  } else if constexpr (!role_detail::has_workspace<D>) {
    FREEMO_ROLE_FAIL(D, "freemo LatentDecoder: missing a default-constructible `workspace_type`");
  } else if constexpr (!role_detail::named_if_trained<D>) {
    FREEMO_ROLE_FAIL(D, "freemo LatentDecoder: a policy with parameters needs `describe(ParameterTable&, const "
                        "Scope&) const` and `initialize(T* params, T* buffers, Rng&) const`");
  } else if constexpr (!std::default_initializable<latent_code_t<D>>) {
    FREEMO_ROLE_FAIL(D, "freemo LatentDecoder: its `code_type` must be default-constructible");
  } else if constexpr (!requires { D::latent_dim; D::content_dim; D::style_dim; }) {
    FREEMO_ROLE_FAIL(D, "freemo LatentDecoder: missing `static constexpr std::size_t latent_dim, content_dim, "
                        "style_dim`");
  } else if constexpr (!role_detail::latent_forward<D>) {
    FREEMO_ROLE_FAIL(D, "freemo LatentDecoder: missing `void forward(const Context&, Weights<T>, const Tensor<T>& z, "
                        "const Tensor<T>& his_embedding, code_type& code, workspace_type&) const`");
  } else if constexpr (!role_detail::latent_backward<D>) {
    FREEMO_ROLE_FAIL(D, "freemo LatentDecoder: missing `void backward(Weights<T>, T* grads, const code_type& "
                        "grad_code, Tensor<T>* grad_z, Tensor<T>* grad_his_embedding, workspace_type&) const`");
  } else if constexpr (!role_detail::latent_reconstruct<D>) {
    FREEMO_ROLE_FAIL(D, "freemo LatentDecoder: missing `void reconstruct(const Context&, Weights<T>, const "
                        "Tensor<T>& embedding, code_type& code, workspace_type&) const`");
  } else if constexpr (!role_detail::latent_reconstruct_backward<D>) {
    FREEMO_ROLE_FAIL(D, "freemo LatentDecoder: missing `void reconstruct_backward(Weights<T>, T* grads, const "
                        "code_type& grad_code, Tensor<T>* grad_embedding, workspace_type&) const`");
  } else {
    return LatentDecoder<D>;
  }
}

/// `Code`: the code type of the latent decoder it is composed with.
template <class F, class Code = DecoderCode<typename F::scalar_type>>
consteval bool check_motion_decoder() {
  if constexpr (!role_detail::has_scalar<F>) {
    FREEMO_ROLE_FAIL(F, "freemo MotionDecoder: missing `using scalar_type = float;` (or double)");
  } else if constexpr (!role_detail::has_workspace<F>) {
    FREEMO_ROLE_FAIL(F, "freemo MotionDecoder: missing a default-constructible `workspace_type`");
  } else if constexpr (!role_detail::named_if_trained<F>) {
    FREEMO_ROLE_FAIL(F, "freemo MotionDecoder: a policy with parameters needs `describe(ParameterTable&, const "
                        "Scope&) const` and `initialize(T* params, T* buffers, Rng&) const`");
  } else if constexpr (!requires { F::pose_dim; }) {
    FREEMO_ROLE_FAIL(F, "freemo MotionDecoder: missing `static constexpr std::size_t pose_dim`");
  } else if constexpr (!role_detail::decoder_forward<F, Code>) {
    FREEMO_ROLE_FAIL(F, "freemo MotionDecoder: missing `void forward(const Context&, Weights<T>, const Code& code, "
                        "std::size_t steps, Tensor<T>& motion, workspace_type&) const` for the latent decoder's "
                        "code type");
  } else if constexpr (!role_detail::decoder_backward<F, Code>) {
    FREEMO_ROLE_FAIL(F, "freemo MotionDecoder: missing `void backward(Weights<T>, T* grads, const Tensor<T>& "
                        "grad_motion, Code& grad_code, workspace_type&) const` for the latent decoder's code type");
  } else {
    return MotionDecoder<F, Code>;
  }
}

template <class P>
consteval bool check_prior() {
  if constexpr (!role_detail::has_scalar<P>) {
    FREEMO_ROLE_FAIL(P, "freemo Prior: missing `using scalar_type = float;` (or double)");
  } else if constexpr (!requires { P::latent_dim; }) {
    FREEMO_ROLE_FAIL(P, "freemo Prior: missing `static constexpr std::size_t latent_dim`");
  } else if constexpr (!role_detail::named_if_trained<P>) {
    FREEMO_ROLE_FAIL(P, "freemo Prior: a prior with parameters needs `describe(ParameterTable&, const Scope&) const` "
                        "and `initialize(T* params, T* buffers, Rng&) const`");
  } else if constexpr (!role_detail::prior_sample<P>) {
    FREEMO_ROLE_FAIL(P, "freemo Prior: missing `void sample(Weights<T>, Tensor<T>& z, std::size_t batch, Rng&) "
                        "const`");
  } else if constexpr (!role_detail::prior_divergence<P>) {
    FREEMO_ROLE_FAIL(P, "freemo Prior: missing `T divergence(Weights<T>, const Tensor<T>& mu, const Tensor<T>& "
                        "logvar, const Tensor<T>& z, const DivergenceOptions&, DivergenceGradients<T>* g, T* grads) "
                        "const` (the c = 1 term of L_vae and its gradients)");
  } else {
    return Prior<P>;
  }
}

template <class G>
consteval bool check_rhythm_generator() {
  if constexpr (!nn::check_layer<G>()) {
    FREEMO_ROLE_FAIL(G, "freemo RhythmGenerator: the policy must satisfy freemo::nn::Layer (see the message above)");
  } else if constexpr (!requires { G::audio_dim; G::pose_dim; }) {
    FREEMO_ROLE_FAIL(G, "freemo RhythmGenerator: missing `static constexpr std::size_t audio_dim, pose_dim`");
  } else {
    return RhythmGenerator<G>;
  }
}

template <class S>
consteval bool check_switch_detector() {
  if constexpr (!SwitchDetector<S>) {
    FREEMO_ROLE_FAIL(S, "freemo SwitchDetector: missing `codes(std::size_t n_chunks) const` returning "
                        "std::vector<int>");
  } else {
    return true;
  }
}

#undef FREEMO_ROLE_FAIL

}  // namespace freemo::model
