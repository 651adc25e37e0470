// PyTorch parity of the optimisers and gradient clipping: five training steps of a small MLP with
// torch.optim.Adam (plain with clip_grad_norm_, and amsgrad + weight decay) and with SGD + momentum, every
// intermediate compared, plus clip_grad_norm_ alone for the L2, L1 and infinity norms, against the goldens of
// tests/reference/make_goldens.py (float and double; tolerance rule in tests/golden_util.hpp).
#include <doctest/doctest.h>

#include <limits>
#include <span>
#include <string>
#include <vector>

#include "freemo/nn/activation.hpp"
#include "freemo/nn/linear.hpp"
#include "freemo/nn/loss.hpp"
#include "freemo/nn/model.hpp"
#include "freemo/nn/sequential.hpp"
#include "freemo/optim/adam.hpp"
#include "freemo/optim/clip.hpp"
#include "freemo/optim/sgd.hpp"
#include "golden_util.hpp"

// Everything below is in its own namespace: tests/CMakeLists.txt compiles this file together with others as
// one translation unit, where file-local names of different files must not meet.
namespace test_parity_optim {

using namespace freemo;
using namespace freemo::nn;
using namespace freemo::golden;

namespace {

template <class T>
using Mlp = Sequential<Linear<6, 8, T>, Tanh<T>, Linear<8, 3, T>>;

/// Optimiser state of `values` (a flat span over the model's parameters) against <case>/step<k>.<key>.<name>.
template <class T>
void check_state(Model<Mlp<T>>& model, const std::string& c, const std::string& prefix, std::span<const T> values) {
  REQUIRE(values.size() == Model<Mlp<T>>::parameter_count);
  for (const auto& info : model.table().parameters)
    check_close<T>(c, prefix + info.name, values.subspan(info.offset, info.size()), info.shape);
}

/// make_goldens.py `optimiser_case`: per step zero_grad, loss = mse_loss(net(x), target), backward,
/// clip_grad_norm (max_norm < 0: none), optimiser step; every step's loss, raw and clipped gradients, total norm,
/// parameters and optimiser state are compared.
template <class T, class Opt, class State>
void run_optimiser_case(const std::string& c, Opt opt, double max_norm, State check_opt_state) {
  INFO("golden case " << c << " in " << std::string(scalar_name<T>()));
  Model<Mlp<T>> model(Mlp<T>{}, 11);
  load_parameters(model, c);
  const Tensor<T> x = load<T>(c, "input"), target = load<T>(c, "target");
  workspace_t<Mlp<T>> ws;
  Tensor<T> y, gy;
  for (int k = 1; k <= 5; ++k) {
    const std::string step = "step" + std::to_string(k) + ".";
    CAPTURE(k);
    model.zero_grad();
    model.train_forward(Context{true, static_cast<std::uint64_t>(k)}, x, y, ws);
    const T loss = mse_loss(y, target, &gy);
    check_scalar(c, step + "loss", loss);
    model.backward(x, y, gy, nullptr, ws);
    check_parameter_gradients(model, c, step + "grad.");
    if (max_norm >= 0) {
      const double total = optim::clip_grad_norm(model.gradients(), max_norm);
      check_scalar<T>(c, step + "total_norm", static_cast<T>(total));
      check_parameter_gradients(model, c, step + "clipped_grad.");
    }
    opt.step(model);
    check_parameters(model, c, step + "param.");
    check_opt_state(model, opt, step);
  }
}

}  // namespace

TEST_CASE_TEMPLATE("parity: 5 Adam steps with clip_grad_norm match torch.optim.Adam", T, float, double) {
  const std::string c = "adam_clip";
  optim::AdamOptions o;
  o.lr = 0.01;
  const auto state = [&](Model<Mlp<T>>& m, const optim::Adam<T>& a, const std::string& s) {
    CHECK(a.step_count() == static_cast<std::uint64_t>(std::stoi(s.substr(4))));
    check_state<T>(m, c, s + "exp_avg.", a.exp_avg());
    check_state<T>(m, c, s + "exp_avg_sq.", a.exp_avg_sq());
  };
  run_optimiser_case<T>(c, optim::Adam<T>(o), 0.05, state);
}

TEST_CASE_TEMPLATE("parity: 5 Adam steps with amsgrad and weight decay match torch.optim.Adam", T, float, double) {
  const std::string c = "adam_amsgrad_wd";
  optim::AdamOptions o;
  o.lr = 0.02;
  o.beta1 = 0.8;
  o.beta2 = 0.99;
  o.eps = 1e-6;
  o.weight_decay = 0.05;
  o.amsgrad = true;
  const auto state = [&](Model<Mlp<T>>& m, const optim::Adam<T>& a, const std::string& s) {
    check_state<T>(m, c, s + "exp_avg.", a.exp_avg());
    check_state<T>(m, c, s + "exp_avg_sq.", a.exp_avg_sq());
    check_state<T>(m, c, s + "max_exp_avg_sq.", a.max_exp_avg_sq());
  };
  run_optimiser_case<T>(c, optim::Adam<T>(o), -1.0, state);
}

TEST_CASE_TEMPLATE("parity: 5 SGD-momentum steps with clip_grad_norm match torch.optim.SGD", T, float, double) {
  const std::string c = "sgd_momentum";
  optim::SGDOptions o;
  o.lr = 0.1;
  o.momentum = 0.9;
  const auto state = [&](Model<Mlp<T>>& m, const optim::SGD<T>& sgd, const std::string& s) {
    CHECK(sgd.has_momentum_buffer());
    check_state<T>(m, c, s + "momentum_buffer.", sgd.momentum_buffer());
  };
  run_optimiser_case<T>(c, optim::SGD<T>(o), 0.05, state);
}

TEST_CASE_TEMPLATE("parity: clip_grad_norm matches torch.nn.utils.clip_grad_norm_ for L2, L1 and inf", T, float,
                   double) {
  const std::string c = "clip_grad_norm";
  const Tensor<T> g = load<T>(c, "grad");
  struct Setting {
    const char* tag;
    double max_norm, norm_type;
  };
  for (const Setting s : {Setting{"l2", 1.0, 2.0}, Setting{"l1", 2.0, 1.0},
                          Setting{"inf", 0.5, std::numeric_limits<double>::infinity()},
                          Setting{"noclip", 100.0, 2.0}}) {
    CAPTURE(s.tag);
    Tensor<T> clipped = g;
    const double total = optim::clip_grad_norm(std::span<T>(clipped.data(), clipped.size()), s.max_norm, s.norm_type);
    check_scalar<T>(c, std::string(s.tag) + ".total_norm", static_cast<T>(total));
    check_close(c, std::string(s.tag) + ".clipped", clipped);
  }
}

}  // namespace test_parity_optim
