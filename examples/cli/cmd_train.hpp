// `freemo train --manifest FILE --preset small|paper -o MODEL [--steps N] [--seed S] [--resume] ...`: trains FreeMo
// (model/train.hpp) on a manifest's clips (motion/dataset.hpp: windows of 2 x 25 frames, auto_label's switch labels,
// the paper's MFCC) and writes MODEL, a trained checkpoint (model/trained.hpp) with the training state, atomically,
// every --checkpoint-every steps and at the end. `--resume` continues the run MODEL holds to --steps, with the
// options it was started with, to the same model an uninterrupted run gives. A NaN or Inf loss stops with a message;
// MODEL then holds the last good checkpoint. `--log F.csv` writes every step's loss terms (and validations).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "cli/command.hpp"
#include "cli/model_presets.hpp"
#include "freemo/io/atomic_file.hpp"
#include "freemo/model/checkpoint.hpp"
#include "freemo/model/train.hpp"
#include "freemo/model/trained.hpp"
#include "freemo/motion/dataset.hpp"
#include "freemo/io/crc32.hpp"
#ifdef FREEMO_WITH_MPI
#include "freemo/distributed/mpi_reducer.hpp"
#endif

namespace freemo::cli {

namespace train_cli {

struct Settings {
  std::string manifest, preset = "small", output, log, losses = "paper", speaker, precision = "fp32";
  std::string fp32_forward = model::default_fp32_forward.names();  ///< bf16 runs: the forwards kept in fp32
  std::uint64_t steps = 50000, seed = 1, validate_every = 500, checkpoint_every = 1000;
  // shards: a fixed default (not one from the core count), so the default result is the same on every machine; 1 is
  // what the former default, half the threads rounded up, gave on one or two cores (the bundled model's run).
  std::size_t batch = 64, threads = 0, shards = 1, stride = 1;
  double lr = 1e-4;
  double label_scale = 0;  ///< > 0: auto_label's length and speed thresholds times this, for every clip
  double anneal_decay = -1;  ///< in [0, 1): the annealed loss weights' decay (paper 0.99995); < 0: the losses' own
  bool resume = false, no_progress = false, slim = false;
  bool no_rhythm_loss = false, no_reg_loss = false;  ///< ablations (paper Table 5): L_r / L_reg weight 0
  bool no_vae = false;  ///< the deterministic regression baseline (paper Table 1): the model without its VAE
  bool mask_missing = false;  ///< missing points out of every loss term (LossOptions::mask_missing)
  CLI::App* cmd = nullptr;
};

inline std::string num(double v) {
  std::ostringstream o;
  o.precision(17);
  o << v;
  return o.str();
}

/// The options a run is defined by, as metadata (a resumed run must use the same).
inline std::map<std::string, std::string> run_metadata(const Settings& s, std::size_t shards) {
  std::map<std::string, std::string> m{{"train.manifest", s.manifest},  {"train.seed", std::to_string(s.seed)},
          {"train.batch", std::to_string(s.batch)}, {"train.shards", std::to_string(shards)},
          {"train.lr", num(s.lr)},        {"train.losses", s.losses},
          {"train.stride", std::to_string(s.stride)}, {"train.speaker", s.speaker}};
  // The ablations and the label scale, only when used (files of runs without them stay as they were).
  if (s.no_rhythm_loss) m["train.no_rhythm_loss"] = "1";
  if (s.no_reg_loss) m["train.no_reg_loss"] = "1";
  if (s.no_vae) m["train.no_vae"] = "1";
  if (s.mask_missing) m["train.mask_missing"] = "1";
  if (s.label_scale > 0) m["train.label_scale"] = num(s.label_scale);
  if (s.anneal_decay >= 0) m["train.anneal_decay"] = num(s.anneal_decay);
  if (s.precision != "fp32") {
    m["train.precision"] = s.precision;
    m["train.fp32_forward"] = model::Fp32Parts::parse(s.fp32_forward).names();
  }
  return m;
}

/// Resuming: the checkpoint's run options replace the defaults; one given on the command line must agree.
inline void adopt_run_options(Settings& s, const std::map<std::string, std::string>& meta, const std::string& path) {
  auto take = [&](const char* key, const char* option, auto& field, auto parse) {
    auto it = meta.find(key);
    if (it == meta.end()) throw format_error("'" + path + "' has no '" + key + "': it cannot be resumed");
    const auto stored = parse(it->second);
    if (s.cmd->count(option) && !(field == stored))
      throw value_error("--resume: " + std::string(option) + " differs from the run in '" + path + "' (" +
                        it->second + "); leave it out to continue that run");
    field = stored;
  };
  auto u64 = [](const std::string& v) { return static_cast<std::uint64_t>(std::stoull(v)); };
  auto size = [](const std::string& v) { return static_cast<std::size_t>(std::stoull(v)); };
  auto dbl = [](const std::string& v) { return std::stod(v); };
  auto str = [](const std::string& v) { return v; };
  take("train.seed", "--seed", s.seed, u64);
  take("train.batch", "--batch", s.batch, size);
  take("train.shards", "--shards", s.shards, size);
  take("train.lr", "--lr", s.lr, dbl);
  take("train.losses", "--losses", s.losses, str);
  take("train.stride", "--stride", s.stride, size);
  take("train.speaker", "--speaker", s.speaker, str);
  take("train.manifest", "--manifest", s.manifest, str);
  // The ablation switches (absent from files of runs without them: off).
  auto flag = [&](const char* key, const char* option, bool& field) {
    auto it = meta.find(key);
    const bool stored = it != meta.end() && it->second == "1";
    if (s.cmd->count(option) && field != stored)
      throw value_error("--resume: " + std::string(option) + " differs from the run in '" + path + "'");
    field = stored;
  };
  flag("train.no_rhythm_loss", "--no-rhythm-loss", s.no_rhythm_loss);
  flag("train.no_reg_loss", "--no-reg-loss", s.no_reg_loss);
  flag("train.no_vae", "--no-vae", s.no_vae);
  flag("train.mask_missing", "--mask-missing", s.mask_missing);
  // Numbers recorded only when used: a stored one is kept; one given on the command line must agree with it.
  auto number = [&](const char* key, const char* option, double& field) {
    auto it = meta.find(key);
    if (it == meta.end()) return;
    const double stored = std::stod(it->second);
    if (s.cmd->count(option) && field != stored)
      throw value_error("--resume: " + std::string(option) + " differs from the run in '" + path + "' (" +
                        it->second + ")");
    field = stored;
  };
  number("train.label_scale", "--label-scale", s.label_scale);
  number("train.anneal_decay", "--anneal-decay", s.anneal_decay);
  // The product precision (recorded for bf16 runs only: absent, fp32).
  const auto stored_precision = meta.count("train.precision") ? meta.at("train.precision") : std::string("fp32");
  if (s.cmd->count("--precision") && s.precision != stored_precision)
    throw value_error("--resume: --precision differs from the run in '" + path + "' (" + stored_precision +
                      "); leave it out to continue that run");
  s.precision = stored_precision;
  // The forwards a bf16 run keeps in fp32 (bf16 runs written before the setting existed kept none).
  if (stored_precision == "bf16") {
    const auto it = meta.find("train.fp32_forward");
    const std::string stored = it != meta.end() ? it->second : std::string("none");
    if (s.cmd->count("--fp32-forward") &&
        model::Fp32Parts::parse(s.fp32_forward) != model::Fp32Parts::parse(stored))
      throw value_error("--resume: --fp32-forward differs from the run in '" + path + "' (" + stored +
                        "); leave it out to continue that run");
    s.fp32_forward = stored;
  }
  if (!meta.count("train.anneal_decay") && s.cmd->count("--anneal-decay"))
    throw value_error("--resume: --anneal-decay differs from the run in '" + path + "' (the losses' own schedule)");
  auto p = meta.find("freemo.preset");
  if (p != meta.end()) {
    if (s.cmd->count("--preset") && p->second != s.preset)
      throw value_error("--resume: --preset " + s.preset + " differs from the model in '" + path + "' (" + p->second +
                        ")");
    s.preset = p->second;
  }
}

/// The trainer's options: the batch, the seeds, the threads, the loss weights of --losses and the ablations.
inline model::TrainOptions train_options(const Settings& s) {
  model::TrainOptions topt;
  topt.batch = s.batch;
  topt.seed = s.seed;
  topt.threads = s.threads;
  topt.shards = s.shards;
  topt.lr = s.lr;
  topt.precision = nn::parse_precision(s.precision);
  if (s.cmd && s.cmd->count("--fp32-forward") && s.precision != "bf16")
    throw value_error("train: --fp32-forward applies to --precision bf16 runs (this one runs in " + s.precision + ")");
  topt.fp32_forward = model::Fp32Parts::parse(s.fp32_forward);
  if (s.losses == "head") {
    topt.loss = model::head_loss_options();
    topt.lr_step = 0;  // HEAD: no schedule
  } else if (s.losses != "paper") {
    throw value_error("train: unknown --losses '" + s.losses + "' (choose paper or head)");
  }
  // Paper Table 5's ablations: without L_r (the rhythm branch's audio loss) or without L_reg (the input
  // reconstruction regulariser).
  if (s.no_rhythm_loss) topt.loss.audio.weight = 0;
  topt.loss.mask_missing = s.mask_missing;
  if (s.no_reg_loss) topt.loss.recon_input.weight = 0;
  // The annealed weights (the paper-era KL and velocity weights, HEAD's KL) grow as w - (w - start) decay^step; the
  // paper-era 0.99995 reaches 63 % of w after 20000 steps, 10 % after 2100: a short run can ask for a faster decay.
  if (s.cmd->count("--anneal-decay") && !(s.anneal_decay >= 0 && s.anneal_decay < 1))
    throw value_error("train: --anneal-decay must be in [0, 1), got " + num(s.anneal_decay));
  if (s.anneal_decay >= 0)
    for (model::LossWeight* w : {&topt.loss.keypoint, &topt.loss.kl, &topt.loss.zero_latent, &topt.loss.audio,
                                 &topt.loss.recon_input, &topt.loss.velocity})
      if (w->annealed) w->decay = s.anneal_decay;
  // The deterministic regression baseline: z = 0 in both modes, no L_vae (model/freemo.hpp, Window::latent).
  topt.latent = !s.no_vae;
  return topt;
}

/// The features every run trains on: the paper model's 13 x 100 MFCC chunk.
inline const std::string training_features = "psf_paper";

/// auto_label's thresholds for --speaker with the length and speed thresholds times --label-scale. The official
/// thresholds (checker_stats) are those of TED speakers in localised units; a recording whose hands move less (e.g.
/// motion capture mapped to the 54 points) gets no pose-mode window. The angle's thresholds are unitless.
inline motion::AutoLabelOptions scaled_labels(const Settings& s) {
  motion::AutoLabelOptions lo = motion::auto_label_options_for(s.speaker);
  const double k = s.label_scale;
  lo.distance *= k;
  for (double& v : lo.offset) v *= k;
  lo.offset_negative *= k;
  for (double& v : lo.position) v *= k;
  lo.position_negative *= k;
  for (double& v : lo.velocity) v *= k;
  return lo;
}

/// How the manifest's clips become windows; a resumed run keeps the normalisation statistics it started with.
inline motion::DatasetOptions dataset_options(const Settings& s, const io::Checkpoint* resumed) {
  motion::DatasetOptions dopt;
  dopt.features = audio::MfccOptions::preset(training_features);
  dopt.stride = s.stride;
  dopt.default_speaker = s.speaker;
  if (s.label_scale < 0 || !std::isfinite(s.label_scale)) throw value_error("train: --label-scale must be > 0");
  if (s.label_scale > 0) dopt.labels = scaled_labels(s);
  if (resumed) dopt.stats = motion::norm_stats_from_checkpoint<double>(*resumed, "norm_stats.", s.output);
  return dopt;
}

/// The data's clips and windows per split and mode on standard error, and the points it never holds.
template <class T>
void report_dataset(const motion::Dataset<T>& data, const std::vector<std::size_t>& absent) {
  const auto count = [&](motion::Split sp, int l) { return data.windows(sp, l).size(); };
  std::cerr << "train: " << data.clips().size() << " clips; windows c=1/c=0: train " << count(motion::Split::train, 1)
            << "/" << count(motion::Split::train, 0) << ", val " << count(motion::Split::val, 1) << "/"
            << count(motion::Split::val, 0) << "\n";
  if (!absent.empty()) {
    std::cerr << "train: points missing in every training frame (recorded in the model, generated as missing):";
    for (std::size_t p : absent) std::cerr << ' ' << motion::freemo54().joints[p];
    std::cerr << "\n";
  }
}

/// What the model file records besides the weights: the preset, the features, the data's statistics and mean
/// pose, the points it lacks and the run's options.
template <class T>
model::ModelCard<T> trained_card(const Settings& s, const motion::Dataset<T>& data, const model::TrainOptions& topt,
                                 const std::vector<std::size_t>& absent) {
  model::ModelCard<T> card;
  card.preset = s.preset;
  card.features = training_features;
  card.stats = data.stats();
  card.mean_pose = motion::mean_frame(data);  // the default initial pose of generation
  card.latent = topt.latent;
  card.absent_points = absent;
  card.metadata = run_metadata(s, topt.shard_count());
  card.metadata["train.steps"] = std::to_string(s.steps);
  return card;
}

/// --log F.csv: one row per step and validation of the loss terms (appended to when resuming); nothing without it.
class LossLog {
 public:
  explicit LossLog(const Settings& s) : header_due_(!s.resume) {
    if (s.log.empty()) return;
    file_ = std::make_unique<std::ofstream>(s.log, s.resume ? std::ios::app : std::ios::trunc);
    if (!*file_) throw io_error("train: cannot write the log '" + s.log + "'");
  }

  /// One row; the columns are the objective's terms (LossTerms::list), so a term of its own gets its own column:
  /// kind, step, total, trans_total, trans_<term>..., zero_total, zero_<term>..., grad_norm, lr, <term>_weight for
  /// the annealed terms (the paper model: kl_weight, velocity_weight).
  void row(const char* kind, std::uint64_t step, double total, const model::LossTerms& a, const model::LossTerms& b,
           double norm, double lr) {
    if (!file_) return;
    const auto ta = a.list(model::Mode::trans), tb = b.list(model::Mode::zero);
    std::vector<const model::NamedTerm*> weights;
    for (const auto* list : {&ta, &tb})
      for (const auto& t : *list)
        if (t.log_weight && std::none_of(weights.begin(), weights.end(), [&](auto* w) { return w->name == t.name; }))
          weights.push_back(&t);
    if (header_due_) {
      *file_ << "kind,step,total,trans_total";
      for (const auto& t : ta) *file_ << ",trans_" << t.name;
      *file_ << ",zero_total";
      for (const auto& t : tb) *file_ << ",zero_" << t.name;
      *file_ << ",grad_norm,lr";
      for (const auto* w : weights) *file_ << ',' << w->name << "_weight";
      *file_ << '\n';
      header_due_ = false;
    }
    *file_ << kind << ',' << step << ',' << num(total) << ',' << num(a.total);
    for (const auto& t : ta) *file_ << ',' << num(t.value);
    *file_ << ',' << num(b.total);
    for (const auto& t : tb) *file_ << ',' << num(t.value);
    *file_ << ',' << num(norm) << ',' << num(lr);
    for (const auto* w : weights) *file_ << ',' << num(w->weight);
    *file_ << '\n';
  }

  void flush() {
    if (file_) file_->flush();
  }

 private:
  std::unique_ptr<std::ofstream> file_;
  bool header_due_;
};

/// Where this process stands in a run: one process, or rank `rank` of `ranks` MPI processes training one model
/// (run_on_mpi below). `agree` gives every rank's text to every rank (collective); `abort` stops every rank.
struct Place {
  std::size_t rank = 0, ranks = 1;
  std::function<std::vector<std::string>(const std::string&)> agree;
  std::function<void(int)> abort;
  [[nodiscard]] bool lead() const { return rank == 0; }
  [[nodiscard]] std::string name() const {
    return "rank " + std::to_string(rank) + " of " + std::to_string(ranks);
  }
};

/// A CRC-32 of what every rank must share before step 1: the run's options, the data (every clip's frames,
/// confidences and features, every split's windows) and the starting model and training state.
template <class Net>
std::string start_fingerprint(const std::map<std::string, std::string>& options, const motion::Dataset<float>& data,
                              const model::Parameters<Net>& params, const std::vector<io::StoredTensor>& state) {
  std::uint32_t c = 0;
  for (const auto& [k, v] : options) c = io::crc32(k + '=' + v + '\n', c);
  auto bytes = [&](const auto* p, std::size_t n) { c = io::crc32_update(c, p, n * sizeof(*p)); };
  for (const auto& clip : data.clips()) {
    bytes(clip.frames.data(), clip.frames.size());
    bytes(clip.confidence.data(), clip.confidence.size());
    bytes(clip.features.data(), clip.features.size());
  }
  for (motion::Split sp : {motion::Split::train, motion::Split::val, motion::Split::test})
    for (const auto& w : data.windows(sp)) {  // field by field: the struct's padding bytes are not the same on every rank
      bytes(&w.clip, 1);
      bytes(&w.start, 1);
      bytes(&w.label, 1);
    }
  const auto p = params.parameters();
  bytes(p.data(), p.size());
  for (const auto& t : state) bytes(t.bytes.data(), t.bytes.size());
  char hex[9];
  std::snprintf(hex, sizeof hex, "%08x", static_cast<unsigned>(c));
  return hex;
}

/// Every rank stops at the same point with one message: rank 0 prints it before any rank exits (a launcher that sees
/// one rank exit may kill the others before they have written a word).
inline void stop_together(const Place& place, const std::string& message) {
  if (place.lead()) std::cerr << "freemo: " << message << std::endl;
  place.agree("stop");  // a barrier: rank 0 has printed
}

/// With several ranks: stops the run before step 1 when a rank could not start (it names every such rank and why)
/// or when the ranks do not start from the same options, data and model. True: every rank may go on; false: this
/// rank must return 1 (rank 0 has printed the message).
inline bool agree_to_start(const Place& place, const std::string& problem, const std::string& fingerprint) {
  if (place.ranks == 1) return true;
  const std::vector<std::string> all = place.agree(problem.empty() ? "ok " + fingerprint : "error " + problem);
  std::string failures, prints;
  for (std::size_t r = 0; r < all.size(); ++r) {
    if (all[r].rfind("error ", 0) == 0) failures += (failures.empty() ? "" : "; ") + std::string("rank ") +
                                                  std::to_string(r) + " of " + std::to_string(all.size()) + ": " +
                                                  all[r].substr(6);
    prints += (prints.empty() ? "" : ", ") + std::string("rank ") + std::to_string(r) + " " + all[r].substr(3);
  }
  std::string message;
  if (!failures.empty())
    message = "train: the run stops before step 1: " + failures;
  else if (std::any_of(all.begin(), all.end(), [&](const std::string& t) { return t != all[0]; }))
    message = "train: the ranks do not start from the same options, data and model (fingerprints " + prints +
              "): every rank must read the same manifest, clips and -o file";
  if (message.empty()) return true;
  stop_together(place, message);
  return false;
}

template <class Net, class Reducer = model::LocalReducer>
int run(Settings s, Reducer reducer = {}, const Place& place = {}) {
  using T = float;
  namespace fs = std::filesystem;
  const fs::path out(s.output);
  const bool lead = place.lead();
  if (s.threads == 0) s.threads = std::max(1u, std::thread::hardware_concurrency());
  if (!lead) s.no_progress = true;

  // Everything a rank reads before step 1; with several ranks a failure here is reported by rank 0 for all of them.
  io::Checkpoint resumed;
  std::optional<motion::Dataset<T>> data;
  std::optional<model::Parameters<Net>> params;
  std::optional<model::Trainer<Net, optim::AdamStepLR<T>, Reducer>> trainer;
  std::vector<std::size_t> absent;
  model::TrainOptions topt;
  std::string problem, fingerprint;
  try {
    if (s.resume) resumed = io::load_checkpoint(out);
    topt = train_options(s);
    const motion::DatasetOptions dopt = dataset_options(s, s.resume ? &resumed : nullptr);
    if (lead) std::cerr << "train: loading " << s.manifest << "\n";
    const motion::Manifest manifest = motion::load_manifest(s.manifest);
    data.emplace(motion::Dataset<T>::load(manifest, dopt));
    absent = motion::absent_points(*data);
    if (lead) report_dataset(*data, absent);
    params.emplace(Net{}, s.seed);
    if (s.resume) model::load_into(*params, resumed, s.output);
    trainer.emplace(*params, *data, topt, model::paper_optimizer<T>(topt), std::move(reducer));
    if (s.resume) trainer->restore(resumed);
    if (place.ranks > 1)
      fingerprint = start_fingerprint(run_metadata(s, topt.shard_count()), *data, *params, trainer->state_tensors());
  } catch (const std::exception& e) {
    if (place.ranks == 1) throw;
    problem = e.what();
  }
  if (!agree_to_start(place, problem, fingerprint)) return 1;
  if (place.ranks > 1 && lead)
    std::cerr << "train: " << place.ranks << " ranks, " << topt.shard_count() << " shards of each mode's batch, "
              << s.threads << " thread" << (s.threads == 1 ? "" : "s") << " per rank\n";

  const model::ModelCard<T> card = trained_card(s, *data, topt, absent);
  std::optional<LossLog> log;
  if (lead) log.emplace(s);

  model::RunOptions ro;
  ro.steps = s.steps;
  ro.validate_every = lead ? s.validate_every : 0;  // rank 0 alone validates (on its own, with every shard)
  ro.checkpoint_every = s.checkpoint_every;
  ro.progress = !s.no_progress;
  model::RunHooks hooks;
  if (lead) {
    hooks.on_step = [&](const model::StepReport& r) {
      log->row("train", r.step, r.total, r.trans, r.zero, r.grad_norm, r.lr);
    };
    hooks.on_validation = [&](const model::ValidationReport& v) {
      log->row("val", v.step, v.total, v.trans, v.zero, 0, 0);
      log->flush();
    };
    hooks.save = [&](std::uint64_t step) {
      const bool last = step == s.steps;
      if (last && s.slim)
        model::save_trained(out, *params, card);
      else
        model::save_trained(out, *params, card, trainer->state_tensors());
      log->flush();
    };
  }
  const std::uint64_t first_step = trainer->steps_done();
  if (trainer->steps_done() >= s.steps) {
    if (lead)
      std::cerr << "train: '" << s.output << "' is already at step " << trainer->steps_done() << " (--steps "
                << s.steps << ")\n";
    return 0;
  }
  try {
    model::run_training(*trainer, ro, hooks);
  } catch (const model::non_finite_error& e) {
    // Every rank computes the same loss and gradient norm, so every rank stops here at the same step.
    const std::string message = std::string(e.what()) + "; '" + s.output + "' keeps the last good checkpoint";
    if (place.ranks == 1) throw error(message);
    stop_together(place, message);
    return 1;
  } catch (const std::exception& e) {
    if (place.ranks == 1) throw;
    // A failure of this rank alone: the others wait for it in a collective, so the run stops them.
    std::cerr << "freemo: train: " << place.name() << ": " << e.what() << "; stopping every rank ('" << s.output
              << "' keeps the last good checkpoint)" << std::endl;
    place.abort(1);
    return 1;
  }
  if (lead) std::cerr << "train: wrote " << s.output << " (step " << trainer->steps_done() << ")\n";
  if constexpr (requires(const Reducer& r) { r.bytes_received(); }) {
    const std::uint64_t steps = trainer->steps_done() - first_step;
    if (lead && place.ranks > 1 && steps > 0)
      std::cerr << "train: rank 0 received " << ProgressBar::fixed(trainer->reducer().bytes_received() / 1e6 / steps, 2)
                << " MB and sent " << ProgressBar::fixed(trainer->reducer().bytes_sent() / 1e6 / steps, 2)
                << " MB per step\n";
  }
  return 0;
}

#ifdef FREEMO_WITH_MPI
/// `mpirun -np N freemo train ...`: one model trained by N ranks (distributed/mpi_reducer.hpp), the same file as one
/// process with the same --shards writes.
template <class Net>
int run_on_mpi(const Settings& s) {
  distributed::MpiSession session;
  distributed::MpiReducer reducer;
  Place place;
  place.rank = reducer.rank();
  place.ranks = reducer.ranks();
  place.agree = [](const std::string& text) { return distributed::all_texts(text); };
  place.abort = [](int status) { distributed::abort_all(status); };
  return run<Net>(s, reducer, place);
}
#endif

}  // namespace train_cli

inline Command add_train(CLI::App& app) {
  auto s = std::make_shared<train_cli::Settings>();
  CLI::App* cmd = app.add_subcommand("train", "Train a FreeMo model on a manifest of (audio, motion) clips");
  s->cmd = cmd;
  cmd->add_option("--manifest", s->manifest,
                  "Manifest: '<audio> <motion> [train|val|test] [speaker=<name>]' lines; required unless --resume "
                  "(which takes the run's)");
  cmd->add_option("--preset", s->preset, "Model size: small or paper");
  cmd->add_option("-o,--output", s->output, "The model file to write (and, with --resume, to continue)")->required();
  cmd->add_option("--steps", s->steps, "Train until this many steps are done (paper: 50000)")->check(whole_number(1));
  cmd->add_option("--seed", s->seed, "Seed of the initial weights, the data order and the noise (official 1)")
      ->check(whole_number());
  cmd->add_flag("--resume", s->resume, "Continue the run in the -o file to --steps");
  cmd->add_option("--batch", s->batch, "Windows of each mode per step (official 64 + 64)")->check(whole_number(1));
  cmd->add_option("--threads", s->threads,
                  "Worker threads (0: all cores); they do not change the result, which --shards fixes: at most "
                  "2 x shards of them share a step's forward and backward passes, all of them the gradient sum")
      ->check(whole_number());
  cmd->add_option("--shards", s->shards,
                  "Parts of each mode's batch computed in parallel; the result depends on it (and is the same on "
                  "every machine for the same shards), not on --threads")
      ->check(whole_number(1));
  cmd->add_option("--lr", s->lr, "Adam's learning rate (official 1e-4)");
  cmd->add_option("--precision", s->precision,
                  "Matrix products in fp32 or bf16 (bfloat16 operands, float sums and weights; needs AVX512_BF16)")
      ->check(CLI::IsMember({"fp32", "bf16"}));
  cmd->add_option("--fp32-forward", s->fp32_forward,
                  "With --precision bf16: the parts whose forward products stay fp32, comma-separated from encoder, "
                  "posterior, latent_decoder, decoder, rhythm, or none (default encoder,posterior: the two that form "
                  "and read the transition tau = e_i - e_{i-1}, whose outputs the c = 0 loss drives to zero)")
      ->check([](const std::string& text) {
        try {
          (void)model::Fp32Parts::parse(text);
          return std::string();
        } catch (const std::exception& e) {
          return std::string(e.what());
        }
      });
  cmd->add_option("--losses", s->losses, "Loss weights: paper (the paper-era defaults) or head (the official HEAD)");
  cmd->add_option("--stride", s->stride, "Frames between window starts (official 1)")->check(whole_number(1));
  cmd->add_option("--speaker", s->speaker, "auto_label thresholds for clips without speaker=<name>");
  cmd->add_option("--validate-every", s->validate_every, "A validation pass every N steps (0: never)")
      ->check(whole_number());
  cmd->add_option("--checkpoint-every", s->checkpoint_every, "Write the model file every N steps (0: at the end)")
      ->check(whole_number());
  cmd->add_option("--log", s->log, "Write every step's loss terms to this CSV file");
  cmd->add_flag("--no-progress", s->no_progress, "No progress bar");
  cmd->add_flag("--no-rhythm-loss", s->no_rhythm_loss, "Ablation: train without L_r (its weight 0; paper Table 5)");
  cmd->add_flag("--mask-missing", s->mask_missing,
                "Leave missing points (confidence 0) out of every loss term, not only the pose-mode L_rec as the "
                "official code does");
  cmd->add_option("--label-scale", s->label_scale,
                  "Multiply auto_label's length and speed thresholds by this for every clip (data whose hands move "
                  "less than the TED speakers'; 0: the thresholds as they are)");
  cmd->add_option("--anneal-decay", s->anneal_decay,
                  "Decay of the annealed loss weights, w - (w - start) D^step (paper-era 0.99995: 63 % of w after "
                  "20000 steps; 0.999: after 1000; default: the --losses' own)")
      ->default_str("");
  cmd->add_flag("--no-reg-loss", s->no_reg_loss, "Ablation: train without L_reg (its weight 0; paper Table 5)");
  cmd->add_flag("--no-vae", s->no_vae,
                "Baseline: the model with its VAE removed (z = 0 at every chunk, no L_vae), a deterministic regression");
  cmd->add_flag("--slim", s->slim, "Write the final model without the optimiser state (smaller; cannot be resumed)");
  return {cmd, [s] {
            train_cli::Settings settings = *s;
            if (settings.resume) {
              const io::Checkpoint c = io::load_checkpoint(settings.output);
              train_cli::adopt_run_options(settings, c.metadata, settings.output);
            } else if (settings.manifest.empty()) {
              throw value_error("train: --manifest is required (unless --resume continues the run in -o)");
            }
            if (settings.steps == 0) throw value_error("train: --steps must be positive");
            return with_preset(settings.preset, [&]<class Net>() {
              if (model::launched_by_mpi()) {
#ifdef FREEMO_WITH_MPI
                return train_cli::run_on_mpi<Net>(settings);
#else
                // N copies of a one-process run would all write -o: refuse rather than race.
                throw value_error("train: started by an MPI launcher, but this freemo was built without MPI "
                                  "(configure with -DFREEMO_MPI=ON, Debian: libopenmpi-dev)");
#endif
              }
              return train_cli::run<Net>(settings);
            });
          }};
}

}  // namespace freemo::cli
