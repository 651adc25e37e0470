// The two branches of FreeMo (paper sec. 3.2-3.3, Fig. 2) as flat structs of named policy members, each checked
// against its role's concept at this composition point, with compile-time offsets into the model's one parameter
// buffer and PyTorch-like dotted names ("encoder.rnn.weight_ih_l0", ...).
//
//   PoseModeBranch<Enc, PostEnc, LatDec, Dec, Prior, Q>  members encoder, posterior, latent_decoder, decoder, prior
//                                                     and the posterior distribution Q (DiagonalGaussian by default)
//                                                     (parameters in that order; a prior may have its own)
//   RhythmicBranch<Gr>                                member generator
#pragma once

#include <cstddef>
#include <string>
#include <type_traits>

#include "freemo/model/concepts.hpp"
#include "freemo/model/parts.hpp"

namespace freemo::model {

/// Checks the five policies of a pose-mode branch, role by role and then their agreement, stopping at the first
/// failure (one message).
template <class Enc, class PostEnc, class LatDec, class Dec, class Pr>
consteval bool check_pose_mode_branch() {
  if constexpr (!check_motion_encoder<Enc>() || !check_posterior_encoder<PostEnc>() ||
                !check_latent_decoder<LatDec>()) {
    return false;
  } else if constexpr (!check_motion_decoder<Dec, latent_code_t<LatDec>>() || !check_prior<Pr>()) {
    return false;
  } else if constexpr (!(std::is_same_v<typename PostEnc::scalar_type, typename Enc::scalar_type> &&
                         std::is_same_v<typename LatDec::scalar_type, typename Enc::scalar_type> &&
                         std::is_same_v<typename Dec::scalar_type, typename Enc::scalar_type> &&
                         std::is_same_v<typename Pr::scalar_type, typename Enc::scalar_type>)) {
    static_assert(freemo::always_false<Enc>, "PoseModeBranch: all policies must use the same scalar_type");
    return false;
  } else if constexpr (PostEnc::style_dim != Enc::style_dim) {
    static_assert(freemo::always_false<Enc>, "PoseModeBranch: posterior style_dim != encoder style_dim");
    return false;
  } else if constexpr (LatDec::content_dim != Enc::content_dim || LatDec::style_dim != Enc::style_dim) {
    static_assert(freemo::always_false<Enc>,
                  "PoseModeBranch: latent decoder content/style sizes differ from the encoder's");
    return false;
  } else if constexpr (LatDec::latent_dim != PostEnc::latent_dim || Pr::latent_dim != PostEnc::latent_dim) {
    static_assert(freemo::always_false<Enc>,
                  "PoseModeBranch: posterior, latent decoder and prior must agree on latent_dim");
    return false;
  } else if constexpr (Dec::pose_dim != Enc::pose_dim) {
    static_assert(freemo::always_false<Enc>, "PoseModeBranch: decoder pose_dim != encoder pose_dim");
    return false;
  } else {
    return true;
  }
}

template <class Enc, class PostEnc, class LatDec, class Dec, class Pr, class Q = DiagonalGaussian>
struct PoseModeBranch {
  static_assert(check_pose_mode_branch<Enc, PostEnc, LatDec, Dec, Pr>(),
                "PoseModeBranch<Enc, PostEnc, LatDec, Dec, Prior>: see the first message above");
  static_assert(PosteriorDistribution<Q, typename Enc::scalar_type>,
                "freemo PosteriorDistribution: missing `void sample(const Tensor<T>& mu, const Tensor<T>& logvar, const "
                "Tensor<T>& eps, Tensor<T>& z) const` or `void sample_backward(mu, logvar, eps, const Tensor<T>& "
                "grad_z, Tensor<T>* grad_mu, Tensor<T>* grad_logvar) const`");
  using scalar_type = typename Enc::scalar_type;
  using T = scalar_type;

  static constexpr std::size_t pose_dim = Enc::pose_dim, content_dim = Enc::content_dim,
                               style_dim = Enc::style_dim, latent_dim = PostEnc::latent_dim;
  using code_type = latent_code_t<LatDec>;
  // The prior comes last, so a prior without parameters leaves the paper model's layout (and its checkpoints) as is.
  Enc encoder{};
  PostEnc posterior{};
  LatDec latent_decoder{};
  Dec decoder{};
  Pr prior{};
  Q distribution{};  ///< q(z | tau) over the posterior encoder's outputs (no parameters)
  using distribution_type = Q;

  using members = detail::Members<detail::Member<"encoder", &PoseModeBranch::encoder>,
                                  detail::Member<"posterior", &PoseModeBranch::posterior>,
                                  detail::Member<"latent_decoder", &PoseModeBranch::latent_decoder>,
                                  detail::Member<"decoder", &PoseModeBranch::decoder>,
                                  detail::Member<"prior", &PoseModeBranch::prior>>;
  static constexpr auto off = members::param_offsets;
  static constexpr std::size_t parameter_count = members::parameter_count;
  static constexpr auto boff = members::buffer_offsets;
  static constexpr std::size_t buffer_count = members::buffer_count;

  void describe(ParameterTable& t, const Scope& s) const { members::describe(*this, t, s); }
  void initialize(T* p, T* b, Rng& rng) const { members::initialize(*this, p, b, rng); }
};

template <class Gr>
struct RhythmicBranch {
  static_assert(check_rhythm_generator<Gr>(), "RhythmicBranch: Gr must model freemo::model::RhythmGenerator");
  using scalar_type = typename Gr::scalar_type;
  using T = scalar_type;
  static constexpr std::size_t audio_dim = Gr::audio_dim, pose_dim = Gr::pose_dim;
  static constexpr std::size_t parameter_count = nn::parameter_count_v<Gr>;
  static constexpr std::size_t buffer_count = nn::buffer_count_v<Gr>;

  Gr generator{};

  void describe(ParameterTable& t, const Scope& s) const { detail::describe_at(generator, t, s, "generator", 0, 0); }
  void initialize(T* p, T* b, Rng& rng) const { detail::initialize_at(generator, p, rng, 0, b, 0); }
};

}  // namespace freemo::model
