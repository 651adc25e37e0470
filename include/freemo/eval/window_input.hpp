// The input of the evaluation networks (fgd.hpp's feature autoencoder, quality.hpp's real-versus-generated
// classifier): motion windows of Frames x Dims, flattened to rows of Frames * Dims values and standardised per
// coordinate with the mean and standard deviation of the REAL training windows (computed over all their frames), so
// that both networks see inputs of unit scale whatever the motion's units. The statistics are stored in the
// networks' checkpoints (extra tensors "input.mean", "input.std"), so a loaded network standardises exactly as it was
// trained. A coordinate whose real standard deviation is below 1e-8 times the largest one is divided by 1.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <string>
#include <vector>

#include "freemo/core/error.hpp"
#include "freemo/core/random.hpp"
#include "freemo/core/tensor.hpp"
#include "freemo/eval/motion_input.hpp"
#include "freemo/io/checkpoint.hpp"

namespace freemo::eval {

/// Per-coordinate mean and standard deviation of real windows.
struct WindowStats {
  std::vector<double> mean, std;

  /// Of `windows` (N, frames, dims): over all N * frames rows.
  template <class T>
  static WindowStats of(const Tensor<T>& windows) {
    const std::size_t d = windows.shape()[2], rows = windows.shape()[0] * windows.shape()[1];
    WindowStats s{std::vector<double>(d, 0.0), std::vector<double>(d, 0.0)};
    for (std::size_t r = 0; r < rows; ++r)
      for (std::size_t k = 0; k < d; ++k) s.mean[k] += windows.data()[r * d + k];
    for (auto& m : s.mean) m /= double(rows);
    for (std::size_t r = 0; r < rows; ++r)
      for (std::size_t k = 0; k < d; ++k) {
        const double c = windows.data()[r * d + k] - s.mean[k];
        s.std[k] += c * c;
      }
    double largest = 0;
    for (auto& v : s.std) largest = std::max(largest, v = std::sqrt(v / double(rows)));
    for (auto& v : s.std)
      if (!(v > 1e-8 * largest) || v == 0) v = 1;
    return s;
  }

  void to_checkpoint(std::vector<io::StoredTensor>& extra) const {
    extra.push_back(io::StoredTensor::from("input.mean", io::TensorKind::extra, Shape{mean.size()},
                                           std::span<const double>(mean)));
    extra.push_back(io::StoredTensor::from("input.std", io::TensorKind::extra, Shape{std.size()},
                                           std::span<const double>(std)));
  }
  static WindowStats from_checkpoint(const io::Checkpoint& ckpt, std::size_t dims, const std::string& source) {
    WindowStats s;
    for (auto [name, out] : {std::pair{"input.mean", &s.mean}, std::pair{"input.std", &s.std}}) {
      const io::StoredTensor* t = ckpt.find(name);
      if (!t || t->scalar != io::ScalarType::float64 || t->shape != Shape{dims})
        throw format_error("checkpoint '" + source + "': needs a float64 extra tensor '" + name + "' of shape (" +
                           std::to_string(dims) + ",)");
      *out = t->values<double>();
    }
    for (double v : s.std)
      if (!(std::isfinite(v) && v > 0)) throw format_error("checkpoint '" + source + "': input.std holds " + std::to_string(v));
    return s;
  }
};

/// Checks that `windows` is (N, frames, dims) with N >= min_count, finite.
template <class T>
void require_windows(std::string_view who, std::string_view what, const Tensor<T>& windows, std::size_t frames,
                     std::size_t dims, std::size_t min_count = 1) {
  require_shape(who, what, windows, {0, frames, dims});
  require_finite(who, what, windows);
  if (windows.shape()[0] < min_count)
    throw shape_error(std::string(who) + ": " + std::string(what) + " holds " + std::to_string(windows.shape()[0]) +
                      " windows, at least " + std::to_string(min_count) + " are needed");
}

/// Rows `rows` of `windows` (N, frames, dims), standardised, as a (rows.size(), frames * dims) batch.
template <class T>
Tensor<T> standardized_batch(const Tensor<T>& windows, std::span<const std::size_t> rows, const WindowStats& s) {
  const std::size_t d = windows.shape()[2], m = windows.shape()[1] * d;
  Tensor<T> b = Tensor<T>::from_shape({rows.size(), m});
  for (std::size_t i = 0; i < rows.size(); ++i)
    for (std::size_t k = 0; k < m; ++k)
      b.data()[i * m + k] = static_cast<T>((double(windows.data()[rows[i] * m + k]) - s.mean[k % d]) / s.std[k % d]);
  return b;
}

/// `count` indices drawn uniformly from [0, n) with replacement.
inline std::vector<std::size_t> draw_indices(Rng& rng, std::size_t n, std::size_t count) {
  std::vector<std::size_t> v(count);
  for (auto& i : v) i = std::min<std::size_t>(n - 1, static_cast<std::size_t>(rng.uniform01() * double(n)));
  return v;
}

/// A permutation of [0, n) (Fisher-Yates with `rng`).
inline std::vector<std::size_t> permutation(Rng& rng, std::size_t n) {
  std::vector<std::size_t> v(n);
  for (std::size_t i = 0; i < n; ++i) v[i] = i;
  for (std::size_t i = n; i > 1; --i)
    std::swap(v[i - 1], v[std::min<std::size_t>(i - 1, static_cast<std::size_t>(rng.uniform01() * double(i)))]);
  return v;
}

}  // namespace freemo::eval
