// Extension: an optimiser of one's own driving the kit's Trainer: AdamW (decoupled weight decay, Loshchilov &
// Hutter 2019; torch.optim.AdamW's update) with a linear warm-up then cosine decay of the learning rate. It models
// freemo::optim::Optimizer: step, lr, step_count, and its state as checkpoint tensors, so that a run resumed from a
// checkpoint continues exactly as the uninterrupted one.
//   build/bin/extend_optimizer tests/fixtures/dataset/manifest.txt
#include <cmath>
#include <cstdio>
#include <exception>
#include <numbers>
#include <span>
#include <vector>

#include "extension_check.hpp"
#include "freemo/model/presets.hpp"

namespace fm = freemo::model;
namespace io = freemo::io;

template <class T = float>
class AdamW {
 public:
  struct Options {
    double lr = 1e-3, beta1 = 0.9, beta2 = 0.999, eps = 1e-8, weight_decay = 0.01;
    std::uint64_t warmup = 10, total = 100;  ///< linear warm-up over `warmup` steps, cosine to 0 at `total`
  };
  explicit AdamW(Options o = {}) : o_(o) {}

  /// The rate of step k (from 0).
  [[nodiscard]] double rate(std::uint64_t k) const {
    if (k < o_.warmup) return o_.lr * static_cast<double>(k + 1) / static_cast<double>(o_.warmup);
    const double t = std::min(1.0, static_cast<double>(k - o_.warmup) / static_cast<double>(o_.total - o_.warmup));
    return o_.lr * 0.5 * (1 + std::cos(std::numbers::pi * t));
  }

  void step(std::span<T> p, std::span<const T> g) {
    if (m_.empty()) m_.assign(p.size(), T(0)), v_.assign(p.size(), T(0));
    const double lr = rate(steps_++);
    const double c1 = 1 - std::pow(o_.beta1, static_cast<double>(steps_)),
                 c2 = 1 - std::pow(o_.beta2, static_cast<double>(steps_));
    for (std::size_t i = 0; i < p.size(); ++i) {
      p[i] -= static_cast<T>(lr * o_.weight_decay) * p[i];  // decoupled decay
      m_[i] = static_cast<T>(o_.beta1 * m_[i] + (1 - o_.beta1) * g[i]);
      v_[i] = static_cast<T>(o_.beta2 * v_[i] + (1 - o_.beta2) * g[i] * g[i]);
      p[i] -= static_cast<T>(lr * (m_[i] / c1) / (std::sqrt(v_[i] / c2) + o_.eps));
    }
  }
  [[nodiscard]] double lr() const { return rate(steps_); }
  [[nodiscard]] std::uint64_t step_count() const { return steps_; }
  [[nodiscard]] std::vector<io::StoredTensor> state_tensors() const {
    return {io::StoredTensor::scalar_value("optim.step", static_cast<double>(steps_)),
            io::state_tensor<T>("optim.exp_avg", m_), io::state_tensor<T>("optim.exp_avg_sq", v_)};
  }
  void restore(const io::Checkpoint& c) {
    const char* who = "restoring AdamW state";
    const std::uint64_t steps = io::read_count(c, "optim.step", who);
    std::vector<T> m = io::read_state<T>(c, "optim.exp_avg", who), v = io::read_state<T>(c, "optim.exp_avg_sq", who);
    if (m.size() != v.size()) throw freemo::format_error(std::string(who) + ": moment sizes differ");
    steps_ = steps, m_ = std::move(m), v_ = std::move(v);
  }

 private:
  Options o_;
  std::uint64_t steps_ = 0;
  std::vector<T> m_, v_;
};

static_assert(freemo::optim::Optimizer<AdamW<float>, float>);

using Net = fm::PaperLikeFreeMo<108, 16, 8, 8, 8, 16, 13, 4, 4, 4, 4, 4, 25, float>;

int main(int argc, char** argv) try {
  extension::Checks checks{"optimizer"};
  const auto data = extension::load_dataset(argc, argv);
  const fm::TrainOptions run = extension::small_run();

  fm::Parameters<Net> model(Net{}, 1);
  fm::Trainer<Net, AdamW<float>> trainer(model, data, run, AdamW<float>{});
  extension::check_training(checks, trainer, model, data, 60);
  checks.expect(std::abs(trainer.lr() - AdamW<float>{}.rate(60)) < 1e-15,
                "the trainer reports the optimiser's own schedule: lr " + std::to_string(trainer.lr()));

  // Resume: 30 steps, a checkpoint of the optimiser's state, a new trainer restored from it, 30 more steps; the same
  // parameters as 60 steps in one go.
  fm::Parameters<Net> a(Net{}, 1), b(Net{}, 1);
  fm::Trainer<Net, AdamW<float>> whole(a, data, run, AdamW<float>{});
  for (int i = 0; i < 60; ++i) whole.step();
  fm::Trainer<Net, AdamW<float>> first(b, data, run, AdamW<float>{});
  for (int i = 0; i < 30; ++i) first.step();
  io::Checkpoint state;
  state.tensors = first.state_tensors();
  fm::Trainer<Net, AdamW<float>> second(b, data, run, AdamW<float>{});
  second.restore(state);
  for (int i = 0; i < 30; ++i) second.step();
  bool same = true;
  for (std::size_t i = 0; i < Net::parameter_count; ++i) same = same && a.parameters()[i] == b.parameters()[i];
  checks.expect(same, "a run resumed after 30 steps ends at the uninterrupted run's parameters, bit for bit");

  // The kit's SGD policy drives the same trainer.
  fm::Parameters<Net> s(Net{}, 1);
  fm::Trainer<Net, freemo::optim::SgdStepLR<float>> sgd(
      s, data, run, freemo::optim::SgdStepLR<float>(freemo::optim::SGDOptions{0.05, 0.9}));
  extension::check_training(checks, sgd, s, data, 60);
  extension::check_generation(checks, model, data);
  return checks.finish();
} catch (const std::exception& e) {
  std::fprintf(stderr, "extend_optimizer: %s\n", e.what());
  return 1;
}
