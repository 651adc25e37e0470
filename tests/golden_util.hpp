// Test helper for the PyTorch parity tests (tests/test_parity_*.cpp): loads the goldens that
// tests/reference/make_goldens.py writes under FREEMO_GOLDEN_DIR and compares the kit's results with them.
//
// Tolerance (also stated in tests/reference/README.md). An actual tensor A matches its golden tensor G when the
// shapes are equal and, for every element i,
//
//     |A_i - G_i| <= rtol * (|G_i| + max_j |G_j|)
//
// with rtol = 1e-10 for double runs and 1e-5 for float runs. The |G_i| term makes it a relative test for each
// element; the max_j |G_j| term (the scale of the whole tensor) is there because sums of products lose accuracy
// relative to the magnitude of their terms, not of the result: an element that comes out near zero by cancellation
// carries an error of the order eps * (tensor scale), which a purely element-wise relative test would reject.
// An all-zero golden tensor therefore demands exact zeros. NaN never matches.
//
// A golden file that is missing or unreadable fails the test with an exception naming the file.
#pragma once

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <filesystem>
#include <fstream>
#include <limits>
#include <span>
#include <sstream>
#include <stdexcept>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

#include "freemo/core/tensor.hpp"
#include "freemo/io/npy.hpp"
#include "freemo/nn/layer.hpp"
#include "freemo/nn/model.hpp"

#ifndef FREEMO_GOLDEN_DIR
#error "FREEMO_GOLDEN_DIR must name tests/golden (tests/CMakeLists.txt defines it)"
#endif

namespace freemo::golden {

/// Relative tolerance of a parity comparison for scalar type T (see the top of this file).
template <class T>
inline constexpr double rtol = std::is_same_v<T, double> ? 1e-10 : 1e-5;

inline std::filesystem::path case_dir(std::string_view case_name) {
  return std::filesystem::path(FREEMO_GOLDEN_DIR) / std::string(case_name);
}

/// tests/golden/<case>/<name>.npy
inline std::filesystem::path file_path(std::string_view case_name, std::string_view name) {
  return case_dir(case_name) / (std::string(name) + ".npy");
}

inline constexpr const char* regenerate_hint =
    "(the goldens are made by: /usr/bin/python3 tests/reference/make_goldens.py)";

/// Loads a float64 golden tensor, failing (by exception) with the file's name when it is missing, unreadable, truncated
/// or not float64. Read with the kit's own strict .npy parser (freemo/io/npy.hpp), not xt::load_npy: the parser checks
/// every byte count, and xtensor's reader instantiates std::regex, which costs each test program seconds to compile.
inline Tensor<double> load_double(std::string_view case_name, std::string_view name) {
  const auto path = file_path(case_name, name);
  if (!std::filesystem::is_regular_file(path))
    throw std::runtime_error("missing golden file " + path.string() + " " + regenerate_hint);
  try {
    const std::string bytes = io::read_file(path);
    const io::detail::NpyHeader h = io::detail::parse_npy_header(path, bytes);
    if (h.kind != 'f' || h.item != 8) throw std::runtime_error("not float64");
    return io::parse_npy<double>(bytes, path);
  } catch (const std::exception& e) {
    throw std::runtime_error("cannot read golden file " + path.string() + ": " + e.what() + " " + regenerate_hint);
  }
}

/// A golden tensor in scalar type T. The goldens' inputs are exactly representable in float, so this is exact for
/// them; reference outputs are only compared, never cast.
template <class T>
Tensor<T> load(std::string_view case_name, std::string_view name) {
  const Tensor<double> d = load_double(case_name, name);
  Tensor<T> t = Tensor<T>::from_shape(d.shape());
  std::transform(d.begin(), d.end(), t.begin(), [](double v) { return static_cast<T>(v); });
  return t;
}

/// A golden scalar (stored as shape (1,)).
inline double load_scalar(std::string_view case_name, std::string_view name) {
  const Tensor<double> d = load_double(case_name, name);
  if (d.size() != 1)
    throw std::runtime_error("golden file " + file_path(case_name, name).string() + " holds " +
                             std::to_string(d.size()) + " values, expected one");
  return d.data()[0];
}

/// Outcome of one comparison; `message` explains a mismatch.
struct Comparison {
  bool ok = true;
  std::string message;
};

namespace detail {
inline std::string index_string(std::size_t flat, const Shape& shape) {
  std::vector<std::size_t> idx(shape.size());
  for (std::size_t d = shape.size(); d-- > 0;) {
    idx[d] = shape[d] ? flat % shape[d] : 0;
    flat = shape[d] ? flat / shape[d] : 0;
  }
  std::string s = "[";
  for (std::size_t d = 0; d < idx.size(); ++d) s += (d ? ", " : "") + std::to_string(idx[d]);
  return s + "]";
}
}  // namespace detail

/// Compares `n` values at `actual` of shape `actual_shape` with `golden` under the rule at the top of this file.
template <class T>
Comparison compare(std::string_view what, const T* actual, const Shape& actual_shape, const Tensor<double>& golden,
                   double rtol) {
  Comparison c;
  const Shape gshape = shape_of(golden);
  if (actual_shape != gshape) {
    c.ok = false;
    c.message = std::string(what) + ": shape " + shape_string(actual_shape) + " but the golden has " +
                shape_string(gshape);
    return c;
  }
  const double* g = golden.data();
  const std::size_t n = golden.size();
  double scale = 0.0;
  for (std::size_t i = 0; i < n; ++i) scale = std::max(scale, std::abs(g[i]));
  std::size_t bad = 0, worst = 0;
  double worst_ratio = -1.0;
  for (std::size_t i = 0; i < n; ++i) {
    const double a = static_cast<double>(actual[i]);
    const double err = std::abs(a - g[i]);
    const double tol = rtol * (std::abs(g[i]) + scale);
    const bool pass = err <= tol;  // false for NaN
    const double ratio = pass ? (tol > 0 ? err / tol : 0.0) : (std::isnan(err) ? std::numeric_limits<double>::infinity()
                                                                               : (tol > 0 ? err / tol : 1e300));
    if (!pass) ++bad;
    if (ratio > worst_ratio) {
      worst_ratio = ratio;
      worst = i;
    }
  }
  if (bad) {
    std::ostringstream os;
    os.precision(17);
    const double a = static_cast<double>(actual[worst]);
    os << what << ": " << bad << " of " << n << " elements outside |a-g| <= rtol*(|g|+max|G|) (rtol " << rtol
       << ", max|G| " << scale << "); worst at " << detail::index_string(worst, gshape) << ": actual " << a
       << ", golden " << g[worst] << ", |a-g| " << std::abs(a - g[worst]) << " > "
       << rtol * (std::abs(g[worst]) + scale);
    c.ok = false;
    c.message = os.str();
  }
  return c;
}

template <class T>
Comparison compare(std::string_view what, const Tensor<T>& actual, const Tensor<double>& golden, double rtol) {
  return compare(what, actual.data(), shape_of(actual), golden, rtol);
}

/// doctest CHECK that `actual` matches golden file <case>/<name>.npy within rtol<T>.
template <class T>
void check_close(std::string_view case_name, std::string_view name, const Tensor<T>& actual) {
  const Comparison c = compare(std::string(case_name) + "/" + std::string(name), actual,
                               load_double(case_name, name), rtol<T>);
  CHECK_MESSAGE(c.ok, c.message);
}

/// As above for values viewed in a model's flat memory, with the golden's expected shape `shape`.
template <class T>
void check_close(std::string_view case_name, std::string_view name, std::span<const T> actual, const Shape& shape) {
  const Tensor<double> golden = load_double(case_name, name);
  Comparison c;
  if (actual.size() != element_count(shape)) {
    c.ok = false;
    c.message = std::string(case_name) + "/" + std::string(name) + ": " + std::to_string(actual.size()) +
                " values for shape " + shape_string(shape);
  } else {
    c = compare(std::string(case_name) + "/" + std::string(name), actual.data(), shape, golden, rtol<T>);
  }
  CHECK_MESSAGE(c.ok, c.message);
}

/// doctest CHECK that a scalar matches golden <case>/<name>.npy (shape (1,)).
template <class T>
void check_scalar(std::string_view case_name, std::string_view name, T actual) {
  const T values[1] = {actual};
  const Comparison c =
      compare(std::string(case_name) + "/" + std::string(name), values, Shape{1}, load_double(case_name, name),
              rtol<T>);
  CHECK_MESSAGE(c.ok, c.message);
}

/// Names of the golden files <case>/<prefix>*.npy, with the prefix and ".npy" removed ("param." -> "body.0.weight").
inline std::vector<std::string> names_with_prefix(std::string_view case_name, std::string_view prefix) {
  std::vector<std::string> names;
  const auto dir = case_dir(case_name);
  if (!std::filesystem::is_directory(dir))
    throw std::runtime_error("missing golden directory " + dir.string() + " " + regenerate_hint);
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    const std::string f = entry.path().filename().string();
    if (f.size() > prefix.size() + 4 && f.compare(0, prefix.size(), prefix) == 0 &&
        f.compare(f.size() - 4, 4, ".npy") == 0)
      names.push_back(f.substr(prefix.size(), f.size() - prefix.size() - 4));
  }
  std::sort(names.begin(), names.end());
  return names;
}

namespace detail {
/// Copies golden <case>/<prefix><name>.npy into every tensor of `infos` (by name), checking shapes, and checks that
/// the golden holds no <prefix>* tensor the model lacks.
template <class T>
void load_named(std::string_view case_name, std::string_view prefix, const std::vector<nn::TensorInfo>& infos,
                std::span<T> memory) {
  for (const auto& info : infos) {
    const std::string file = std::string(prefix) + info.name;
    const Tensor<double> g = load_double(case_name, file);
    if (shape_of(g) != info.shape)
      throw std::runtime_error("golden " + file_path(case_name, file).string() + " has shape " +
                               shape_string(g.shape()) + " but the model's '" + info.name + "' has " +
                               shape_string(info.shape));
    std::transform(g.begin(), g.end(), memory.begin() + static_cast<std::ptrdiff_t>(info.offset),
                   [](double v) { return static_cast<T>(v); });
  }
  for (const auto& name : names_with_prefix(case_name, prefix)) {
    const bool known = std::any_of(infos.begin(), infos.end(), [&](const auto& i) { return i.name == name; });
    CHECK_MESSAGE(known, "golden " << case_name << " has " << prefix << name << " but the model has no tensor '"
                                   << name << "'");
  }
}
}  // namespace detail

/// Sets every parameter of `model` from <case>/param.<name>.npy (state_dict names).
template <class Net>
void load_parameters(nn::Model<Net>& model, std::string_view case_name) {
  detail::load_named(case_name, "param.", model.table().parameters, model.parameters());
}

/// Sets every buffer of `model` from <case>/buffer.<name>.npy.
template <class Net>
void load_buffers(nn::Model<Net>& model, std::string_view case_name) {
  detail::load_named(case_name, "buffer.", model.table().buffers, model.buffers());
}

/// Checks every parameter gradient of `model` against <case>/<prefix><name>.npy, scaled by `factor`.
template <class Net>
void check_parameter_gradients(nn::Model<Net>& model, std::string_view case_name, std::string_view prefix = "grad.",
                               double factor = 1.0) {
  using T = typename Net::scalar_type;
  for (const auto& info : model.table().parameters) {
    const std::string file = std::string(prefix) + info.name;
    Tensor<double> g = load_double(case_name, file);
    if (factor != 1.0) g *= factor;
    const auto values = model.gradient(info.name).values;
    const Comparison c = compare(std::string(case_name) + "/" + file + (factor != 1.0 ? " (x2)" : ""),
                                 values.data(), info.shape, g, rtol<T>);
    CHECK_MESSAGE(c.ok, c.message);
  }
}

/// Checks every parameter (prefix "param.") or buffer (prefix "buffer_after.") of `model` against the golden.
template <class Net>
void check_parameters(nn::Model<Net>& model, std::string_view case_name, std::string_view prefix) {
  using T = typename Net::scalar_type;
  for (const auto& info : model.table().parameters) {
    const auto values = model.parameter(info.name).values;
    check_close<T>(case_name, std::string(prefix) + info.name, std::span<const T>(values.data(), values.size()),
                   info.shape);
  }
}
template <class Net>
void check_buffers(nn::Model<Net>& model, std::string_view case_name, std::string_view prefix) {
  using T = typename Net::scalar_type;
  for (const auto& info : model.table().buffers) {
    const auto values = model.buffer(info.name).values;
    check_close<T>(case_name, std::string(prefix) + info.name, std::span<const T>(values.data(), values.size()),
                   info.shape);
  }
}

/// The whole check of a single-input layer case written by make_goldens.py `layer_case`:
///   parameters (and buffers) from the golden, forward (training mode through Model::train_forward when
///   `training`), output, backward with grad_output, grad_input and every parameter gradient; buffers after the
///   training forward (buffer_after.*). Then a second backward with gx = nullptr must ACCUMULATE the parameter
///   gradients (twice the golden), as the layer contract and PyTorch's autograd do.
template <class Net>
void check_layer_case(std::string_view case_name, const Net& net = Net{}, bool training = false) {
  using T = typename Net::scalar_type;
  INFO("golden case " << case_name << " in " << std::string(nn::scalar_name<T>()));
  nn::Model<Net> model(net, 12345);
  load_parameters(model, case_name);
  if constexpr (nn::Model<Net>::buffer_count > 0) load_buffers(model, case_name);
  const Tensor<T> x = load<T>(case_name, "input");
  Tensor<T> y;
  nn::workspace_t<Net> ws;
  const nn::Context ctx{training, 7};
  if (training)
    model.train_forward(ctx, x, y, ws);
  else
    model.forward(ctx, x, y, ws);
  check_close(case_name, "output", y);

  const Tensor<T> gy = load<T>(case_name, "grad_output");
  Tensor<T> gx;
  model.zero_grad();
  model.backward(x, y, gy, &gx, ws);
  check_close(case_name, "grad_input", gx);
  check_parameter_gradients(model, case_name);
  if constexpr (nn::Model<Net>::buffer_count > 0) {
    // Training mode writes the updated running statistics; evaluation mode must leave them as they were.
    check_buffers(model, case_name, training ? "buffer_after." : "buffer.");
  }
  if constexpr (nn::Model<Net>::parameter_count > 0) {
    model.backward(x, y, gy, nullptr, ws);
    check_parameter_gradients(model, case_name, "grad.", 2.0);
  }
}

}  // namespace freemo::golden
