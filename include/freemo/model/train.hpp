// Training FreeMo (paper sec. 3.4; official TheTempAccount/Co-Speech-Motion-Generation b721f97, src/trainer/Trainer.py
// and src/nets/freeMo_dev.py L692-832): each step takes a batch of c = 1 windows and a batch of c = 0 windows from
// the official balanced sampling (motion::plan_epoch), adds the two objectives, clips the gradient norm (5) and takes
// one Adam step (lr 1e-4, paper-era decay x0.95 every 10k steps).
//
// Threads: each mode's batch is cut into `shards` row ranges (default: ceil(threads / 2), so one and two threads run
// the same shards). The shards of both modes' batches run in parallel (two threads: the c = 1 batch on one, the
// c = 0 batch on the other), each forward and backward with its own workspace; the loss of each mode is
// computed once over the whole batch (so the masked mean, the KL gate and the norms are exactly the full batch's);
// every shard's backward writes its own gradient buffer, and the buffers are added in a fixed order. The result is
// bitwise the same for the same seed, data and shard count, whatever the thread count or the scheduling.
//
// Randomness: epoch e's order comes from Rng(seed, e); step k (from 0) draws its reparameterisation noise and its
// Dropout masks from seeds derived from (seed, k). So the state of a run is its step count (with Adam's moments and
// the learning rate): `resume` from a checkpoint continues to exactly the model an uninterrupted run gives.
#pragma once

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <exception>
#include <functional>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <tuple>
#include <type_traits>
#include <utility>
#include <vector>

#include "freemo/core/error.hpp"
#include "freemo/core/progress.hpp"
#include "freemo/core/random.hpp"
#include "freemo/io/checkpoint.hpp"
#include "freemo/model/freemo.hpp"
#include "freemo/model/gradient_reducer.hpp"
#include "freemo/model/parallel.hpp"
#include "freemo/motion/dataset.hpp"
#include "freemo/nn/precision.hpp"
#include "freemo/optim/adam.hpp"
#include "freemo/optim/policy.hpp"
#include "freemo/optim/clip.hpp"
#include "freemo/optim/schedule.hpp"

namespace freemo::model {

/// A NaN or infinite loss or gradient stopped training.
class non_finite_error : public error {
 public:
  using error::error;
};

struct TrainOptions {
  std::size_t batch = 64;          ///< windows of EACH mode per step (official 64 + 64)
  std::uint64_t seed = 1;          ///< official seed 1
  std::size_t threads = 1;         ///< worker threads (1: the calling thread only)
  std::size_t shards = 0;          ///< row ranges per mode's batch; 0: ceil(threads / 2)
  double lr = 1e-4;                ///< Adam's learning rate (official 1e-4)
  double beta1 = 0.9, beta2 = 0.999;
  double clip_norm = 5.0;          ///< L2 norm over all gradients (official 5); 0: no clipping
  std::int64_t lr_step = 10000;    ///< paper-era StepLR: x lr_gamma every lr_step steps; 0: constant lr (HEAD)
  double lr_gamma = 0.95;
  LossOptions loss = paper_loss_options();
  std::size_t validation_batches = 4;  ///< batches of each mode in a validation pass (fixed, seeded)
  bool dropout = true;             ///< false: the layers run in evaluation mode during training (no Dropout masks)
  bool latent = true;              ///< false: the model with its VAE removed, a deterministic regression (Window::latent)
  /// The precision of the layers' matrix products (nn/precision.hpp); parameters, gradients and the optimiser's
  /// state stay in the model's scalar type either way (fp32 master weights under bf16).
  nn::Precision precision = nn::Precision::fp32;
  /// Under bf16: the parts whose forward products stay fp32 (model/fp32_parts.hpp; Window::fp32_forward).
  Fp32Parts fp32_forward = default_fp32_forward;
  /// Under bf16: keep the weights' bf16 copies for the length of a step (the memory of about two bf16 copies of the
  /// parameters), so each weight is converted once per step instead of at each of its products in each objective.
  /// false: converted at every product, the same results bit for bit.
  bool bf16_weight_cache = true;

  void validate() const {
    if (batch == 0) throw value_error("TrainOptions: batch must be positive");
    if (threads == 0) throw value_error("TrainOptions: threads must be positive");
    if (!(lr > 0) || !std::isfinite(lr)) throw value_error("TrainOptions: lr must be positive and finite");
    if (!(clip_norm >= 0)) throw value_error("TrainOptions: clip_norm must be >= 0");
    if (lr_step < 0) throw value_error("TrainOptions: lr_step must be >= 0");
    if (!(lr_gamma > 0) || !std::isfinite(lr_gamma)) throw value_error("TrainOptions: lr_gamma must be positive");
    nn::require_precision(precision);
    loss.validate();
  }
  [[nodiscard]] std::size_t shard_count() const {
    const std::size_t s = shards ? shards : (threads + 1) / 2;
    return std::min(s, batch);
  }
};

/// What one training step did.
struct StepReport {
  std::uint64_t step = 0;    ///< steps done after this one (1 for the first)
  LossTerms trans, zero;     ///< the two objectives (unweighted terms, weights, weighted totals)
  double total = 0;          ///< trans.total + zero.total
  double grad_norm = 0;      ///< before clipping
  double lr = 0;             ///< the learning rate this step used
};

/// Mean losses of a validation pass.
struct ValidationReport {
  std::uint64_t step = 0;
  std::size_t batches = 0;   ///< batches of each mode
  LossTerms trans, zero;
  double total = 0;
};

namespace train_detail {

/// Makes `t` empty (the convention for "none"), allocating only when it held values.
template <class T>
void make_empty(Tensor<T>& t) {
  if (t.dimension() != 0 && t.size() != 0) t = Tensor<T>();
}

/// Gives `out` the shape of `like` with `rows` rows, allocating only when the element count changes.
template <class T>
void ensure_rows_like(Tensor<T>& out, const Tensor<T>& like, std::size_t rows) {
  bool same = out.dimension() == like.dimension() && out.shape()[0] == rows;
  for (std::size_t i = 1; same && i < like.dimension(); ++i) same = out.shape()[i] == like.shape()[i];
  if (same) return;
  Shape s = shape_of(like);
  s[0] = rows;
  out.resize(s);
}

/// out = rows [a, b) of a tensor's first axis (an empty tensor gives an empty one); out's storage is reused.
template <class T>
void rows_into(const Tensor<T>& x, std::size_t a, std::size_t b, Tensor<T>& out) {
  if (x.dimension() == 0 || x.size() == 0) return make_empty(out);
  const std::size_t per = x.size() / x.shape()[0];
  ensure_rows_like(out, x, b - a);
  std::copy(x.data() + a * per, x.data() + b * per, out.data());
}

/// out = the concatenation along the first axis of parts[i].*member, i < count (out's storage reused).
template <class T, class Part, class Member>
void concat_into(const std::vector<Part>& parts, Member member, std::size_t count, Tensor<T>& out) {
  const Tensor<T>& first = parts[0].*member;
  if (first.dimension() == 0 || first.size() == 0) return make_empty(out);
  std::size_t n = 0;
  for (std::size_t i = 0; i < count; ++i) n += (parts[i].*member).shape()[0];
  ensure_rows_like(out, first, n);
  T* dst = out.data();
  for (std::size_t i = 0; i < count; ++i)
    dst = std::copy((parts[i].*member).data(), (parts[i].*member).data() + (parts[i].*member).size(), dst);
}

inline std::uint64_t derive(std::uint64_t seed, std::uint64_t a, std::uint64_t b = 0) {
  return mix_seed(mix_seed(seed ^ (0x9e3779b97f4a7c15ULL * (a + 1))) ^ (0xbf58476d1ce4e5b9ULL * (b + 1)));
}

/// The mean of each term over a pass's batches (the weights, the same in every batch, from the first).
inline LossTerms mean_terms(const std::vector<LossTerms>& v) {
  LossTerms m;
  if (v.empty()) return m;
  m.extra = v[0].extra;
  for (auto& e : m.extra) e.value = 0;
  for (const auto& t : v) {
    m.rec += t.rec, m.vae += t.vae, m.rhythm += t.rhythm, m.reg += t.reg, m.velocity += t.velocity;
    m.total += t.total;
    for (std::size_t i = 0; i < m.extra.size() && i < t.extra.size(); ++i) m.extra[i].value += t.extra[i].value;
  }
  const double n = static_cast<double>(v.size());
  m.rec /= n, m.vae /= n, m.rhythm /= n, m.reg /= n, m.velocity /= n, m.total /= n;
  for (auto& e : m.extra) e.value /= n;
  m.w_rec = v[0].w_rec, m.w_vae = v[0].w_vae, m.w_rhythm = v[0].w_rhythm, m.w_reg = v[0].w_reg;
  m.w_velocity = v[0].w_velocity;
  return m;
}

/// Whether the total and every term of `mode` (those LossTerms::list names) are finite.
inline bool finite_terms(const LossTerms& t, Mode mode) {
  bool ok = std::isfinite(t.total) && std::isfinite(t.rec) && std::isfinite(t.vae) && std::isfinite(t.reg) &&
            std::isfinite(t.velocity) && (mode == Mode::trans || std::isfinite(t.rhythm));
  for (const NamedTerm& n : t.extra) ok = ok && std::isfinite(n.value);
  return ok;
}

inline std::string describe_terms(const LossTerms& t, Mode mode) {
  std::string out;
  for (const NamedTerm& n : t.list(mode)) out += (out.empty() ? "" : ", ") + n.name + " " + std::to_string(n.value);
  return out;
}

/// "rec 0.1234 kl 0.123": the terms a progress bar shows.
inline std::string progress_terms(const LossTerms& t, Mode mode) {
  std::string out;
  for (const NamedTerm& n : t.list(mode))
    if (n.shown) out += (out.empty() ? "" : " ") + n.name + " " + ProgressBar::fixed(n.value, 4);
  return out;
}

}  // namespace train_detail

/// The paper's optimiser at a run's settings: Adam (TrainOptions::lr, beta1, beta2) with StepLR (lr_step, lr_gamma).
template <class T>
optim::AdamStepLR<T> paper_optimizer(const TrainOptions& o) {
  o.validate();
  return optim::AdamStepLR<T>(optim::AdamOptions{o.lr, o.beta1, o.beta2, 1e-8, 0.0, false},
                              optim::StepSchedule{o.lr_step, o.lr_gamma});
}

/// Trains a FreeMo model (`Parameters<Net>`) on a Dataset's training split. Holds the optimiser (`Opt`, a policy of
/// optim/policy.hpp's role; the paper's Adam + StepLR by default), the gradient reducer (`Reducer`,
/// model/gradient_reducer.hpp: one process by default, MPI ranks with distributed/mpi_reducer.hpp), the step count
/// and the per-shard workspaces; the model and the dataset must outlive it. With several ranks, every rank holds a
/// Trainer over the same model and data and calls step() in lockstep; each runs its shards, and every rank ends
/// each step with the same gradient and so the same model. validate() runs on the calling rank alone.
template <class Net, class Opt = optim::AdamStepLR<typename Net::scalar_type>, class Reducer = LocalReducer>
class Trainer {
  static_assert(optim::check_optimizer<Opt, typename Net::scalar_type>(),
                "Trainer<Net, Opt>: Opt must model freemo::optim::Optimizer (see the message above)");
  static_assert(check_gradient_reducer<Reducer, typename Net::scalar_type>(),
                "Trainer<Net, Opt, Reducer>: Reducer must model freemo::model::GradientReducerFor (see above)");

 public:
  using T = typename Net::scalar_type;
  using optimizer_type = Opt;
  using reducer_type = Reducer;

  /// With the paper's optimiser at `options`' settings (or, for another policy, its default-constructed value).
  Trainer(Parameters<Net>& model, const motion::Dataset<T>& data, TrainOptions options)
    requires(std::is_same_v<Opt, optim::AdamStepLR<T>> || std::default_initializable<Opt>)
      : Trainer(model, data, options, default_optimizer(options)) {}

  /// With a given optimiser (TrainOptions' lr, betas and lr schedule are then the optimiser's business) and
  /// reducer (with N ranks, every mode's batch needs at least N shards: TrainOptions::shards >= N).
  Trainer(Parameters<Net>& model, const motion::Dataset<T>& data, TrainOptions options, Opt optimizer,
          Reducer reducer = Reducer{})
      : model_(model), data_(data), opt_(std::move(options)), optim_(std::move(optimizer)),
        reducer_(std::move(reducer)) {
    opt_.validate();
    if (reducer_.ranks() == 0 || reducer_.rank() >= reducer_.ranks())
      throw value_error("Trainer: the reducer says rank " + std::to_string(reducer_.rank()) + " of " +
                        std::to_string(reducer_.ranks()));
    if (opt_.shard_count() < reducer_.ranks())
      throw value_error("Trainer: " + std::to_string(reducer_.ranks()) + " ranks need at least as many shards of "
                        "each mode's batch, and the run has " + std::to_string(opt_.shard_count()) +
                        " (raise --shards; the result depends on the shards, not the ranks)");
    if (data_.dims() != Net::pose_dim)
      throw shape_error("Trainer: the dataset's poses have " + std::to_string(data_.dims()) + " dimensions, the model " +
                        std::to_string(Net::pose_dim));
    if (data_.feature_coefficients() != Net::audio_dim)
      throw shape_error("Trainer: the dataset's audio features have " + std::to_string(data_.feature_coefficients()) +
                        " coefficients, the model takes " + std::to_string(Net::audio_dim) +
                        " (pick the model's feature preset)");
    steps_per_epoch_ = std::min(data_.windows(motion::Split::train, 1).size(),
                                data_.windows(motion::Split::train, 0).size()) /
                       opt_.batch;
    const std::size_t S = opt_.shard_count();
    for (auto* m : {&mode_[0], &mode_[1]}) {
      m->ws.resize(S);
      m->out.resize(S);
      m->in.resize(S);
      m->grads.resize(S);
      m->g.resize(S);
    }
  }

  [[nodiscard]] const TrainOptions& options() const { return opt_; }
  [[nodiscard]] std::uint64_t steps_done() const { return step_; }
  [[nodiscard]] std::size_t steps_per_epoch() const { return steps_per_epoch_; }
  [[nodiscard]] double lr() const { return optim_.lr(); }
  [[nodiscard]] const Opt& optimizer() const { return optim_; }
  [[nodiscard]] const Reducer& reducer() const { return reducer_; }
  /// bf16 with TrainOptions::bf16_weight_cache: the weight layouts its cache holds (each converted once a step).
  [[nodiscard]] std::size_t converted_weights() const { return weights_bf16_.size(); }

  /// The next step of the run: the batches of step `steps_done()` of its epoch plan (value_error when the training
  /// split lacks `batch` windows of either label).
  StepReport step() {
    if (steps_per_epoch_ == 0) {
      const std::size_t nt = data_.windows(motion::Split::train, 1).size(),
                        nz = data_.windows(motion::Split::train, 0).size();
      throw value_error("Trainer: the training split has " + std::to_string(nt) + " c=1 and " + std::to_string(nz) +
                        " c=0 windows; a step needs " + std::to_string(opt_.batch) + " of each (lower the batch size "
                        "or add data)");
    }
    const std::uint64_t k = step_;
    const std::uint64_t epoch = k / steps_per_epoch_;
    if (!plan_ || plan_epoch_ != epoch) {
      Rng rng(train_detail::derive(opt_.seed, 0x45504f43ULL /* "EPOC" */, epoch));
      plan_ = motion::plan_epoch(data_, motion::Split::train, opt_.batch, rng);
      plan_epoch_ = epoch;
    }
    const std::size_t j = static_cast<std::size_t>(k % steps_per_epoch_);
    data_.fill(plan_->trans_batch(j), trans_batch_);
    data_.fill(plan_->zero_batch(j), zero_batch_);
    return step(trans_batch_, zero_batch_);
  }

  /// One step on given batches (each of any size >= 1). Throws non_finite_error, with the model and the optimiser
  /// unchanged, when a loss or the gradient is not finite.
  StepReport step(const motion::Batch<T>& trans, const motion::Batch<T>& zero) {
    const std::uint64_t k = step_;
    StepReport r;
    r.lr = optim_.lr();
    std::tie(r.trans, r.zero) = run_both(trans, zero, k, k + 1, true);
    r.total = r.trans.total + r.zero.total;
    if (!train_detail::finite_terms(r.trans, Mode::trans) || !train_detail::finite_terms(r.zero, Mode::zero))
      throw non_finite_error("training step " + std::to_string(k + 1) + ": the loss is not finite (c=1: " +
                             train_detail::describe_terms(r.trans, Mode::trans) + "; c=0: " +
                             train_detail::describe_terms(r.zero, Mode::zero) +
                             "); the model is left as it was before the step");
    sum_gradients();
    std::span<T> g = model_.gradients();
    double norm = 0;  // before clipping (clip_grad_norm measures it as it clips)
    if (opt_.clip_norm > 0) {
      norm = optim::clip_grad_norm(g, opt_.clip_norm);
    } else {
      norm = std::sqrt(optim::detail::sum_of_squares(std::span<const T>(g)));
    }
    r.grad_norm = norm;
    if (!std::isfinite(norm))
      throw non_finite_error("training step " + std::to_string(k + 1) + ": the gradient norm is not finite; the "
                             "model is left as it was before the step");
    if (Net::buffer_count != 0 && opt_.dropout) {  // the step succeeds: its statistics stay
      merge_running();
      reducer_.broadcast(model_.buffers(), 0);  // rank 0 runs the first shard of each mode, which updates them
    }
    const auto on_threads = [this](std::size_t tasks, auto&& task) {
      train_detail::parallel_for(tasks, opt_.threads, task);
    };
    if constexpr (requires { optim_.step(model_.parameters(), std::span<const T>(g), on_threads); })
      optim_.step(model_.parameters(), std::span<const T>(g), on_threads);  // its loop on the trainer's threads
    else
      optim_.step(model_.parameters(), std::span<const T>(g));
    ++step_;
    r.step = step_;
    return r;
  }

  /// Mean losses over `validation_batches` fixed batches of each mode of the validation split (the same batches, the
  /// same noise at every call; Dropout off; the loss weights of the next training step). nullopt when the split
  /// lacks windows of either label.
  std::optional<ValidationReport> validate() {
    const std::size_t nt = data_.windows(motion::Split::val, 1).size(),
                      nz = data_.windows(motion::Split::val, 0).size();
    const std::size_t b = std::min({opt_.batch, nt, nz});
    if (b == 0) return std::nullopt;
    Rng rng(train_detail::derive(opt_.seed, 0x56414cULL /* "VAL" */));
    const motion::EpochPlan plan = motion::plan_epoch(data_, motion::Split::val, b, rng);
    const std::size_t n = std::min(opt_.validation_batches, plan.steps());
    std::vector<LossTerms> lt, lz;
    motion::Batch<T> bt, bz;
    for (std::size_t j = 0; j < n; ++j) {
      data_.fill(plan.trans_batch(j), bt);
      data_.fill(plan.zero_batch(j), bz);
      const auto [t, z] = run_both(bt, bz, 0x56414c00ULL + j, step_ + 1, false, true);
      lt.push_back(t);
      lz.push_back(z);
    }
    ValidationReport v;
    v.step = step_;
    v.batches = n;
    v.trans = train_detail::mean_terms(lt);
    v.zero = train_detail::mean_terms(lz);
    v.total = v.trans.total + v.zero.total;
    return v;
  }

  /// The state a resumed run needs, as checkpoint tensors: "train.step" and the optimiser's own ("optim.*").
  [[nodiscard]] std::vector<io::StoredTensor> state_tensors() const {
    std::vector<io::StoredTensor> out = optim_.state_tensors();
    out.push_back(io::StoredTensor::scalar_value("train.step", static_cast<double>(step_)));
    return out;
  }

  /// Continues from a checkpoint written with state_tensors() (the model's parameters are loaded separately).
  void restore(const io::Checkpoint& ckpt) {
    bool found = false;
    for (const auto& x : ckpt.tensors) found = found || x.name == "train.step";
    if (!found) throw format_error("Trainer::restore: the checkpoint has no training state ('train.step')");
    Opt restored = optim_;
    restored.restore(ckpt);
    const std::uint64_t step = io::detail::read_count(ckpt, "train.step", "Trainer::restore");
    if (restored.step_count() != step)
      throw format_error("Trainer::restore: the checkpoint's step " + std::to_string(step) + " and its optimiser's " +
                         std::to_string(restored.step_count()) + " differ");
    optim_ = std::move(restored);
    step_ = step;
    plan_.reset();
  }

 private:
  struct ModeState {
    std::vector<typename Net::Workspace> ws;
    std::vector<Outputs<T>> out;
    std::vector<Window<T>> in;
    std::vector<AlignedVector<T>> grads;
    std::vector<LossGradients<T>> g;
    LossGradients<T> whole_g;     ///< the loss's output gradients over the whole batch
    LossWorkspace<T> loss_ws;     ///< the loss's temporaries
    Outputs<T> all;               ///< the shards' outputs over the whole batch (several shards)
    AlignedVector<T> loss_grads;  ///< the loss's own parameter gradients (a prior with parameters: its slice); else empty
    AlignedVector<T> running;     ///< the running statistics as this mode's first shard updates them
    bool used = false;            ///< the last backward filled the gradient buffers of shards [lo, hi)
    std::size_t shards = 0, batch = 0;
    std::size_t lo = 0, hi = 0;   ///< the shards this process runs
    Window<T> whole;
    [[nodiscard]] std::size_t first(std::size_t s) const { return batch * s / shards; }
  };

  /// Cuts one mode's batch into its shards (and draws the trans batch's noise for step key k).
  void prepare(Mode mode, const motion::Batch<T>& batch, std::uint64_t k, bool local) {
    ModeState& m = mode_[mode == Mode::trans ? 0 : 1];
    const std::size_t B = batch.size();
    if (B == 0) throw value_error("Trainer: an empty batch");
    const std::size_t S = std::min(opt_.shard_count(), B);
    const std::size_t N = local ? 1 : reducer_.ranks();
    if (S < N)
      throw value_error("Trainer: a batch of " + std::to_string(B) + " windows has " + std::to_string(S) +
                        " shards, fewer than the " + std::to_string(N) + " ranks");
    m.shards = S;
    m.batch = B;
    const ShardRange mine = shards_of_rank(S, local ? 0 : reducer_.rank(), N);
    m.lo = mine.first;
    m.hi = mine.last;
    Window<T>& whole = m.whole;
    whole.history = batch.pre_poses;
    whole.future = batch.poses;
    whole.confidence = batch.conf;
    whole.history_confidence = batch.pre_conf;
    whole.audio = batch.audio;
    whole.latent = opt_.latent;
    whole.fp32_forward = opt_.fp32_forward;
    if (mode == Mode::trans && opt_.latent) {
      Rng rng(train_detail::derive(opt_.seed, k, 0x4e4f4953ULL /* "NOIS" */));
      ensure_shape(whole.noise, {B, Net::latent_dim});
      nn::fill_standard_normal(whole.noise, rng);
    } else {
      train_detail::make_empty(whole.noise);
    }
    if (m.ws.size() < S) m.ws.resize(S), m.out.resize(S), m.in.resize(S), m.grads.resize(S), m.g.resize(S);
    for (std::size_t s = m.lo; s < m.hi; ++s) {
      Window<T>& w = m.in[s];
      if (S == 1) {
        w = whole;
        continue;
      }
      const std::size_t a = m.first(s), b = m.first(s + 1);
      train_detail::rows_into(whole.history, a, b, w.history);
      train_detail::rows_into(whole.future, a, b, w.future);
      train_detail::rows_into(whole.confidence, a, b, w.confidence);
      train_detail::rows_into(whole.history_confidence, a, b, w.history_confidence);
      train_detail::rows_into(whole.audio, a, b, w.audio);
      train_detail::rows_into(whole.noise, a, b, w.noise);
      w.latent = whole.latent;
      w.fp32_forward = whole.fp32_forward;
    }
  }

  /// Both modes' batches: forward (this process's shards of both modes in parallel), the loss of each mode over its
  /// whole batch (every rank gathers every shard's outputs and computes it), and, when `backward`, the backward of
  /// this process's shards in parallel. `local`: every shard here, whatever the reducer (validation). Returns
  /// {trans, zero} terms.
  std::pair<LossTerms, LossTerms> run_both(const motion::Batch<T>& trans, const motion::Batch<T>& zero,
                                           std::uint64_t k, std::uint64_t loss_step, bool backward,
                                           bool local = false) {
    const nn::ProductPrecision precision(opt_.precision);
    // bf16: each weight converted once for the call (both modes, forward and backward, every thread), not once per
    // product; the weights changed since the last call (an optimiser step), so the copies are made again.
    const bool cache = opt_.precision == nn::Precision::bf16 && opt_.bf16_weight_cache;
    if (cache) weights_bf16_.invalidate();
    const nn::UseBf16WeightCache cached(cache ? &weights_bf16_ : nullptr);
    prepare(Mode::trans, trans, k, local);
    prepare(Mode::zero, zero, k, local);
    const bool spread = !local && reducer_.ranks() > 1;
    const Net& net = model_.net();
    const Weights<T> wts = model_.weights();
    const std::size_t Nt = mode_[0].hi - mode_[0].lo, tasks = Nt + mode_[1].hi - mode_[1].lo;
    const bool update_running = Net::buffer_count != 0 && backward && opt_.dropout;
    if (update_running)
      for (ModeState& m : mode_) m.running.assign(model_.buffers().begin(), model_.buffers().end());
    auto task = [&](std::size_t i) { return i < Nt ? std::pair<std::size_t, std::size_t>{0, mode_[0].lo + i}
                                                   : std::pair<std::size_t, std::size_t>{1, mode_[1].lo + i - Nt}; };
    train_detail::parallel_for(tasks, opt_.threads, [&](std::size_t i) {
      const auto [mi, s] = task(i);
      ModeState& m = mode_[mi];
      const Mode mode = mi == 0 ? Mode::trans : Mode::zero;
      const Context ctx{backward && opt_.dropout,
                        train_detail::derive(opt_.seed, k, 0x44524f50ULL /* "DROP" */ + 2 * s + (mi == 0 ? 1 : 0))};
      // Running statistics (BatchNorm inside a policy): the first shard of each mode's batch updates a copy of the
      // step's starting statistics (merge_running adds both updates), as torch's DataParallel keeps its first
      // replica's; one writer per copy, so the result is the same at any thread count.
      Weights<T> w = wts;
      if (Net::buffer_count != 0 && ctx.training && s == 0) w.running = m.running.data();
      net.forward_pass(ctx, w, mode, m.in[s], m.out[s], m.ws[s]);
    });
    LossTerms L[2];
    bool finite = true;
    for (std::size_t mi = 0; mi < 2; ++mi) {
      ModeState& m = mode_[mi];
      const Mode mode = mi == 0 ? Mode::trans : Mode::zero;
      LossGradients<T>& g = m.whole_g;
      // A prior with parameters adds their gradients from the loss (once per mode's whole batch) here.
      T* loss_grads = nullptr;
      if constexpr (Net::prior_has_parameters) {
        if (backward) {  // only the prior's slice is ever written (FreeMo::loss), so only it is zeroed and summed
          if (m.loss_grads.size() != Net::parameter_count) m.loss_grads.assign(Net::parameter_count, T(0));
          std::fill_n(m.loss_grads.begin() + static_cast<std::ptrdiff_t>(Net::prior_offset),
                      Net::prior_parameter_count, T(0));
          loss_grads = m.loss_grads.data();
        }
      }
      if (m.shards == 1) {
        L[mi] = net.loss(wts, mode, m.whole, m.out[0], opt_.loss, loss_step, backward ? &g : nullptr, loss_grads,
                         &m.loss_ws);
      } else {
        Outputs<T>& all = m.all;
        for (auto member : {&Outputs<T>::prediction, &Outputs<T>::rhythm, &Outputs<T>::mu, &Outputs<T>::logvar,
                            &Outputs<T>::z, &Outputs<T>::recon_history, &Outputs<T>::recon_future})
          whole_batch(m, member, spread, all.*member);
        L[mi] = net.loss(wts, mode, m.whole, all, opt_.loss, loss_step, backward ? &g : nullptr, loss_grads,
                         &m.loss_ws);
      }
      finite = finite && train_detail::finite_terms(L[mi], mode);
      if (!backward) continue;
      if (m.shards == 1) continue;  // the backward reads whole_g
      for (std::size_t s = m.lo; s < m.hi; ++s) {
        const std::size_t a = m.first(s), b = m.first(s + 1);
        for (auto member : {&LossGradients<T>::prediction, &LossGradients<T>::rhythm, &LossGradients<T>::mu,
                            &LossGradients<T>::logvar, &LossGradients<T>::z, &LossGradients<T>::recon_history,
                            &LossGradients<T>::recon_future})
          train_detail::rows_into(g.*member, a, b, m.g[s].*member);
      }
    }
    if (backward && finite) {
      train_detail::parallel_for(tasks, opt_.threads, [&](std::size_t i) {
        const auto [mi, s] = task(i);
        ModeState& m = mode_[mi];
        AlignedVector<T>& buf = m.grads[s];
        buf.assign(Net::parameter_count, T(0));
        const LossGradients<T>& g = m.shards == 1 ? m.whole_g : m.g[s];
        net.backward_pass(wts, mi == 0 ? Mode::trans : Mode::zero, m.in[s], m.out[s], g, buf.data(), m.ws[s]);
      });
      mode_[0].used = mode_[1].used = true;
    }
    return {L[0], L[1]};
  }

  /// One member of a mode's outputs over the whole batch: this process's shards' rows, and with several ranks the
  /// other ranks' rows gathered from them (every rank then holds the same whole-batch outputs), into `all`.
  void whole_batch(ModeState& m, Tensor<T> Outputs<T>::*member, bool spread, Tensor<T>& all) {
    const Tensor<T>& mine = m.out[m.lo].*member;
    if (mine.dimension() == 0 || mine.size() == 0) return train_detail::make_empty(all);  // a member not filled
    if (!spread) return train_detail::concat_into<T>(m.out, member, m.shards, all);
    const std::size_t per_row = mine.size() / mine.shape()[0];
    train_detail::ensure_rows_like(all, mine, m.batch);
    T* dst = all.data() + m.first(m.lo) * per_row;
    for (std::size_t i = m.lo; i < m.hi; ++i) {
      const Tensor<T>& part = m.out[i].*member;
      if (part.size() != (m.first(i + 1) - m.first(i)) * per_row)
        throw shape_error("Trainer: shard " + std::to_string(i) + "'s outputs do not have its rows' size");
      dst = std::copy(part.data(), part.data() + part.size(), dst);
    }
    const std::size_t N = reducer_.ranks();
    std::vector<std::size_t>& offsets = gather_offsets_;
    offsets.resize(N + 1);
    for (std::size_t r = 0; r <= N; ++r)
      offsets[r] = (r == N ? m.batch : m.first(shards_of_rank(m.shards, r, N).first)) * per_row;
    reducer_.all_gather(std::span<T>(all.data(), all.size()), std::span<const std::size_t>(offsets));
  }

  /// The step's running statistics: start + (c = 1 update - start) + (c = 0 update - start), in that order.
  void merge_running() {
    std::span<T> b = model_.buffers();
    for (std::size_t i = 0; i < b.size(); ++i) {
      const T start = b[i];
      b[i] = start + (mode_[0].running[i] - start) + (mode_[1].running[i] - start);
    }
  }

  /// model gradients = sum of the shard buffers, c = 1 shards first, each in shard order (the reducer's ordered
  /// fold, over the ranks that hold them), then the loss's own gradients of each mode (the same on every rank).
  void sum_gradients() {
    std::span<T> g = model_.gradients();
    owner_.clear();
    local_terms_.clear();
    const std::size_t N = reducer_.ranks();
    for (const ModeState* m : {&mode_[0], &mode_[1]}) {
      if (!m->used) continue;
      for (std::size_t s = 0; s < m->shards; ++s) owner_.push_back(N == 1 ? 0 : rank_of_shard(s, m->shards, N));
      for (std::size_t s = m->lo; s < m->hi; ++s) local_terms_.push_back(m->grads[s].data());
    }
    reducer_.ordered_sum(std::span<const T* const>(local_terms_), std::span<const std::size_t>(owner_), g,
                         opt_.threads);
    if constexpr (Net::prior_has_parameters) {
      const std::size_t n = g.size();
      for (const ModeState* m : {&mode_[0], &mode_[1]})
        if (m->used && m->loss_grads.size() == n)
          for (std::size_t i = Net::prior_offset; i < Net::prior_offset + Net::prior_parameter_count; ++i)
            g[i] += m->loss_grads[i];
    }
  }

  Parameters<Net>& model_;
  const motion::Dataset<T>& data_;
  TrainOptions opt_;
  static Opt default_optimizer(const TrainOptions& o) {
    if constexpr (std::is_same_v<Opt, optim::AdamStepLR<T>>)
      return paper_optimizer<T>(o);
    else
      return Opt{};
  }

  Opt optim_;
  Reducer reducer_;
  std::vector<std::size_t> owner_;     ///< sum_gradients: the rank of each gradient term
  std::vector<const T*> local_terms_;  ///< sum_gradients: this process's terms, in order
  std::vector<std::size_t> gather_offsets_;  ///< whole_batch: where each rank's rows start
  nn::Bf16WeightCache weights_bf16_;  ///< bf16: the weights' bf16 copies for one run_both call
  std::uint64_t step_ = 0;
  std::size_t steps_per_epoch_ = 0;
  std::optional<motion::EpochPlan> plan_;
  std::uint64_t plan_epoch_ = 0;
  motion::Batch<T> trans_batch_, zero_batch_;
  ModeState mode_[2];
};

}  // namespace freemo::model

#include "freemo/core/progress.hpp"

namespace freemo::model {

/// How `run_training` drives a Trainer.
struct RunOptions {
  std::uint64_t steps = 0;             ///< run until this many steps are done (a resumed trainer continues)
  std::uint64_t validate_every = 0;    ///< a validation pass every N steps (and after the last); 0: never
  std::uint64_t checkpoint_every = 0;  ///< `save` every N steps; 0: only after the last step
  bool progress = true;                ///< a progress bar on stderr
};

/// What the loop calls back (each may be empty). `save` must write atomically (io::save does), so a crash or a
/// stop at any moment leaves the last good checkpoint.
struct RunHooks {
  std::function<void(const StepReport&)> on_step;
  std::function<void(const ValidationReport&)> on_validation;
  std::function<void(std::uint64_t steps_done)> save;
};

/// Steps `trainer` to `options.steps` with a progress bar (loss terms, steps per second, time left), validation and
/// checkpoints. A non-finite loss or gradient stops it with non_finite_error (from Trainer::step) before anything
/// of that step is saved.
template <class Net, class Opt, class Reducer>
void run_training(Trainer<Net, Opt, Reducer>& trainer, const RunOptions& options, const RunHooks& hooks = {}) {
  const std::uint64_t first = trainer.steps_done();
  ProgressBar bar("train", static_cast<std::size_t>(options.steps), "steps/s", options.progress);
  std::string val_text;
  auto validate = [&] {
    if (auto v = trainer.validate()) {
      val_text = " val " + ProgressBar::fixed(v->total, 4);
      if (hooks.on_validation) hooks.on_validation(*v);
    }
  };
  try {
    while (trainer.steps_done() < options.steps) {
      const StepReport r = trainer.step();
      if (hooks.on_step) hooks.on_step(r);
      const bool last = r.step == options.steps;
      if ((options.validate_every && r.step % options.validate_every == 0) || (last && options.validate_every))
        validate();
      if (hooks.save && ((options.checkpoint_every && r.step % options.checkpoint_every == 0) || last))
        hooks.save(r.step);
      bar.update(static_cast<std::size_t>(r.step),
                 "loss " + ProgressBar::fixed(r.total, 4) + " (c=1 " + train_detail::progress_terms(r.trans, Mode::trans) +
                     " | c=0 " + train_detail::progress_terms(r.zero, Mode::zero) + ")" + val_text,
                 static_cast<std::size_t>(first));
    }
  } catch (...) {
    bar.close();
    throw;
  }
}

}  // namespace freemo::model
