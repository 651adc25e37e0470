// The terms of FreeMo's training objective and their options (paper eq. 5-11; official HEAD freeMo_dev.py
// L692-832, src/losses/losses.py; paper-era argument list copied into Oct-2021 generate_on_audio.py L58-101):
//
//   L_rec   MSE(prediction, M_i); trans windows (c = 1) only over elements with confidence >= 0.01
//   L_vae   c = 1: KL(N(mu, exp(logvar)) || N(0, I)), mean over the batch, 0 unless some sample's KL > kl_tolerance
//           c = 0: L0, either the paper's ||mu|| + ||logvar|| (eq. 6; Frobenius norms over the batch, Sigma taken as
//           the log-variance the network outputs) or the code's sum mu^2 + sum logvar^2
//   L_r     MSE(G_r(A_i), M_i - mean_t M_i), zero mode only
//   L_reg   MSE(f_dec(h_dec_recon(e_{i-1})), M_{i-1}) + MSE(f_dec(h_dec_recon(e_i)), M_i) (eq. 8), both modes
//   L_vel   MSE of the first `velocity_length` velocities v_t = x_t - x_{t-1}, x_{-1} = last frame of M_{i-1}
//
// Missing points (confidence 0) are left out of the trans-mode L_rec by its confidence mask, as in the official code;
// LossOptions::mask_missing leaves them out of every term that compares with the ground truth (present_mask), and a
// batch without them gets exactly the official terms either way.
//
// Every weight is a `LossWeight`: constant, or annealed as the official code does,
// w(step) = weight - (weight - start) * decay^step (step = global iteration counter, from 1).
// Defaults (`paper_loss_options`): the paper-era values of the Oct-2021 argument list, the one of the paper model:
// keypoint 1, kl 1.0 annealed from 1e-5 (decay 0.99995), kl_tolerance 0.01, velocity 5.0 annealed from 1e-5
// (0.99995), recon_input 0.001, zero_loss 1 (the code's sum-of-squares L0), audio 1, velocity_length 8.
// `head_loss_options` gives the current official HEAD values (kl 0.001 annealed, tolerance 0.02, velocity 1,
// recon 1, zero_loss 0).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "freemo/core/error.hpp"
#include "freemo/core/tensor.hpp"
#include "freemo/nn/loss.hpp"

namespace freemo::model {

/// A loss weight, constant or annealed: w(step) = weight - (weight - start) * decay^step.
struct LossWeight {
  double weight = 1.0;
  bool annealed = false;
  double start = 1e-5;
  double decay = 0.99995;

  [[nodiscard]] double at(std::uint64_t step) const {
    if (!annealed) return weight;
    return weight - (weight - start) * std::pow(decay, static_cast<double>(step));
  }
};

/// Which form the zero-mode latent constraint L0 takes.
enum class ZeroLatentLoss {
  paper_norms,     ///< ||mu||_F + ||logvar||_F (paper eq. 6)
  code_squares,    ///< sum mu^2 + sum logvar^2 (official code "L0")
};

struct LossOptions {
  LossWeight keypoint{1.0};                        ///< L_rec
  LossWeight kl{1.0, true, 1e-5, 0.99995};         ///< L_vae, c = 1
  double kl_tolerance = 0.01;                      ///< KL gate: 0 unless some sample's KL exceeds it
  LossWeight zero_latent{1.0};                     ///< L_vae, c = 0
  ZeroLatentLoss zero_latent_form = ZeroLatentLoss::code_squares;
  LossWeight audio{1.0};                           ///< L_r
  LossWeight recon_input{0.001};                   ///< L_reg
  LossWeight velocity{5.0, true, 1e-5, 0.99995};   ///< velocity loss
  std::size_t velocity_length = 8;
  double confidence_threshold = 0.01;              ///< L_rec mask in trans windows
  /// Also leave missing points (confidence 0) out of L_rec in zero windows, L_r, L_reg and the velocity loss
  /// (present_mask). Off: the official terms, where only the trans-mode L_rec is masked; a missing point then enters
  /// the other terms at the value the dataset gives it (the mean, motion/dataset.hpp), so they train the model to
  /// keep it there.
  bool mask_missing = false;

  void validate() const {
    auto bad = [](const LossWeight& w) {
      return !std::isfinite(w.weight) || w.weight < 0 || (w.annealed && (!(w.decay > 0) || !(w.decay <= 1)));
    };
    if (bad(keypoint) || bad(kl) || bad(zero_latent) || bad(audio) || bad(recon_input) || bad(velocity))
      throw value_error("LossOptions: weights must be finite and >= 0, annealing decay in (0, 1]");
    if (!(kl_tolerance >= 0)) throw value_error("LossOptions: kl_tolerance must be >= 0");
    if (velocity_length == 0) throw value_error("LossOptions: velocity_length must be positive");
  }
};

/// The paper-era defaults (Oct-2021 argument list), used with the paper model.
inline LossOptions paper_loss_options() { return LossOptions{}; }

/// The official HEAD defaults (freeMo_dev.py, src/config/freeMo.json).
inline LossOptions head_loss_options() {
  LossOptions o;
  o.kl = LossWeight{0.001, true, 1e-5, 0.99995};
  o.kl_tolerance = 0.02;
  o.zero_latent = LossWeight{0.0};
  o.recon_input = LossWeight{1.0};
  o.velocity = LossWeight{1.0};
  return o;
}

/// The switch label of a window or chunk.
enum class Mode { zero = 0, trans = 1 };

/// One term of an objective as reported: its name in its mode, its unweighted value and the weight it had.
struct NamedTerm {
  std::string name;         ///< as the progress bar and `freemo train --log` call it ("rec", "kl", "latent", ...)
  double value = 0;         ///< unweighted
  double weight = 0;        ///< its weight at this step
  bool log_weight = false;  ///< the log also reports the weight (the annealed ones)
  bool shown = true;        ///< the progress bar shows it
};

/// The value of each term (unweighted), the weights used and the weighted total: the paper's five terms by name,
/// then the terms an objective adds (PaperObjective's extra terms, freemo.hpp), in its order. Code that reports or
/// averages terms goes through `list`, so a new term needs no change there.
struct LossTerms {
  double rec = 0, vae = 0, rhythm = 0, reg = 0, velocity = 0;
  double w_rec = 0, w_vae = 0, w_rhythm = 0, w_reg = 0, w_velocity = 0;
  double total = 0;
  std::vector<NamedTerm> extra;  ///< the objective's own terms that apply in this mode

  /// Every term of a `mode` window: c = 1: rec, kl, reg, velocity; c = 0: rec, latent (L0), rhythm, reg,
  /// velocity; then `extra`.
  [[nodiscard]] std::vector<NamedTerm> list(Mode mode) const {
    std::vector<NamedTerm> out;
    if (mode == Mode::trans) {
      out = {{"rec", rec, w_rec, false, true}, {"kl", vae, w_vae, true, true}, {"reg", reg, w_reg, false, false},
             {"velocity", velocity, w_velocity, true, false}};
    } else {
      out = {{"rec", rec, w_rec, false, true},
             {"latent", vae, w_vae, false, false},
             {"rhythm", rhythm, w_rhythm, false, true},
             {"reg", reg, w_reg, false, false},
             {"velocity", velocity, w_velocity, false, false}};
    }
    out.insert(out.end(), extra.begin(), extra.end());
    return out;
  }
};

// ---- terms, each returning its value and writing its gradient(s) (nullptr skips) ----------------------------------

/// KL with the batch tolerance gate (official KLLoss): mean of the per-sample KL, or 0 (zero gradients) when no
/// sample's KL exceeds `tolerance`.
template <class T>
T gated_kl(const Tensor<T>& mu, const Tensor<T>& logvar, double tolerance, nn::out_t<T>* g_mu,
           nn::out_t<T>* g_logvar) {
  if (nn::some_kl_row_exceeds(mu, logvar, tolerance)) return nn::kl_standard_normal(mu, logvar, g_mu, g_logvar);
  if (g_mu) {
    ensure_shape_like(*g_mu, mu);
    g_mu->fill(T(0));
  }
  if (g_logvar) {
    ensure_shape_like(*g_logvar, logvar);
    g_logvar->fill(T(0));
  }
  return T(0);
}

/// L0: the zero-mode latent constraint in the chosen form.
template <class T>
T zero_latent_loss(const Tensor<T>& mu, const Tensor<T>& logvar, ZeroLatentLoss form, nn::out_t<T>* g_mu,
                   nn::out_t<T>* g_logvar) {
  require_same_shape("zero_latent_loss", "mu", mu, "logvar", logvar);
  double sm = 0, sl = 0;
  for (auto v : mu) sm += static_cast<double>(v) * static_cast<double>(v);
  for (auto v : logvar) sl += static_cast<double>(v) * static_cast<double>(v);
  if (g_mu) ensure_shape_like(*g_mu, mu);
  if (g_logvar) ensure_shape_like(*g_logvar, logvar);
  if (form == ZeroLatentLoss::code_squares) {
    if (g_mu) as_vector(*g_mu) = T(2) * as_vector(mu);
    if (g_logvar) as_vector(*g_logvar) = T(2) * as_vector(logvar);
    return static_cast<T>(sm + sl);
  }
  const double nm = std::sqrt(sm), nl = std::sqrt(sl);
  if (g_mu) as_vector(*g_mu) = as_vector(mu) * static_cast<T>(nm > 0 ? 1.0 / nm : 0.0);
  if (g_logvar) as_vector(*g_logvar) = as_vector(logvar) * static_cast<T>(nl > 0 ? 1.0 / nl : 0.0);
  return static_cast<T>(nm + nl);
}

/// L_r target: M - mean_t M for motion (B, P, T). With `present` (same shape, 1 where the value is present, 0 where
/// its point is missing), the mean of each row is taken over its present values only.
/// temporally_centred into `out` (sized to the motion's shape; its storage reused).
template <class T>
void temporally_centred_into(const Tensor<T>& motion, const Tensor<T>* present, Tensor<T>& out) {
  if (present) require_same_shape("temporally_centred", "present", *present, "motion", motion);
  out = motion;
  const std::size_t L = motion.shape()[2];
  auto M = as_matrix(out);  // rows (b, p), columns t
  if (!present) {
    for (Eigen::Index r = 0; r < M.rows(); ++r) M.row(r).array() -= M.row(r).sum() / static_cast<T>(L);
    return;
  }
  const auto K = as_matrix(*present);
  for (Eigen::Index r = 0; r < M.rows(); ++r) {
    const T n = K.row(r).sum();
    if (n > T(0)) M.row(r).array() -= (M.row(r).array() * K.row(r).array()).sum() / n;
  }
}

template <class T>
Tensor<T> temporally_centred(const Tensor<T>& motion, const Tensor<T>* present = nullptr) {
  Tensor<T> out;
  temporally_centred_into(motion, present, out);
  return out;
}

/// Velocity loss: MSE between the first `length` velocities of pred and target (B, P, T), x_{-1} = `previous`'s last
/// frame for both. Gradient w.r.t. pred written to *g_pred. With `present` / `previous_present` (the shapes of target
/// and previous, 1 where the value is present, 0 where its point is missing), a velocity whose target needs a
/// missing value is left out of the mean.
template <class T>
T velocity_loss(const Tensor<T>& pred, const Tensor<T>& target, const Tensor<T>& previous, std::size_t length,
                nn::out_t<T>* g_pred, const Tensor<T>* present = nullptr,
                const Tensor<T>* previous_present = nullptr) {
  require_same_shape("velocity_loss", "pred", pred, "target", target);
  if (pred.dimension() != 3) require_shape("velocity_loss", "pred", pred, {0, 0, 0});
  const std::size_t B = pred.shape()[0], P = pred.shape()[1], L = pred.shape()[2];
  if (previous.dimension() != 3 || previous.shape()[0] != B || previous.shape()[1] != P || previous.shape()[2] == 0)
    require_shape("velocity_loss", "previous chunk", previous, {B, P, 1});
  const std::size_t K = std::min(length, L), Lp = previous.shape()[2];
  if (present) require_same_shape("velocity_loss", "present", *present, "target", target);
  if (previous_present)
    require_same_shape("velocity_loss", "previous_present", *previous_present, "previous", previous);
  // kept(r, k): the target's velocity k of row r uses present values only.
  auto kept = [&](std::size_t r, std::size_t k) {
    if (present && (present->data()[r * L + k] == T(0) || (k && present->data()[r * L + k - 1] == T(0))))
      return false;
    return !(k == 0 && previous_present && previous_present->data()[r * Lp + Lp - 1] == T(0));
  };
  std::size_t count = B * P * K;
  if (present || previous_present) {
    count = 0;
    for (std::size_t r = 0; r < B * P; ++r)
      for (std::size_t k = 0; k < K; ++k) count += kept(r, k) ? 1 : 0;
  }
  const double n = static_cast<double>(count);
  if (g_pred) {
    ensure_shape_like(*g_pred, pred);
    g_pred->fill(T(0));
  }
  if (count == 0) return T(0);
  double s = 0;
  for (std::size_t r = 0; r < B * P; ++r) {
    const T* p = pred.data() + r * L;
    const T* t = target.data() + r * L;
    const T last = previous.data()[r * Lp + Lp - 1];
    for (std::size_t k = 0; k < K; ++k) {
      if ((present || previous_present) && !kept(r, k)) continue;
      const T vp = p[k] - (k ? p[k - 1] : last);
      const T vt = t[k] - (k ? t[k - 1] : last);
      const double d = static_cast<double>(vp - vt);
      s += d * d;
      if (g_pred) {
        const T g = static_cast<T>(2.0 * d / n);
        g_pred->data()[r * L + k] += g;
        if (k) g_pred->data()[r * L + k - 1] -= g;
      }
    }
  }
  return static_cast<T>(s / n);
}

/// The mask of the values that are present (confidence > 0) in a window's motion `like` (B, P, T), or nullopt when
/// every value is (or `confidence` is empty), so that a batch without missing points takes exactly the unmasked
/// official losses. With LossOptions::mask_missing, missing points (confidence 0: a point the source cannot fill,
/// such as the face of a capture skeleton) are left out of every loss term that compares with the ground truth; the
/// official code masks only the trans-mode L_rec, by confidence_mask below.
/// present_mask into `m` (its storage reused): false, `m` untouched, where present_mask gives nullopt.
template <class T>
bool present_mask_into(const Tensor<T>& confidence, const Tensor<T>& like, Tensor<T>& m) {
  if (confidence.dimension() == 0 || confidence.size() == 0) return false;
  require_same_shape("present_mask", "confidence", confidence, "motion", like);
  bool any_missing = false;
  for (std::size_t i = 0; i < confidence.size() && !any_missing; ++i) any_missing = !(confidence.data()[i] > T(0));
  if (!any_missing) return false;
  ensure_shape_like(m, like);
  for (std::size_t i = 0; i < m.size(); ++i) m.data()[i] = confidence.data()[i] > T(0) ? T(1) : T(0);
  return true;
}

template <class T>
std::optional<Tensor<T>> present_mask(const Tensor<T>& confidence, const Tensor<T>& like) {
  Tensor<T> m;
  if (!present_mask_into(confidence, like, m)) return std::nullopt;
  return m;
}

/// The L_rec mask of a trans window into `m` (its storage reused): 1 where confidence >= threshold, else 0. Empty
/// confidence: all ones.
template <class T>
void confidence_mask_into(const Tensor<T>& confidence, const Tensor<T>& like, double threshold, Tensor<T>& m) {
  if (confidence.dimension() != 0 && confidence.size() != 0)
    require_same_shape("confidence_mask", "confidence", confidence, "motion", like);
  ensure_shape_like(m, like);
  if (confidence.dimension() == 0 || confidence.size() == 0) {
    m.fill(T(1));
    return;
  }
  for (std::size_t i = 0; i < m.size(); ++i)
    m.data()[i] = static_cast<double>(confidence.data()[i]) >= threshold ? T(1) : T(0);
}

template <class T>
Tensor<T> confidence_mask(const Tensor<T>& confidence, const Tensor<T>& like, double threshold) {
  Tensor<T> m;
  confidence_mask_into(confidence, like, threshold, m);
  return m;
}

}  // namespace freemo::model
