// Adam over one flat span of parameters and one of gradients (a Model's parameters() and gradients()), as
// torch.optim.Adam 1.13 with its default single-tensor path (`_single_tensor_adam` in torch/optim/adam.py).
// FreeMo trains with Adam, lr 1e-4, betas (0.9, 0.999), no weight decay (official trainer/Trainer.py, nets/base.py).
//
// Operation order and rounding follow torch's CPU kernels: every hyper-parameter is rounded to T first, the
// `add(x, alpha=a)` and `addcmul` updates are fused multiply-adds (as torch's vectorised AVX2/AVX-512 kernels
// compute them), the bias corrections and the step size are computed in double. With T = float this reproduces
// torch's float32 results bit for bit on such CPUs. For float on a CPU with AVX-512 the loop runs 16 values at a
// time (vector_kernels.hpp), with the same results bit for bit.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <span>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "freemo/core/error.hpp"
#include "freemo/optim/vector_kernels.hpp"

namespace freemo::optim {

struct AdamOptions {
  double lr = 1e-3, beta1 = 0.9, beta2 = 0.999, eps = 1e-8, weight_decay = 0;
  bool amsgrad = false;
};

template <class T = float>
class Adam {
 public:
  using scalar_type = T;

  explicit Adam(AdamOptions options = {}) : opt_(options) {
    // The same checks as torch.optim.Adam's constructor (written so that NaN fails them too).
    check(opt_.lr >= 0.0, "learning rate", opt_.lr);
    check(opt_.eps >= 0.0, "epsilon value", opt_.eps);
    check(opt_.beta1 >= 0.0 && opt_.beta1 < 1.0, "beta parameter at index 0", opt_.beta1);
    check(opt_.beta2 >= 0.0 && opt_.beta2 < 1.0, "beta parameter at index 1", opt_.beta2);
    check(opt_.weight_decay >= 0.0, "weight_decay value", opt_.weight_decay);
  }

  /// One update of `params` from `grads` (same size; the same size on every call once the state exists).
  void step(std::span<T> params, std::span<const T> grads) {
    step(params, grads, [](std::size_t tasks, auto&& task) {
      for (std::size_t i = 0; i < tasks; ++i) task(i);
    });
  }

  /// The same update, its values cut into up to 64 ranges that `parallel_for(n, task)` runs (task(i) for every
  /// i < n, on any threads, each i once; the model::Trainer passes its worker pool). Every value's update depends on
  /// that value alone, so the result is the same bit for bit however the ranges are run.
  template <class ParallelFor>
  void step(std::span<T> params, std::span<const T> grads, ParallelFor&& parallel_for) {
    if (params.size() != grads.size())
      throw shape_error("Adam::step: " + std::to_string(params.size()) + " parameters but " +
                        std::to_string(grads.size()) + " gradients");
    if (exp_avg_.empty() && step_ == 0) {
      exp_avg_.assign(params.size(), T(0));
      exp_avg_sq_.assign(params.size(), T(0));
      if (opt_.amsgrad) max_exp_avg_sq_.assign(params.size(), T(0));
    }
    if (exp_avg_.size() != params.size())
      throw shape_error("Adam::step: " + std::to_string(params.size()) + " parameters, but the optimiser state holds " +
                        std::to_string(exp_avg_.size()) + " (the parameter span must not change size)");

    ++step_;
    const T beta1 = static_cast<T>(opt_.beta1), beta2 = static_cast<T>(opt_.beta2);
    const T one_minus_beta1 = static_cast<T>(1.0 - opt_.beta1), one_minus_beta2 = static_cast<T>(1.0 - opt_.beta2);
    const T weight_decay = static_cast<T>(opt_.weight_decay);
    const T eps = static_cast<T>(opt_.eps);
    const double step = static_cast<double>(step_);
    const double bias_correction1 = 1.0 - std::pow(opt_.beta1, step);
    const double bias_correction2 = 1.0 - std::pow(opt_.beta2, step);
    const double step_size = opt_.lr / bias_correction1;
    const T bias_correction2_sqrt = static_cast<T>(std::sqrt(bias_correction2));
    const T neg_step_size = static_cast<T>(-step_size);
    const bool decay = opt_.weight_decay != 0.0;

    T* p = params.data();
    const T* g = grads.data();
    T* m = exp_avg_.data();
    T* v = exp_avg_sq_.data();
    T* vmax = max_exp_avg_sq_.data();
    const std::size_t n = params.size();
    // Ranges of at least 64 Ki values (a task's start costs a few microseconds), their bounds multiples of 16.
    const std::size_t tasks = std::clamp<std::size_t>(n >> 16, 1, 64);
    const auto bound = [&](std::size_t t) { return t == tasks ? n : n / tasks * t / 16 * 16; };
    parallel_for(tasks, [&](std::size_t t) {
      const std::size_t lo = bound(t), hi = bound(t + 1);
#if FREEMO_HAVE_OPTIM_AVX512
      if constexpr (std::is_same_v<T, float>) {
        if (!opt_.amsgrad && detail::optim_avx512_supported()) {  // the same operations, 16 values at a time
          const detail::AdamStepConstants k{beta1, beta2, one_minus_beta1, one_minus_beta2, weight_decay, eps,
                                            bias_correction2_sqrt, neg_step_size, decay};
          detail::adam_update_avx512(p + lo, g + lo, m + lo, v + lo, hi - lo, k);
          return;
        }
      }
#endif
      for (std::size_t i = lo; i < hi; ++i) {
        const T grad = decay ? std::fma(p[i], weight_decay, g[i]) : g[i];  // grad.add(param, alpha=wd)
        m[i] = std::fma(grad, one_minus_beta1, m[i] * beta1);               // exp_avg.mul_(b1).add_(g, alpha=1-b1)
        v[i] = std::fma(one_minus_beta2 * grad, grad, v[i] * beta2);  // exp_avg_sq.mul_(b2).addcmul_(g, g, 1-b2)
        T second = v[i];
        if (opt_.amsgrad) {
          vmax[i] = maximum(vmax[i], v[i]);
          second = vmax[i];
        }
        const T denom = std::sqrt(second) / bias_correction2_sqrt + eps;
        p[i] = p[i] + neg_step_size * m[i] / denom;  // param.addcdiv_(exp_avg, denom, value=-step_size)
      }
    });
  }

  /// Steps a model (anything with parameters() and gradients() spans).
  template <class M>
    requires requires(M& model) {
      model.parameters();
      model.gradients();
    }
  void step(M& model) {
    step(model.parameters(), std::span<const T>(model.gradients()));
  }

  [[nodiscard]] double lr() const { return opt_.lr; }
  void set_lr(double lr) {
    check(lr >= 0.0, "learning rate", lr);
    opt_.lr = lr;
  }
  [[nodiscard]] const AdamOptions& options() const { return opt_; }

  /// Number of steps taken (torch's state['step']).
  [[nodiscard]] std::uint64_t step_count() const { return step_; }
  [[nodiscard]] std::span<const T> exp_avg() const { return exp_avg_; }
  [[nodiscard]] std::span<const T> exp_avg_sq() const { return exp_avg_sq_; }
  /// Empty unless amsgrad.
  [[nodiscard]] std::span<const T> max_exp_avg_sq() const { return max_exp_avg_sq_; }

  /// Restores a saved state. All vectors empty with step 0 means "not started"; otherwise exp_avg and exp_avg_sq have
  /// the same size and max_exp_avg_sq has it too when amsgrad (and is empty otherwise).
  void set_state(std::uint64_t step, std::vector<T> exp_avg, std::vector<T> exp_avg_sq,
                 std::vector<T> max_exp_avg_sq = {}) {
    const std::size_t n = exp_avg.size();
    const bool started = step != 0 || n != 0 || !exp_avg_sq.empty() || !max_exp_avg_sq.empty();
    if (started && (exp_avg_sq.size() != n || max_exp_avg_sq.size() != (opt_.amsgrad ? n : 0)))
      throw shape_error("Adam::set_state: exp_avg has " + std::to_string(n) + " values, exp_avg_sq " +
                        std::to_string(exp_avg_sq.size()) + ", max_exp_avg_sq " +
                        std::to_string(max_exp_avg_sq.size()) + " (amsgrad " + (opt_.amsgrad ? "on" : "off") + ")");
    step_ = step;
    exp_avg_ = std::move(exp_avg);
    exp_avg_sq_ = std::move(exp_avg_sq);
    max_exp_avg_sq_ = std::move(max_exp_avg_sq);
  }

  /// Forgets the state (step 0, moments released).
  void reset() { set_state(0, {}, {}, {}); }

 private:
  static void check(bool ok, const char* what, double value) {
    if (!ok) throw value_error("Adam: invalid " + std::string(what) + ": " + std::to_string(value));
  }
  // torch.maximum: NaN if either is NaN.
  static T maximum(T a, T b) {
    if (std::isnan(a) || std::isnan(b)) return std::numeric_limits<T>::quiet_NaN();
    return std::max(a, b);
  }

  AdamOptions opt_;
  std::uint64_t step_ = 0;
  std::vector<T> exp_avg_, exp_avg_sq_, max_exp_avg_sq_;
};

}  // namespace freemo::optim
