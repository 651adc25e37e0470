// SGD with momentum, dampening, Nesterov and weight decay over one flat span of parameters and one of gradients,
// as torch.optim.SGD 1.13 (`_single_tensor_sgd` in torch/optim/sgd.py): the first step's momentum buffer is a copy of
// the (decayed) gradient, later ones buf = momentum * buf + (1 - dampening) * g. Hyper-parameters are rounded to T
// and `add(x, alpha=a)` is a fused multiply-add, as in torch's vectorised CPU kernels.
#pragma once

#include <cmath>
#include <cstddef>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "freemo/core/error.hpp"

namespace freemo::optim {

struct SGDOptions {
  double lr = 1e-2;  ///< torch requires it explicitly; set it
  double momentum = 0, dampening = 0, weight_decay = 0;
  bool nesterov = false;
};

template <class T = float>
class SGD {
 public:
  using scalar_type = T;

  explicit SGD(SGDOptions options = {}) : opt_(options) {
    check(opt_.lr >= 0.0, "learning rate", opt_.lr);
    check(opt_.momentum >= 0.0, "momentum value", opt_.momentum);
    check(opt_.weight_decay >= 0.0, "weight_decay value", opt_.weight_decay);
    check(std::isfinite(opt_.dampening), "dampening value", opt_.dampening);
    if (opt_.nesterov && (opt_.momentum <= 0.0 || opt_.dampening != 0.0))
      throw value_error("SGD: Nesterov momentum requires a momentum and zero dampening");
  }

  void step(std::span<T> params, std::span<const T> grads) {
    if (params.size() != grads.size())
      throw shape_error("SGD::step: " + std::to_string(params.size()) + " parameters but " +
                        std::to_string(grads.size()) + " gradients");
    const bool use_momentum = opt_.momentum != 0.0;
    const bool first = !has_buffer_;
    if (use_momentum && !first && buffer_.size() != params.size())
      throw shape_error("SGD::step: " + std::to_string(params.size()) +
                        " parameters, but the momentum buffer holds " + std::to_string(buffer_.size()) +
                        " (the parameter span must not change size)");
    if (use_momentum && first) buffer_.assign(params.size(), T(0));

    const T weight_decay = static_cast<T>(opt_.weight_decay);
    const T momentum = static_cast<T>(opt_.momentum);
    const T one_minus_dampening = static_cast<T>(1.0 - opt_.dampening);
    const T neg_lr = static_cast<T>(-opt_.lr);
    const bool decay = opt_.weight_decay != 0.0;
    T* p = params.data();
    const T* g = grads.data();
    T* buf = buffer_.data();
    const std::size_t n = params.size();
    for (std::size_t i = 0; i < n; ++i) {
      T d = decay ? std::fma(p[i], weight_decay, g[i]) : g[i];  // d_p.add(param, alpha=wd)
      if (use_momentum) {
        buf[i] = first ? d : std::fma(d, one_minus_dampening, buf[i] * momentum);
        d = opt_.nesterov ? std::fma(buf[i], momentum, d) : buf[i];
      }
      p[i] = std::fma(d, neg_lr, p[i]);  // param.add_(d_p, alpha=-lr)
    }
    if (use_momentum) has_buffer_ = true;
  }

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
  [[nodiscard]] const SGDOptions& options() const { return opt_; }

  /// Whether a momentum buffer exists yet (torch's state['momentum_buffer'] is not None).
  [[nodiscard]] bool has_momentum_buffer() const { return has_buffer_; }
  [[nodiscard]] std::span<const T> momentum_buffer() const { return buffer_; }
  /// Restores a saved buffer; an empty vector means "none yet" (the next step copies the gradient).
  void set_momentum_buffer(std::vector<T> buffer) {
    has_buffer_ = !buffer.empty();
    buffer_ = std::move(buffer);
  }

 private:
  static void check(bool ok, const char* what, double value) {
    if (!ok) throw value_error("SGD: invalid " + std::string(what) + ": " + std::to_string(value));
  }

  SGDOptions opt_;
  std::vector<T> buffer_;
  bool has_buffer_ = false;
};

}  // namespace freemo::optim
