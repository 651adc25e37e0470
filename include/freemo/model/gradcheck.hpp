// Central-difference check of a composed model's whole training objective, for any FreeMo<PoseBranch, RhythmBranch>
// at double precision (nn::gradcheck does the same for one layer): the analytic gradient of the weighted total loss
// of one batch (FreeMo::objective, every policy's backward and the prior's divergence included) against
// (L(p + h) - L(p - h)) / 2h on up to `per_tensor` elements of every named parameter tensor.
//
//   freemo::model::Parameters<MyNet<double>> model(MyNet<double>{}, 1);
//   auto r = freemo::model::check_objective_gradient(model, freemo::model::Mode::trans, window, options, 1000);
//   if (!r) std::cerr << r;   // names the worst element
//
// The window should carry its reparameterisation noise (Window::noise) and the context a fixed seed, so every
// evaluation sees the same draw and the same Dropout masks.
#pragma once

#include <cstddef>
#include <cstdint>
#include <set>
#include <span>
#include <string>
#include <vector>

#include "freemo/model/freemo.hpp"
#include "freemo/nn/gradcheck.hpp"

namespace freemo::model {

template <class Net>
nn::GradcheckResult check_objective_gradient(Parameters<Net>& model, Mode mode, const Window<double>& in,
                                             const LossOptions& options, std::uint64_t step,
                                             const nn::Context& ctx = nn::Context{true, 99},
                                             std::size_t per_tensor = 6, nn::GradcheckOptions go = {}) {
  static_assert(std::is_same_v<typename Net::scalar_type, double>,
                "freemo::model::check_objective_gradient runs in double precision: compose the model with double");
  Outputs<double> out;
  typename Net::Workspace ws;
  model.zero_grad();
  // The analytic gradient with the running statistics read, never written, as every evaluation below.
  model.net().objective(ctx, model.weights(), mode, in, options, step, model.gradients().data(), out, ws);

  std::set<std::size_t> chosen;
  Rng pick(go.seed);
  for (const auto& info : model.table().parameters)
    for (std::size_t k = 0; k < per_tensor && info.size() != 0; ++k)
      chosen.insert(info.offset + static_cast<std::size_t>(pick.uniform01() * static_cast<double>(info.size())) %
                                      info.size());
  const std::vector<std::size_t> idx(chosen.begin(), chosen.end());
  std::vector<double> x(idx.size()), analytic(idx.size());
  for (std::size_t k = 0; k < idx.size(); ++k) {
    x[k] = model.parameters()[idx[k]];
    analytic[k] = model.gradients()[idx[k]];
  }
  std::vector<double> params(model.parameters().begin(), model.parameters().end());
  auto total = [&](std::span<const double> selected) {
    for (std::size_t k = 0; k < idx.size(); ++k) params[idx[k]] = selected[k];
    Outputs<double> o;
    typename Net::Workspace w;
    const LossTerms L = model.net().objective(ctx, nn::Weights<double>{params.data(), model.buffers().data(), nullptr},
                                              mode, in, options, step, nullptr, o, w);
    for (std::size_t k = 0; k < idx.size(); ++k) params[idx[k]] = x[k];
    return L.total;
  };
  return nn::check_gradient(total, x, analytic, "parameters", go);
}

}  // namespace freemo::model
