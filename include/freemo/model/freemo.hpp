// FreeMo<PoseBranch, RhythmBranch>: the whole model (paper sec. 3, Fig. 2) as a flat struct of its two branches,
// the forward and backward of the training objective of one batch of windows of one mode (official HEAD
// freeMo_dev.py L692-832 loss structure with the paper model's paths), one prediction step for inference
// (official generate_on_audio.py `evaluate`, freeMo_dev.py infer_on_audio L834-916), and `Parameters<Net>`, the one
// contiguous parameter and gradient buffer with named views.
//
// Modes (switch label c_i): trans (c = 1): z = mu + exp(logvar / 2) eps in training, z ~ prior at inference;
// zero (c = 0): z = 0 and the rhythm G_r(audio) is added to the pose-mode prediction.
// The struct is const during forward and backward: all per-call state is in `Workspace`, so threads share it.
#pragma once

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <tuple>
#include <type_traits>
#include <utility>
#include <vector>

#include "freemo/core/error.hpp"
#include "freemo/core/random.hpp"
#include "freemo/model/branches.hpp"
#include "freemo/model/fp32_parts.hpp"
#include "freemo/model/losses.hpp"
#include "freemo/nn/loss.hpp"
#include "freemo/nn/model.hpp"
#include "freemo/nn/parameter_store.hpp"
#include "freemo/nn/precision.hpp"

namespace freemo::model {

/// One batch of training windows: M_{i-1}, M_i (B, P, T), the confidences of M_i (`confidence`) and of M_{i-1}
/// (`history_confidence`; each empty: all ones; 0 marks a missing point, left out of the losses), the audio chunk of
/// M_i (B, A, La; needed in zero mode) and the reparameterisation noise eps (B, L) (empty: drawn from ctx.seed).
/// `latent = false` trains the model with its VAE removed (the deterministic regression baseline of paper Table 1):
/// z = 0 in trans windows too and no L_vae in either mode, so the posterior gets no gradient.
/// `fp32_forward`: the parts whose forward products stay fp32 when the calling thread's products are bf16
/// (model/fp32_parts.hpp: the motion encoder and the posterior unless told otherwise).
template <class T>
struct Window {
  Tensor<T> history;
  Tensor<T> future;
  Tensor<T> confidence;
  Tensor<T> audio;
  Tensor<T> noise;
  bool latent = true;
  Tensor<T> history_confidence{};  ///< after these, so {history, future, confidence, audio, noise} still initialises
  Fp32Parts fp32_forward = default_fp32_forward;
};

/// What a training forward produced.
template <class T>
struct Outputs {
  Tensor<T> prediction;       ///< (B, P, T): pose-mode prediction (+ rhythm in zero mode)
  Tensor<T> pose_prediction;  ///< f_dec(h_dec(z, e_{i-1}))
  Tensor<T> rhythm;           ///< G_r(audio) (zero mode; empty after a trans-mode batch)
  Tensor<T> rhythm_memory;    ///< the zero mode's rhythm buffer, kept while a trans-mode batch leaves `rhythm` empty
  Tensor<T> mu, logvar, z;    ///< (B, L)
  Tensor<T> recon_history, recon_future;  ///< L_reg reconstructions
  Tensor<T> e_history, e_future;          ///< embeddings
};

/// The gradients of the weighted total loss with respect to the outputs a backward needs (FreeMo::loss).
template <class T>
struct LossGradients {
  Tensor<T> prediction;                   ///< d total / d prediction (B, P, T); after FreeMo::loss, of the pose-mode
                                          ///< prediction (the fusion's backward applied in zero mode)
  Tensor<T> rhythm;                       ///< d total / d G_r output (zero mode; empty in trans mode)
  Tensor<T> mu, logvar;                   ///< (B, L): the L_vae part (the reparameterisation's is added in backward)
  Tensor<T> z;                            ///< (B, L): the divergence's gradient through the draw (empty: none)
  Tensor<T> recon_history, recon_future;  ///< L_reg
};

/// FreeMo::loss's temporaries, kept between calls so a training step's steady state allocates nothing.
template <class T>
struct LossWorkspace {
  Tensor<T> g_velocity, rec_mask, future_present, history_present, centred_future, g_pose, g_fused_rhythm;
  DivergenceGradients<T> divergence;
  AlignedVector<T> prior_gradient;
};

// ---- the objective ---------------------------------------------------------------------------------------------

/// A loss term of one's own, added to the paper's by PaperObjective<Term...>:
///   static std::string name();                      its column in logs and progress
///   double weight_at(std::uint64_t step) const;     its weight schedule (a LossWeight's `at` fits)
///   bool applies(Mode) const;                       whether it is part of a mode's objective
///   double value(Mode, const Window<T>&, const Outputs<T>&, LossGradients<T>* g) const
///       its unweighted value over the whole batch; with `g`, WRITES its gradients with respect to the outputs it
///       uses into g's members (prediction, rhythm, mu, logvar, z, recon_history, recon_future; the others stay
///       empty, standing for zeros). The objective weights them and adds them to the paper terms' gradients.
template <class L, class T>
concept LossTerm = requires(const L& l, Mode mode, const Window<T>& in, const Outputs<T>& out, LossGradients<T>* g,
                            std::uint64_t step) {
  { L::name() } -> std::convertible_to<std::string>;
  { l.weight_at(step) } -> std::convertible_to<double>;
  { l.applies(mode) } -> std::convertible_to<bool>;
  { l.value(mode, in, out, g) } -> std::convertible_to<double>;
};

/// The first member a loss term lacks, in one sentence.
template <class L, class T>
consteval bool check_loss_term() {
  if constexpr (!requires { { L::name() } -> std::convertible_to<std::string>; }) {
    static_assert(freemo::always_false<L>, "freemo LossTerm: missing `static std::string name()`");
    return false;
  } else if constexpr (!requires(const L& l, std::uint64_t step) {
                         { l.weight_at(step) } -> std::convertible_to<double>;
                       }) {
    static_assert(freemo::always_false<L>, "freemo LossTerm: missing `double weight_at(std::uint64_t step) const`");
    return false;
  } else if constexpr (!requires(const L& l, Mode m) { { l.applies(m) } -> std::convertible_to<bool>; }) {
    static_assert(freemo::always_false<L>, "freemo LossTerm: missing `bool applies(Mode) const`");
    return false;
  } else if constexpr (!LossTerm<L, T>) {
    static_assert(freemo::always_false<L>,
                  "freemo LossTerm: missing `double value(Mode, const Window<T>&, const Outputs<T>&, "
                  "LossGradients<T>* g) const`");
    return false;
  } else {
    return true;
  }
}

/// The paper's objective (FreeMo::loss: L_rec, L_vae, L_r, L_reg and the velocity loss, paper eq. 5-11) plus the
/// terms `Extra...` of one's own, in that order.
template <class... Extra>
struct PaperObjective {
  std::tuple<Extra...> extra{};
  /// ",+name" per extra term (part of the model's type name, so a checkpoint names the objective it was made with).
  static std::string type_suffix() { return (std::string() + ... + (",+" + Extra::name())); }
};

// ---- the fusion of the two branches ------------------------------------------------------------------------------

/// How the two branches' outputs make the prediction of a c = 0 chunk (paper sec. 3: M_i = the pose mode plus the
/// rhythmic dynamics): forward(pose (B, P, T), rhythm (B, P, T), prediction) and backward(pose, rhythm, grad_prediction,
/// grad_pose*, grad_rhythm*) (written). A fusion holds no parameters.
template <class F, class T>
concept BranchFusion = requires(const F& f, const Tensor<T>& x, Tensor<T>& y, Tensor<T>* gx) {
  f.forward(x, x, y);
  f.backward(x, x, x, gx, gx);
};

/// The fusion's first missing member, in one sentence (a static_assert; nothing else follows it).
template <class F, class T>
consteval bool check_branch_fusion() {
  if constexpr (!requires(const F& f, const Tensor<T>& x, Tensor<T>& y) { f.forward(x, x, y); }) {
    static_assert(freemo::always_false<F>, "freemo BranchFusion: missing `void forward(const Tensor<T>& pose, const "
                                           "Tensor<T>& rhythm, Tensor<T>& prediction) const`");
    return false;
  } else if constexpr (!requires(const F& f, const Tensor<T>& x, Tensor<T>* gx) { f.backward(x, x, x, gx, gx); }) {
    static_assert(freemo::always_false<F>,
                  "freemo BranchFusion: missing `void backward(const Tensor<T>& pose, const Tensor<T>& rhythm, const "
                  "Tensor<T>& grad_prediction, Tensor<T>* grad_pose, Tensor<T>* grad_rhythm) const`");
    return false;
  } else {
    return true;
  }
}

/// prediction = pose + rhythm: the paper model's sum of the two branches.
struct AdditiveFusion {
  static std::string type_name() { return "add"; }
  template <class T>
  void forward(const Tensor<T>& pose, const Tensor<T>& rhythm, Tensor<T>& prediction) const {
    ensure_shape_like(prediction, pose);  // no allocation when the prediction has its shape already
    as_vector(prediction) = as_vector(pose) + as_vector(rhythm);
  }
  template <class T>
  void backward(const Tensor<T>&, const Tensor<T>&, const Tensor<T>& g, Tensor<T>* g_pose, Tensor<T>* g_rhythm) const {
    if (g_pose) *g_pose = g;
    if (g_rhythm) *g_rhythm = g;
  }
};

/// Checks the two branches FreeMo composes (a PoseModeBranch and a RhythmicBranch, or types of one's own with the
/// same members), stopping at the first missing piece.
template <class PoseBranch, class RhythmBranch>
consteval bool check_freemo() {
  if constexpr (!requires {
                  typename PoseBranch::scalar_type;
                  PoseBranch::pose_dim;
                  PoseBranch::content_dim;
                  PoseBranch::style_dim;
                  PoseBranch::latent_dim;
                  PoseBranch::parameter_count;
                  PoseBranch::off[4];
                }) {
    static_assert(freemo::always_false<PoseBranch>,
                  "freemo FreeMo: the pose-mode branch (first argument) needs scalar_type, pose_dim, content_dim, "
                  "style_dim, latent_dim, parameter_count and the offsets `off[0..4]` (use PoseModeBranch<...>)");
    return false;
  } else if constexpr (!requires(const PoseBranch& p) {
                         p.encoder;
                         p.posterior;
                         p.latent_decoder;
                         p.decoder;
                         p.prior;
                       }) {
    static_assert(freemo::always_false<PoseBranch>,
                  "freemo FreeMo: the pose-mode branch (first argument) needs the members encoder, posterior, "
                  "latent_decoder, decoder and prior");
    return false;
  } else if constexpr (!requires(const RhythmBranch& r) {
                         typename RhythmBranch::scalar_type;
                         RhythmBranch::audio_dim;
                         RhythmBranch::pose_dim;
                         RhythmBranch::parameter_count;
                         r.generator;
                       }) {
    static_assert(freemo::always_false<RhythmBranch>,
                  "freemo FreeMo: the rhythmic branch (second argument) needs scalar_type, audio_dim, pose_dim, "
                  "parameter_count and the member `generator` (use RhythmicBranch<...>)");
    return false;
  } else if constexpr (!std::is_same_v<typename RhythmBranch::scalar_type, typename PoseBranch::scalar_type>) {
    static_assert(freemo::always_false<RhythmBranch>, "freemo FreeMo: both branches need one scalar_type");
    return false;
  } else if constexpr (RhythmBranch::pose_dim != PoseBranch::pose_dim) {
    static_assert(freemo::always_false<RhythmBranch>, "freemo FreeMo: the branches' pose_dim differ");
    return false;
  } else {
    return true;
  }
}

template <class PoseBranch, class RhythmBranch, class Objective = PaperObjective<>, class Fusion = AdditiveFusion>
struct FreeMo {
  static_assert(check_freemo<PoseBranch, RhythmBranch>(), "FreeMo<PoseBranch, RhythmBranch>: see the message above");
  using scalar_type = typename PoseBranch::scalar_type;
  using T = scalar_type;
  static constexpr std::size_t pose_dim = PoseBranch::pose_dim, audio_dim = RhythmBranch::audio_dim,
                               content_dim = PoseBranch::content_dim, style_dim = PoseBranch::style_dim,
                               latent_dim = PoseBranch::latent_dim;
  static constexpr std::size_t rhythm_offset = PoseBranch::parameter_count;
  static constexpr std::size_t parameter_count = PoseBranch::parameter_count + RhythmBranch::parameter_count;
  /// Running statistics (BatchNorm inside any policy): the pose branch's, then the rhythm branch's.
  static constexpr std::array<std::size_t, 5> pose_boff = [] {
    if constexpr (requires { PoseBranch::boff; })
      return PoseBranch::boff;
    else
      return std::array<std::size_t, 5>{};
  }();
  static constexpr std::size_t rhythm_buffer_offset = nn::buffer_count_v<PoseBranch>;
  static constexpr std::size_t buffer_count = nn::buffer_count_v<PoseBranch> + nn::buffer_count_v<RhythmBranch>;

  using Enc = std::remove_cvref_t<decltype(PoseBranch::encoder)>;
  using Post = std::remove_cvref_t<decltype(PoseBranch::posterior)>;
  using LatDec = std::remove_cvref_t<decltype(PoseBranch::latent_decoder)>;
  using Dec = std::remove_cvref_t<decltype(PoseBranch::decoder)>;
  using Gr = std::remove_cvref_t<decltype(RhythmBranch::generator)>;
  using Pr = std::remove_cvref_t<decltype(PoseBranch::prior)>;
  using Dist = decltype([] {
    if constexpr (requires { typename PoseBranch::distribution_type; })
      return typename PoseBranch::distribution_type{};
    else
      return DiagonalGaussian{};
  }());
  using Code = latent_code_t<LatDec>;
  static constexpr bool prior_has_parameters = nn::parameter_count_v<Pr> != 0;
  /// Where the prior's parameters lie in the flat parameter memory: [prior_offset, prior_offset + prior_parameter_count).
  static constexpr std::size_t prior_offset = PoseBranch::off[4], prior_parameter_count = nn::parameter_count_v<Pr>;

  PoseBranch pose{};
  RhythmBranch rhythm{};
  Fusion fusion{};  ///< prediction of a c = 0 chunk from the two branches
  Objective terms{};  ///< the objective's terms beyond the paper's (PaperObjective<Extra...>)
  static_assert(check_branch_fusion<Fusion, T>(), "FreeMo<Pose, Rhythm, Objective, Fusion>: see the message above");
  static_assert([]<class... E>(const PaperObjective<E...>*) { return (check_loss_term<E, T>() && ...); }(
                    static_cast<const Objective*>(nullptr)),
                "FreeMo: every extra term of the objective must model LossTerm (see the message above)");

  /// Per-call state of one objective or prediction call.
  struct Workspace {
    typename Enc::workspace_type enc_his, enc_fut;
    typename Post::workspace_type post;
    typename LatDec::workspace_type lat, lat_rh, lat_rf;
    typename Dec::workspace_type dec, dec_rh, dec_rf;
    typename Gr::workspace_type gr;
    Code code, code_rh, code_rf, g_code, g_code_rh, g_code_rf;
    Tensor<T> his_style, fut_style, eps, g_mu, g_logvar, g_z, g_mu2, g_logvar2, g_his_style, g_fut_style, g_e_his,
        g_e_fut, g_e_tmp;
    Tensor<T> step_e, step_z, step_rhythm, step_pose;  ///< predict's, kept so a steady state allocates nothing
    LossGradients<T> loss_gradients;                    ///< objective's, for the same reason
    LossWorkspace<T> loss;
  };

  static const std::string& type_name() {
    static const std::string name = [] {
      return std::string("FreeMo<") + nn::scalar_name<T>() + "," + nn::layer_type_name<Enc>() + "," + nn::layer_type_name<Post>() + "," +
             nn::layer_type_name<LatDec>() + "," + nn::layer_type_name<Dec>() + "," + nn::layer_type_name<Gr>() +
             (std::is_same_v<Dist, DiagonalGaussian> ? std::string() : "," + nn::layer_type_name<Dist>()) +
             (std::is_same_v<Fusion, AdditiveFusion> ? std::string() : "," + nn::layer_type_name<Fusion>()) +
             Objective::type_suffix() + ">";
    }();
    return name;
  }

  void describe(ParameterTable& t, const Scope& s) const {
    nn::describe_layer(pose, t, s.child("pose", 0, 0));
    nn::describe_layer(rhythm, t, s.child("rhythm", rhythm_offset, rhythm_buffer_offset));
  }
  void initialize(T* p, T* b, Rng& rng) const {
    nn::initialize_layer(pose, p, b, rng);
    nn::initialize_layer(rhythm, p + rhythm_offset, b ? b + rhythm_buffer_offset : nullptr, rng);
  }

  // weights (parameters and running statistics) of each policy inside the model's memory
  static Weights<T> enc_w(Weights<T> w) { return w.at(PoseBranch::off[0], pose_boff[0]); }
  static Weights<T> post_w(Weights<T> w) { return w.at(PoseBranch::off[1], pose_boff[1]); }
  static Weights<T> lat_w(Weights<T> w) { return w.at(PoseBranch::off[2], pose_boff[2]); }
  static Weights<T> dec_w(Weights<T> w) { return w.at(PoseBranch::off[3], pose_boff[3]); }
  static Weights<T> prior_w(Weights<T> w) { return w.at(PoseBranch::off[4], pose_boff[4]); }
  static Weights<T> gr_w(Weights<T> w) { return w.at(rhythm_offset, rhythm_buffer_offset); }

  /// Forward of the training objective of one batch of `mode` windows; with `grads` (not null) also its backward,
  /// ACCUMULATING d(total)/d(parameters) into grads (parameter_count entries). `step` drives the annealed weights.
  /// The three phases are also public, for a batch split into shards (forward each shard, `loss` once over the whole
  /// batch, backward each shard; see train.hpp): objective = forward_pass + loss + backward_pass.
  LossTerms objective(const Context& ctx, Weights<T> w, Mode mode, const Window<T>& in, const LossOptions& opt,
                      std::uint64_t step, T* grads, Outputs<T>& out, Workspace& ws) const {
    forward_pass(ctx, w, mode, in, out, ws);
    if (!grads) return loss(w, mode, in, out, opt, step, nullptr, nullptr, &ws.loss);
    LossGradients<T>& g = ws.loss_gradients;
    const LossTerms L = loss(w, mode, in, out, opt, step, &g, grads, &ws.loss);
    backward_pass(w, mode, in, out, g, grads, ws);
    return L;
  }

  /// Phase 1: every output of one batch (or shard) of `mode` windows (checks the shapes; noise from `in.noise` or
  /// drawn from ctx.child(3).seed).
  void forward_pass(const Context& ctx, Weights<T> w, Mode mode, const Window<T>& in, Outputs<T>& out,
                    Workspace& ws) const {
    constexpr std::string_view who = "FreeMo::objective";
    if (in.history.dimension() != 3 || in.history.shape()[1] != pose_dim || in.history.shape()[2] == 0)
      require_shape(who, "history", in.history, {0, pose_dim, 1});
    if (in.future.dimension() != 3 || in.future.shape()[0] != in.history.shape()[0] ||
        in.future.shape()[1] != pose_dim || in.future.shape()[2] == 0)
      require_shape(who, "future", in.future, {in.history.shape()[0], pose_dim, 1});
    const std::size_t B = in.history.shape()[0], steps = in.future.shape()[2];
    const bool trans = mode == Mode::trans;
    const auto& enc = pose.encoder;
    const auto& post = pose.posterior;
    const auto& lat = pose.latent_decoder;
    const auto& dec = pose.decoder;
    const auto& gr = rhythm.generator;

    // Each part's forward runs in its product precision (Window::fp32_forward, model/fp32_parts.hpp).
    const auto in_precision = [&in](ModelPart part, auto&& forward) {
      const nn::ProductPrecision products(precision_of(part, in.fp32_forward));
      forward();
    };
    in_precision(ModelPart::encoder, [&] {
      enc.forward(ctx.child(0), enc_w(w), in.history, out.e_history, ws.enc_his);
      enc.forward(ctx.child(1), enc_w(w), in.future, out.e_future, ws.enc_fut);
    });
    detail::take_columns(out.e_history, content_dim, style_dim, ws.his_style);
    detail::take_columns(out.e_future, content_dim, style_dim, ws.fut_style);
    in_precision(ModelPart::posterior, [&] {
      post.forward(ctx.child(2), post_w(w), ws.his_style, ws.fut_style, out.mu, out.logvar, ws.post);
    });
    if (trans && in.latent) {
      if (in.noise.dimension() != 0 && in.noise.size() != 0) {
        require_same_shape(who, "noise", in.noise, "mu", out.mu);
        ws.eps = in.noise;
      } else {
        Rng rng(ctx.child(3).seed);
        ensure_shape_like(ws.eps, out.mu);
        nn::fill_standard_normal(ws.eps, rng);
      }
      distribution().sample(out.mu, out.logvar, ws.eps, out.z);
    } else {
      ensure_shape_like(out.z, out.mu);
      out.z.fill(T(0));
    }
    in_precision(ModelPart::latent_decoder,
                 [&] { lat.forward(ctx.child(4), lat_w(w), out.z, out.e_history, ws.code, ws.lat); });
    in_precision(ModelPart::decoder,
                 [&] { dec.forward(ctx.child(5), dec_w(w), ws.code, steps, out.pose_prediction, ws.dec); });
    require_same_shape(who, "decoder output", out.pose_prediction, "future", in.future);
    if (!trans) {
      if (in.audio.dimension() != 3 || in.audio.shape()[0] != B || in.audio.shape()[1] != audio_dim)
        require_shape(who, "audio", in.audio, {B, audio_dim, 0});
      if (!detail::holds_values(out.rhythm) && detail::holds_values(out.rhythm_memory))
        std::swap(out.rhythm, out.rhythm_memory);
      in_precision(ModelPart::rhythm, [&] { gr.forward(ctx.child(6), gr_w(w), in.audio, out.rhythm, ws.gr); });
      require_same_shape(who, "rhythm output", out.rhythm, "future", in.future);
      fusion.forward(out.pose_prediction, out.rhythm, out.prediction);
    } else {
      out.prediction = out.pose_prediction;
      if (detail::holds_values(out.rhythm)) std::swap(out.rhythm, out.rhythm_memory);  // empty, memory kept
    }
    in_precision(ModelPart::latent_decoder, [&] {
      lat.reconstruct(ctx.child(7), lat_w(w), out.e_history, ws.code_rh, ws.lat_rh);
      lat.reconstruct(ctx.child(9), lat_w(w), out.e_future, ws.code_rf, ws.lat_rf);
    });
    in_precision(ModelPart::decoder, [&] {
      dec.forward(ctx.child(8), dec_w(w), ws.code_rh, in.history.shape()[2], out.recon_history, ws.dec_rh);
      dec.forward(ctx.child(10), dec_w(w), ws.code_rf, steps, out.recon_future, ws.dec_rf);
    });
  }

  /// The product precision of `part`'s forward: fp32 when `fp32_forward` holds it, else the calling thread's.
  static nn::Precision precision_of(ModelPart part, Fp32Parts fp32_forward) {
    return fp32_forward.contains(part) ? nn::Precision::fp32 : nn::product_precision();
  }

  /// Phase 2, for a prior without parameters: it needs none of the model's.
  static LossTerms loss(Mode mode, const Window<T>& in, const Outputs<T>& out, const LossOptions& opt,
                        std::uint64_t step, LossGradients<T>* g, LossWorkspace<T>* lws = nullptr)
    requires(!prior_has_parameters)
  {
    return FreeMo{}.loss(Weights<T>{}, mode, in, out, opt, step, g, nullptr, lws);
  }

  /// Phase 2: the loss terms of a whole batch from its inputs and outputs (paper eq. 5-11, official HEAD
  /// freeMo_dev.py L692-832) and, with `g`, the gradients of the weighted total with respect to the outputs. The
  /// c = 1 L_vae is the prior's divergence (Prior::divergence); a prior with parameters reads them from `w` and,
  /// with `grads` (the model's whole gradient buffer), ACCUMULATES its weighted parameter gradients there.
  /// `lws` keeps the temporaries between calls (none given: they are made for this call).
  LossTerms loss(Weights<T> w, Mode mode, const Window<T>& in, const Outputs<T>& out, const LossOptions& opt,
                 std::uint64_t step, LossGradients<T>* g, T* grads, LossWorkspace<T>* lws = nullptr) const {
    std::optional<LossWorkspace<T>> own_workspace;
    if (!lws) lws = &own_workspace.emplace();
    LossWorkspace<T>& ls = *lws;
    opt.validate();
    const bool trans = mode == Mode::trans;
    LossTerms L;
    L.w_rec = opt.keypoint.at(step);
    L.w_vae = !in.latent ? 0.0 : trans ? opt.kl.at(step) : opt.zero_latent.at(step);
    L.w_rhythm = trans ? 0.0 : opt.audio.at(step);
    L.w_reg = opt.recon_input.at(step);
    L.w_velocity = opt.velocity.at(step);
    Tensor<T>& g_vel = ls.g_velocity;
    // With mask_missing, the missing points' values (null: none is missing, the official unmasked terms).
    const Tensor<T>* fp =
        opt.mask_missing && present_mask_into(in.confidence, in.future, ls.future_present) ? &ls.future_present
                                                                                             : nullptr;
    const Tensor<T>* hp = opt.mask_missing && present_mask_into(in.history_confidence, in.history,
                                                                ls.history_present)
                              ? &ls.history_present
                              : nullptr;
    if (trans) {
      confidence_mask_into(in.confidence, in.future, opt.confidence_threshold, ls.rec_mask);
      L.rec = nn::mse_loss(out.prediction, in.future, g ? &g->prediction : nullptr, &ls.rec_mask);
      L.vae = prior_divergence(w, out, opt, L.w_vae, g, grads, ls);
    } else {
      L.rec = nn::mse_loss(out.prediction, in.future, g ? &g->prediction : nullptr, fp);
      L.vae = zero_latent_loss(out.mu, out.logvar, opt.zero_latent_form, g ? &g->mu : nullptr,
                               g ? &g->logvar : nullptr);
      temporally_centred_into(in.future, fp, ls.centred_future);
      L.rhythm = nn::mse_loss(out.rhythm, ls.centred_future, g ? &g->rhythm : nullptr, fp);
    }
    L.velocity =
        velocity_loss(out.prediction, in.future, in.history, opt.velocity_length, g ? &g_vel : nullptr, fp, hp);
    L.reg = static_cast<double>(nn::mse_loss(out.recon_history, in.history, g ? &g->recon_history : nullptr, hp)) +
            static_cast<double>(nn::mse_loss(out.recon_future, in.future, g ? &g->recon_future : nullptr, fp));
    L.total = L.w_rec * L.rec + L.w_vae * L.vae + L.w_rhythm * L.rhythm + L.w_reg * L.reg + L.w_velocity * L.velocity;
    std::vector<std::pair<T, LossGradients<T>>> extra_g;  // the extra terms' weights and gradients
    std::apply(
        [&](const auto&... term) {
          [[maybe_unused]] auto one = [&](const auto& t) {
            if (!t.applies(mode)) return;
            LossGradients<T> gt;
            const double wt = t.weight_at(step), v = static_cast<double>(t.value(mode, in, out, g ? &gt : nullptr));
            L.extra.push_back({std::decay_t<decltype(t)>::name(), v, wt, true});
            L.total += wt * v;
            if (g) extra_g.emplace_back(static_cast<T>(wt), std::move(gt));
          };
          (one(term), ...);
        },
        terms.extra);
    if (!g) return L;
    const T wr = static_cast<T>(L.w_rec), wv = static_cast<T>(L.w_vae), wa = static_cast<T>(L.w_rhythm),
            wg = static_cast<T>(L.w_reg), wl = static_cast<T>(L.w_velocity);
    // d total / d prediction; in zero mode the rhythm output also gets the prediction's gradient (prediction =
    // pose prediction + rhythm) plus its own L_r term.
    as_vector(g->prediction) = wr * as_vector(g->prediction) + wl * as_vector(g_vel);
    for (auto& [wt, gt] : extra_g) add_scaled(g->prediction, gt.prediction, wt);
    if (!trans) {  // through the fusion: g->prediction becomes the pose-mode prediction's gradient
      fusion.backward(out.pose_prediction, out.rhythm, g->prediction, &ls.g_pose, &ls.g_fused_rhythm);
      as_vector(g->rhythm) = as_vector(ls.g_fused_rhythm) + wa * as_vector(g->rhythm);
      std::swap(g->prediction, ls.g_pose);  // both buffers stay for the next call
    }
    as_vector(g->mu) *= wv;
    as_vector(g->logvar) *= wv;
    if (detail::holds_values(g->z)) as_vector(g->z) *= wv;
    as_vector(g->recon_history) *= wg;
    as_vector(g->recon_future) *= wg;
    // the extra terms' own gradients, after the paper terms' weights are applied (each has its own weight)
    for (auto& [wt, gt] : extra_g) {
      if (!trans) add_scaled(g->rhythm, gt.rhythm, wt);
      add_scaled(g->mu, gt.mu, wt);
      add_scaled(g->logvar, gt.logvar, wt);
      add_scaled(g->z, gt.z, wt);
      add_scaled(g->recon_history, gt.recon_history, wt);
      add_scaled(g->recon_future, gt.recon_future, wt);
    }
    return L;
  }

  /// q(z | tau): the pose branch's `distribution`, or the diagonal Gaussian.
  [[nodiscard]] Dist distribution() const {
    if constexpr (requires { pose.distribution; })
      return pose.distribution;
    else
      return Dist{};
  }

  /// dst += w src (src empty: nothing; dst empty: w src).
  static void add_scaled(Tensor<T>& dst, const Tensor<T>& src, T w) {
    if (!detail::holds_values(src)) return;
    if (!detail::holds_values(dst)) {
      dst = src;
      as_vector(dst) *= w;
      return;
    }
    require_same_shape("FreeMo::loss", "an extra term's gradient", src, "the output's", dst);
    as_vector(dst) += w * as_vector(src);
  }

  /// The prior's divergence of one batch's posterior (c = 1 L_vae, unweighted) and its output gradients in g->mu,
  /// g->logvar, g->z (unweighted; `loss` weights them); the prior's parameter gradients, weighted by `weight`, are
  /// added into grads.
  double prior_divergence(Weights<T> w, const Outputs<T>& out, const LossOptions& opt, double weight,
                          LossGradients<T>* g, T* grads, LossWorkspace<T>& ls) const {
    DivergenceGradients<T>& dg = ls.divergence;
    DivergenceGradients<T>* gp = g ? &dg : nullptr;
    double value = 0;
    if constexpr (prior_has_parameters) {
      AlignedVector<T>& own = ls.prior_gradient;
      own.clear();
      if (g && grads) own.assign(nn::parameter_count_v<Pr>, T(0));
      value = static_cast<double>(pose.prior.divergence(prior_w(w), out.mu, out.logvar, out.z,
                                                        DivergenceOptions{opt.kl_tolerance}, gp,
                                                        own.empty() ? nullptr : own.data()));
      const T wt = static_cast<T>(weight);
      for (std::size_t i = 0; i < own.size(); ++i) grads[PoseBranch::off[4] + i] += wt * own[i];
    } else {
      value = static_cast<double>(pose.prior.divergence(prior_w(w), out.mu, out.logvar, out.z,
                                                        DivergenceOptions{opt.kl_tolerance}, gp, nullptr));
    }
    if (g) {  // copied, not moved: both keep their memory for the next call
      g->mu = dg.mu;
      g->logvar = dg.logvar;
      if (detail::holds_values(dg.z) || detail::holds_values(g->z)) g->z = dg.z;
      if (detail::holds_values(g->z)) require_same_shape("FreeMo::loss", "prior's gradient of z", g->z, "z", out.z);
    }
    return value;
  }

  /// Phase 3: the backward of one batch (or shard) from the output gradients `g` (rows matching `in`), after its
  /// forward_pass with the same workspace; ACCUMULATES into grads.
  void backward_pass(Weights<T> w, Mode mode, const Window<T>& in, const Outputs<T>& out, const LossGradients<T>& g,
                     T* grads, Workspace& ws) const {
    const bool trans = mode == Mode::trans, sampled = trans && in.latent;
    const auto& enc = pose.encoder;
    const auto& post = pose.posterior;
    const auto& lat = pose.latent_decoder;
    const auto& dec = pose.decoder;
    const auto& gr = rhythm.generator;
    if (!trans) gr.backward(gr_w(w), grads + rhythm_offset, in.audio, out.rhythm, g.rhythm, nullptr, ws.gr);
    dec.backward(dec_w(w), grads + PoseBranch::off[3], g.prediction, ws.g_code, ws.dec);
    T* lat_g = grads + PoseBranch::off[2];
    lat.backward(lat_w(w), lat_g, ws.g_code, sampled ? &ws.g_z : nullptr, &ws.g_e_his, ws.lat);
    ws.g_mu = g.mu;
    ws.g_logvar = g.logvar;
    if (sampled) {
      if (detail::holds_values(g.z)) as_vector(ws.g_z) += as_vector(g.z);
      distribution().sample_backward(out.mu, out.logvar, ws.eps, ws.g_z, &ws.g_mu2, &ws.g_logvar2);
      as_vector(ws.g_mu) += as_vector(ws.g_mu2);
      as_vector(ws.g_logvar) += as_vector(ws.g_logvar2);
    }
    post.backward(post_w(w), grads + PoseBranch::off[1], ws.g_mu, ws.g_logvar, &ws.g_his_style, &ws.g_fut_style,
                  ws.post);
    // L_reg
    dec.backward(dec_w(w), grads + PoseBranch::off[3], g.recon_history, ws.g_code_rh, ws.dec_rh);
    lat.reconstruct_backward(lat_w(w), lat_g, ws.g_code_rh, &ws.g_e_tmp, ws.lat_rh);
    as_vector(ws.g_e_his) += as_vector(ws.g_e_tmp);
    dec.backward(dec_w(w), grads + PoseBranch::off[3], g.recon_future, ws.g_code_rf, ws.dec_rf);
    lat.reconstruct_backward(lat_w(w), lat_g, ws.g_code_rf, &ws.g_e_fut, ws.lat_rf);
    const auto sc = static_cast<Eigen::Index>(style_dim);
    as_matrix(ws.g_e_his).rightCols(sc) += as_matrix(ws.g_his_style);
    as_matrix(ws.g_e_fut).rightCols(sc) += as_matrix(ws.g_fut_style);
    enc.backward(enc_w(w), grads + PoseBranch::off[0], in.history, out.e_history, ws.g_e_his, nullptr, ws.enc_his);
    enc.backward(enc_w(w), grads + PoseBranch::off[0], in.future, out.e_future, ws.g_e_fut, nullptr, ws.enc_fut);
  }

  /// One inference step (official evaluate / infer_on_audio): from the previous chunk (B, P, T) predict the next
  /// `steps` frames; trans: z ~ prior from `rng`, zero: z = 0 plus G_r(audio (B, A, La)). Dropout off.
  /// `latent = false` (a model trained without its VAE, Window::latent): z = 0 in trans mode too.
  void predict(Weights<T> w, Mode mode, const Tensor<T>& previous, const Tensor<T>& audio, std::size_t steps,
               Rng& rng, Tensor<T>& motion, Workspace& ws, bool latent = true) const {
    const Context ctx{};
    Tensor<T>& e = ws.step_e;
    Tensor<T>& z = ws.step_z;
    pose.encoder.forward(ctx, enc_w(w), previous, e, ws.enc_his);
    if (mode == Mode::trans && latent) {
      pose.prior.sample(prior_w(w), z, e.shape()[0], rng);
    } else {
      ensure_shape(z, {e.shape()[0], latent_dim});
      z.fill(T(0));
    }
    decode_step(ctx, w, mode, e, z, audio, steps, motion, ws);
  }

  /// One inference step with the latent given: `z` (B, latent) is used as it is in either mode (the official
  /// module's forward with an explicit z: a draw of the prior at c = 1, zeros at c = 0); zero mode adds G_r(audio).
  void predict_with_latent(Weights<T> w, Mode mode, const Tensor<T>& previous, const Tensor<T>& audio,
                           const Tensor<T>& z, std::size_t steps, Tensor<T>& motion, Workspace& ws) const {
    const Context ctx{};
    Tensor<T>& e = ws.step_e;
    pose.encoder.forward(ctx, enc_w(w), previous, e, ws.enc_his);
    require_shape("FreeMo::predict_with_latent", "z", z, {e.shape()[0], latent_dim});
    for (auto v : z)
      if (!std::isfinite(static_cast<double>(v))) throw value_error("FreeMo::predict_with_latent: z is not finite");
    decode_step(ctx, w, mode, e, z, audio, steps, motion, ws);
  }

 private:
  void decode_step(const Context& ctx, Weights<T> w, Mode mode, const Tensor<T>& e, const Tensor<T>& z,
                   const Tensor<T>& audio, std::size_t steps, Tensor<T>& motion, Workspace& ws) const {
    pose.latent_decoder.forward(ctx, lat_w(w), z, e, ws.code, ws.lat);
    pose.decoder.forward(ctx, dec_w(w), ws.code, steps, motion, ws.dec);
    if (mode == Mode::zero) {
      Tensor<T>& r = ws.step_rhythm;
      rhythm.generator.forward(ctx, gr_w(w), audio, r, ws.gr);
      require_same_shape("FreeMo::predict", "rhythm output", r, "prediction", motion);
      std::swap(ws.step_pose, motion);  // the pose branch's output; `motion` gets the fusion of both
      fusion.forward(ws.step_pose, r, motion);
    }
  }
};

/// A model with its memory: an nn::ParameterStore (the one owner of parameters, gradients and buffers, each one
/// contiguous buffer with named views from `table()`; io/checkpoint.hpp saves and loads it) with span views by name
/// and the training objective. `objective` and `predict` through `weights()` are const and thread-safe with one
/// Workspace per thread.
template <class Net>
class Parameters : public nn::ParameterStore<Net> {
  using Store = nn::ParameterStore<Net>;

 public:
  using T = typename Net::scalar_type;
  static constexpr std::size_t parameter_count = Net::parameter_count;

  explicit Parameters(Net net = Net{}, std::uint64_t seed = 0) : Store(std::move(net), seed) {}

  [[nodiscard]] std::span<T> parameter(std::string_view name) { return this->parameter_view(name).values; }
  [[nodiscard]] std::span<const T> parameter(std::string_view name) const {
    return this->parameter_view(name).values;
  }
  [[nodiscard]] std::span<T> gradient(std::string_view name) { return this->gradient_view(name).values; }
  [[nodiscard]] const nn::TensorInfo& info(std::string_view name) const { return *this->parameter_view(name).info; }

  /// Objective with this model's gradients as the accumulator (`train`: gradients accumulate); a training-mode
  /// context also updates the running statistics of any BatchNorm inside the policies.
  LossTerms train_objective(const Context& ctx, Mode mode, const Window<T>& in, const LossOptions& opt,
                            std::uint64_t step, Outputs<T>& out, typename Net::Workspace& ws) {
    return this->net_.objective(ctx, ctx.training ? this->training_weights() : this->weights(), mode, in, opt, step,
                                this->grads_.data(), out, ws);
  }
};

}  // namespace freemo::model
