// StepLR: the learning rate decays by `gamma` every `step_size` calls of step(), as
// torch.optim.lr_scheduler.StepLR 1.13 (lr = base * gamma^floor(last_epoch / step_size)). FreeMo's paper-era
// training used lr 1e-4 x 0.95 every 10k iterations (official generate_on_audio.py argument list).
//
// Like torch, the value is chained: construction counts as step 0 (lr = base), and each step() whose count is a
// positive multiple of step_size multiplies the current lr by gamma, so the numbers are torch's to the last bit.
// The scheduler keeps its own lr; it reaches an optimiser (Adam, SGD: anything with set_lr) through step(opt).
#pragma once

#include <cmath>
#include <cstdint>
#include <string>

#include "freemo/core/error.hpp"

namespace freemo::optim {

class StepLR {
 public:
  StepLR(double base_lr, std::int64_t step_size, double gamma = 0.1)
      : base_lr_(base_lr), lr_(base_lr), step_size_(step_size), gamma_(gamma) {
    if (step_size <= 0) throw value_error("StepLR: step_size must be positive, got " + std::to_string(step_size));
    if (!std::isfinite(gamma)) throw value_error("StepLR: gamma must be finite");
    if (!(base_lr >= 0.0)) throw value_error("StepLR: invalid base learning rate " + std::to_string(base_lr));
  }

  /// Starts from an optimiser's current learning rate.
  template <class Opt>
    requires requires(const Opt& o) { o.lr(); }
  StepLR(const Opt& optimizer, std::int64_t step_size, double gamma = 0.1)
      : StepLR(optimizer.lr(), step_size, gamma) {}

  /// Advances one step and returns the new learning rate.
  double step() {
    ++last_epoch_;
    if (last_epoch_ % step_size_ == 0) lr_ *= gamma_;
    return lr_;
  }
  /// Advances one step and gives the new learning rate to `optimizer`.
  template <class Opt>
  double step(Opt& optimizer) {
    optimizer.set_lr(step());
    return lr_;
  }

  /// The current learning rate (torch's get_last_lr()[0]).
  [[nodiscard]] double lr() const { return lr_; }
  [[nodiscard]] double base_lr() const { return base_lr_; }
  /// Steps taken since construction (torch's last_epoch).
  [[nodiscard]] std::int64_t last_epoch() const { return last_epoch_; }
  [[nodiscard]] std::int64_t step_size() const { return step_size_; }
  [[nodiscard]] double gamma() const { return gamma_; }
  /// base * gamma^floor(last_epoch / step_size), torch's _get_closed_form_lr (may differ from lr() in the last bit).
  [[nodiscard]] double closed_form_lr() const {
    return base_lr_ * std::pow(gamma_, static_cast<double>(last_epoch_ / step_size_));
  }

  /// Restores a saved position (as torch's load_state_dict: last_epoch and the lr reached).
  void restore(std::int64_t last_epoch, double lr) {
    if (last_epoch < 0) throw value_error("StepLR::restore: negative last_epoch " + std::to_string(last_epoch));
    last_epoch_ = last_epoch;
    lr_ = lr;
  }

 private:
  double base_lr_, lr_;
  std::int64_t step_size_;
  double gamma_;
  std::int64_t last_epoch_ = 0;
};

}  // namespace freemo::optim
