// Central-difference gradient checks in double precision, for the kit's layers and for yours.
//
//   freemo::nn::GradcheckResult r = freemo::nn::gradcheck(MyLayer<double>{}, {batch, features});
//   if (!r) std::cerr << r;   // names the worst element: which tensor, which index, analytic vs numeric
//
// The check uses the scalar loss L = sum(y * r) with a fixed random r, so backward is called with gy = r, and
// compares every input and parameter gradient (or a random subset of each, see `max_checks_per_tensor`) with
// (L(v + h) - L(v - h)) / 2h. An element passes when |analytic - numeric| <= atol + rtol * max(|analytic|, |numeric|).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <functional>
#include <ostream>
#include <span>
#include <sstream>
#include <string>
#include <vector>

#include "freemo/nn/layer.hpp"

namespace freemo::nn {

struct GradcheckOptions {
  double step = 1e-6;                     ///< h of the central difference
  double rtol = 1e-5;                     ///< relative tolerance
  double atol = 1e-7;                     ///< absolute tolerance (numeric noise is about 1e-16 * |L| / h)
  std::size_t max_checks_per_tensor = 0;  ///< 0: every element; else a random subset of this many per tensor
  double parameter_jitter = 0.1;          ///< parameters get N(0, jitter^2) added after initialisation
  std::uint64_t seed = 1;                 ///< draws the input, the parameters, r and the subsets
  bool training = false;                  ///< run forward in training mode (BatchNorm batch statistics, Dropout)
  bool check_input = true;                ///< also check the input gradient
};

struct GradcheckResult {
  bool passed = true;
  std::size_t checked = 0;      ///< number of elements compared
  std::size_t failures = 0;
  double max_abs_error = 0.0;
  double max_rel_error = 0.0;
  std::string worst;            ///< the element with the largest error relative to its tolerance

  explicit operator bool() const { return passed; }
  friend std::ostream& operator<<(std::ostream& os, const GradcheckResult& r) {
    return os << (r.passed ? "gradient check passed" : "gradient check FAILED") << ": " << r.checked
              << " elements, " << r.failures << " outside tolerance, max abs error " << r.max_abs_error
              << ", max rel error " << r.max_rel_error << "; worst: " << r.worst;
  }
};

namespace detail {
/// Accumulates comparisons of analytic and numeric derivatives into a result.
struct GradcheckTally {
  const GradcheckOptions& opt;
  GradcheckResult result{};
  double worst_ratio = -1.0;

  void compare(const std::string& what, double analytic, double numeric) {
    const double err = std::abs(analytic - numeric);
    const double scale = std::max(std::abs(analytic), std::abs(numeric));
    const double tol = opt.atol + opt.rtol * scale;
    ++result.checked;
    result.max_abs_error = std::max(result.max_abs_error, err);
    if (scale > 0) result.max_rel_error = std::max(result.max_rel_error, err / scale);
    const bool ok = err <= tol && std::isfinite(analytic) && std::isfinite(numeric);
    if (!ok) {
      ++result.failures;
      result.passed = false;
    }
    const double ratio = std::isfinite(err) ? err / tol : 1e300;
    if (ratio > worst_ratio) {
      worst_ratio = ratio;
      std::ostringstream s;
      s.precision(12);
      s << what << ": analytic " << analytic << ", numeric " << numeric;
      result.worst = s.str();
    }
  }
};

inline std::vector<std::size_t> pick_indices(std::size_t n, std::size_t max_checks, Rng& rng) {
  std::vector<std::size_t> idx(n);
  for (std::size_t i = 0; i < n; ++i) idx[i] = i;
  if (max_checks == 0 || max_checks >= n) return idx;
  for (std::size_t i = 0; i < max_checks; ++i) {  // partial Fisher-Yates
    const std::size_t j = i + static_cast<std::size_t>(rng.uniform01() * static_cast<double>(n - i));
    std::swap(idx[i], idx[std::min(j, n - 1)]);
  }
  idx.resize(max_checks);
  return idx;
}
}  // namespace detail

/// Compares an analytic gradient of a scalar function with central differences at `x`.
inline GradcheckResult check_gradient(const std::function<double(std::span<const double>)>& f,
                                      std::span<const double> x, std::span<const double> analytic,
                                      const std::string& name = "x", const GradcheckOptions& opt = {}) {
  if (x.size() != analytic.size())
    throw shape_error("check_gradient: " + std::to_string(x.size()) + " values but " +
                      std::to_string(analytic.size()) + " gradient entries");
  detail::GradcheckTally tally{opt};
  std::vector<double> v(x.begin(), x.end());
  Rng rng(opt.seed);
  for (std::size_t i : detail::pick_indices(v.size(), opt.max_checks_per_tensor, rng)) {
    const double keep = v[i];
    v[i] = keep + opt.step;
    const double up = f(v);
    v[i] = keep - opt.step;
    const double down = f(v);
    v[i] = keep;
    tally.compare(name + "[" + std::to_string(i) + "]", analytic[i], (up - down) / (2 * opt.step));
  }
  return tally.result;
}

/// Checks every input and parameter gradient of `layer` (scalar type double) on a random input of `input_shape`.
/// `input` may be given to check at a particular point instead (it must then have `input_shape`).
template <class L>
GradcheckResult gradcheck(const L& layer, const Shape& input_shape, const GradcheckOptions& opt = {},
                          const Tensor<double>* input = nullptr) {
  static_assert(check_layer<L>(), "freemo::nn::gradcheck: the argument must satisfy freemo::nn::Layer");
  static_assert(std::is_same_v<typename L::scalar_type, double>,
                "freemo::nn::gradcheck runs in double precision: instantiate the layer with double");
  Rng rng(opt.seed);
  std::vector<double> params(parameter_count_v<L>), buffers(buffer_count_v<L>);
  initialize_layer(layer, params.data(), buffers.data(), rng);
  for (auto& p : params) p += opt.parameter_jitter * rng.normal();
  ParameterTable table;
  describe_layer(layer, table, Scope{});

  Tensor<double> x = input ? *input : Tensor<double>::from_shape(input_shape);
  if (!input)
    for (auto& v : x) v = rng.normal();
  const Context ctx{opt.training, opt.seed * 7919 + 13};
  workspace_t<L> ws;
  Tensor<double> y;
  auto loss_at = [&](const std::vector<double>& p, const Tensor<double>& in, const Tensor<double>& r) {
    Weights<double> w{p.data(), buffers.data(), nullptr};
    Tensor<double> out;
    workspace_t<L> scratch;
    layer.forward(ctx, w, in, out, scratch);
    double s = 0;
    for (std::size_t i = 0; i < out.size(); ++i) s += out.data()[i] * r.data()[i];
    return s;
  };

  const Weights<double> w{params.data(), buffers.data(), nullptr};
  layer.forward(ctx, w, x, y, ws);
  Tensor<double> r = Tensor<double>::from_shape(shape_of(y));
  for (auto& v : r) v = rng.normal();
  std::vector<double> grads(params.size(), 0.0);
  Tensor<double> gx;
  layer.backward(w, grads.data(), x, y, r, opt.check_input ? &gx : nullptr, ws);

  detail::GradcheckTally tally{opt};
  if (opt.check_input) {
    if (gx.shape() != x.shape())
      throw shape_error("gradcheck: backward wrote an input gradient of shape " + shape_string(gx.shape()) +
                        " for an input of shape " + shape_string(x.shape()));
    for (std::size_t i : detail::pick_indices(x.size(), opt.max_checks_per_tensor, rng)) {
      const double keep = x.data()[i];
      x.data()[i] = keep + opt.step;
      const double up = loss_at(params, x, r);
      x.data()[i] = keep - opt.step;
      const double down = loss_at(params, x, r);
      x.data()[i] = keep;
      tally.compare("input[" + std::to_string(i) + "]", gx.data()[i], (up - down) / (2 * opt.step));
    }
  }
  for (const auto& info : table.parameters) {
    for (std::size_t k : detail::pick_indices(info.size(), opt.max_checks_per_tensor, rng)) {
      const std::size_t i = info.offset + k;
      const double keep = params[i];
      params[i] = keep + opt.step;
      const double up = loss_at(params, x, r);
      params[i] = keep - opt.step;
      const double down = loss_at(params, x, r);
      params[i] = keep;
      tally.compare(info.name + "[" + std::to_string(k) + "]", grads[i], (up - down) / (2 * opt.step));
    }
  }
  return tally.result;
}

}  // namespace freemo::nn
