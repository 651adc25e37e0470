// The trainer's optimiser role and its two kit policies. An optimiser policy updates the model's one flat
// parameter span from its one flat gradient span, owns its learning-rate schedule, and saves and restores its own
// state as checkpoint tensors, so a resumed run continues exactly:
//
//   void step(std::span<T> params, std::span<const T> grads);   // one update, then one schedule step
//   double lr() const;                                          // the learning rate the NEXT step uses
//   std::uint64_t step_count() const;                           // updates done
//   std::vector<io::StoredTensor> state_tensors() const;        // its state, names of its choosing ("optim.*")
//   void restore(const io::Checkpoint&);                        // the inverse; leaves it unchanged when it throws
//
//   AdamStepLR  Adam with the paper-era StepLR (lr 1e-4, x0.95 every 10k steps; official src/trainer/Trainer.py,
//               the Oct-2021 generate_on_audio.py argument list), the trainer's default
//   SgdStepLR   SGD (momentum, Nesterov, weight decay) with the same kind of schedule
// A user's optimiser (e.g. AdamW with a cosine schedule) is any type with the five members above. It may also have
//
//   template <class ParallelFor> void step(std::span<T> params, std::span<const T> grads, ParallelFor&& parallel_for);
//
// the same update with its work cut into tasks: parallel_for(n, task) runs task(i) for every i < n, on the threads
// of the model::Trainer (TrainOptions::threads), and returns when all are done. The trainer calls it where it exists
// (AdamStepLR has it), else the two-argument step on one thread.
#pragma once

#include <concepts>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "freemo/core/traits.hpp"
#include "freemo/io/checkpoint.hpp"
#include "freemo/optim/adam.hpp"
#include "freemo/optim/schedule.hpp"
#include "freemo/optim/sgd.hpp"

namespace freemo::optim {

/// The trainer's optimiser role over scalar type T.
template <class O, class T>
concept Optimizer = requires(O& o, const O& c, std::span<T> p, std::span<const T> g, const io::Checkpoint& ckpt) {
  o.step(p, g);
  { c.lr() } -> std::convertible_to<double>;
  { c.step_count() } -> std::convertible_to<std::uint64_t>;
  { c.state_tensors() } -> std::convertible_to<std::vector<io::StoredTensor>>;
  o.restore(ckpt);
};

/// The first member an optimiser policy lacks, in one sentence.
template <class O, class T>
consteval bool check_optimizer() {
  if constexpr (!requires(O& o, std::span<T> p, std::span<const T> g) { o.step(p, g); }) {
    static_assert(freemo::always_false<O>,
                  "freemo Optimizer: missing `void step(std::span<T> params, std::span<const T> grads)`");
    return false;
  } else if constexpr (!requires(const O& c) { { c.lr() } -> std::convertible_to<double>; }) {
    static_assert(freemo::always_false<O>, "freemo Optimizer: missing `double lr() const`");
    return false;
  } else if constexpr (!requires(const O& c) { { c.step_count() } -> std::convertible_to<std::uint64_t>; }) {
    static_assert(freemo::always_false<O>, "freemo Optimizer: missing `std::uint64_t step_count() const`");
    return false;
  } else if constexpr (!requires(const O& c) {
                         { c.state_tensors() } -> std::convertible_to<std::vector<io::StoredTensor>>;
                       }) {
    static_assert(freemo::always_false<O>,
                  "freemo Optimizer: missing `std::vector<io::StoredTensor> state_tensors() const`");
    return false;
  } else if constexpr (!requires(O& o, const io::Checkpoint& ckpt) { o.restore(ckpt); }) {
    static_assert(freemo::always_false<O>, "freemo Optimizer: missing `void restore(const io::Checkpoint&)`");
    return false;
  } else {
    return true;
  }
}

/// A StepLR schedule: x gamma every `step_size` steps; step_size 0 keeps the rate constant.
struct StepSchedule {
  std::int64_t step_size = 10000;
  double gamma = 0.95;
};

namespace policy_detail {
inline StepLR make_schedule(double lr, const StepSchedule& s) {
  return StepLR(lr, s.step_size > 0 ? s.step_size : 1, s.step_size > 0 ? s.gamma : 1.0);
}
/// The schedule's position after `steps` steps (its lr is a chain of products: replayed, not recomputed).
inline StepLR replay_schedule(double lr, const StepSchedule& s, std::uint64_t steps) {
  StepLR sched = make_schedule(lr, s);
  if (s.step_size > 0)
    for (std::uint64_t i = 0; i < steps; ++i) sched.step();
  return sched;
}
}  // namespace policy_detail

/// Adam + StepLR, the paper's optimiser. State tensors: Adam's "optim.*" (io::optimizer_state).
template <class T = float>
class AdamStepLR {
 public:
  using scalar_type = T;
  explicit AdamStepLR(AdamOptions adam = {1e-4}, StepSchedule schedule = {})
      : adam_(adam), schedule_(schedule), sched_(policy_detail::make_schedule(adam.lr, schedule)), base_lr_(adam.lr) {}

  void step(std::span<T> params, std::span<const T> grads) {
    adam_.step(params, grads);
    if (schedule_.step_size > 0) sched_.step(adam_);
  }
  /// The same step with Adam's loop cut into ranges that `parallel_for` runs (Adam::step).
  template <class ParallelFor>
  void step(std::span<T> params, std::span<const T> grads, ParallelFor&& parallel_for) {
    adam_.step(params, grads, parallel_for);
    if (schedule_.step_size > 0) sched_.step(adam_);
  }
  [[nodiscard]] double lr() const { return adam_.lr(); }
  [[nodiscard]] std::uint64_t step_count() const { return adam_.step_count(); }
  [[nodiscard]] std::vector<io::StoredTensor> state_tensors() const { return io::optimizer_state(adam_); }
  void restore(const io::Checkpoint& ckpt) {
    Adam<T> adam = adam_;
    io::restore_optimizer_state(adam, ckpt);
    StepLR sched = policy_detail::replay_schedule(base_lr_, schedule_, adam.step_count());
    adam_ = std::move(adam);
    sched_ = sched;
    if (schedule_.step_size > 0) adam_.set_lr(sched_.lr());
  }
  [[nodiscard]] const Adam<T>& adam() const { return adam_; }

 private:
  Adam<T> adam_;
  StepSchedule schedule_;
  StepLR sched_;
  double base_lr_;
};

/// SGD + StepLR. State tensors: SGD's "optim.*" (io::optimizer_state) and "optim.step".
template <class T = float>
class SgdStepLR {
 public:
  using scalar_type = T;
  explicit SgdStepLR(SGDOptions sgd, StepSchedule schedule = {0, 1.0})
      : sgd_(sgd), schedule_(schedule), sched_(policy_detail::make_schedule(sgd.lr, schedule)), base_lr_(sgd.lr) {}

  void step(std::span<T> params, std::span<const T> grads) {
    sgd_.step(params, grads);
    ++steps_;
    if (schedule_.step_size > 0) sched_.step(sgd_);
  }
  [[nodiscard]] double lr() const { return sgd_.lr(); }
  [[nodiscard]] std::uint64_t step_count() const { return steps_; }
  [[nodiscard]] std::vector<io::StoredTensor> state_tensors() const {
    std::vector<io::StoredTensor> out = io::optimizer_state(sgd_);
    out.push_back(io::StoredTensor::scalar_value("optim.step", static_cast<double>(steps_)));
    return out;
  }
  void restore(const io::Checkpoint& ckpt) {
    SGD<T> sgd = sgd_;
    io::restore_optimizer_state(sgd, ckpt);
    const std::uint64_t steps = io::detail::read_count(ckpt, "optim.step", "restoring SGD state");
    StepLR sched = policy_detail::replay_schedule(base_lr_, schedule_, steps);
    sgd_ = std::move(sgd);
    sched_ = sched;
    steps_ = steps;
    if (schedule_.step_size > 0) sgd_.set_lr(sched_.lr());
  }

 private:
  SGD<T> sgd_;
  StepSchedule schedule_;
  StepLR sched_;
  double base_lr_;
  std::uint64_t steps_ = 0;
};

}  // namespace freemo::optim
