// Pose normalisation as FreeMo trains on it: per-clip localisation (neck centring, neck-nose scaling), then a z-score
// with statistics fitted on the training frames. The statistics are a value saved with a model (named checkpoint
// tensors, or the official norm_stats.npy) and applied and undone exactly.
//
// Official code (TheTempAccount/Co-Speech-Motion-Generation b721f97, src/data_utils/dataloader_torch.py,
// PoseDataset._load_them_all and MultiVidData._normalization_stats):
//   localisation, per clip:  scale = mean over frames of |neck_y - nose_y| (pixels; OpenPose Neck and Nose, points 1
//                            and 0 of the 54-point layout); for every frame: p = (p - neck_of_that_frame) / scale, the
//                            same scale for x and y. So the neck is exactly (0, 0) and the unit is the neck-nose
//                            vertical distance. This is exactly what `localize` computes (not the Euclidean distance).
//   z-score "new" (HEAD, NormMethod::global_xy): one mean and one population std (ddof 0) for x and one for y, over all
//                            points (the all-zero neck included) of all frames; repeated to every point.
//   z-score "old" (the paper model's norm_stats.npy, NormMethod::per_dim): mean and population std per dimension.
//   In both, a std of exactly 0 becomes 1e-9. normalised = (p - mean) / std; undone as n * std + mean.
//
// Layout: frames are (N, D) time-major with D = 2 * points, interleaved x0, y0, x1, y1, ... (D = 108 for FreeMo's 54
// points). Network tensors are channel-first (B, D, T) (as the official PoseDataset's (C=108, T=25) tensors); the
// *_channels functions apply the same statistics along axis 1 of (B, D, T) or axis 0 of (D, T).
//
// Files: norm_stats.npy is the official array np.save((mean, std)) with mean and std of shape (1, 1, D), i.e. one
// float64 array of shape (2, 1, 1, D); (2, D) and (2, 1, D) are read too. Checkpoint tensors (freemo::io) are
// "<prefix>mean" (D,), "<prefix>std" (D,) and "<prefix>method" (1,) = 0 global_xy / 1 per_dim, all kind `extra`.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstddef>
#include <filesystem>
#include <limits>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "freemo/core/error.hpp"
#include "freemo/core/tensor.hpp"
#include "freemo/io/checkpoint.hpp"
#include "freemo/io/npy.hpp"
#include "freemo/motion/motion.hpp"

namespace freemo::motion {

// ---- localisation --------------------------------------------------------------------------------------------------

/// Which points localisation uses (indices into the point list; FreeMo's layout: 0 Nose, 1 Neck).
struct LocalizeOptions {
  std::size_t neck = 1;
  std::size_t nose = 0;
};

/// A localised clip: frames (N, D) neck-centred and divided by `scale` (the clip's mean |neck_y - nose_y|).
template <class T>
struct Localized {
  Tensor<T> frames;
  T scale{};
};

namespace norm_detail {
template <class T>
void require_frames(std::string_view who, const Tensor<T>& frames, const LocalizeOptions* opt = nullptr) {
  if (frames.dimension() != 2 || frames.shape()[0] == 0 || frames.shape()[1] == 0 || frames.shape()[1] % 2 != 0)
    throw shape_error(std::string(who) + ": frames have shape " + shape_string(frames.shape()) +
                      ", expected (N, D) with N >= 1 and D = 2 * points");
  if (opt) {
    const std::size_t points = frames.shape()[1] / 2;
    if (opt->neck >= points || opt->nose >= points)
      throw value_error(std::string(who) + ": neck point " + std::to_string(opt->neck) + " or nose point " +
                        std::to_string(opt->nose) + " is outside the " + std::to_string(points) + " points");
  }
}
template <class T>
void require_finite(std::string_view who, const Tensor<T>& t) {
  for (std::size_t i = 0; i < t.size(); ++i)
    if (!std::isfinite(t.data()[i]))
      throw value_error(std::string(who) + ": value " + std::to_string(i) + " is not finite");
}

/// A number as %.17g (std::to_string prints 1e-9 as 0.000000).
inline std::string num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

/// Neumaier-compensated sum (the fitted statistics do not depend on the number of frames' rounding).
struct Sum {
  double s = 0, c = 0;
  void add(double v) {
    const double t = s + v;
    c += std::abs(s) >= std::abs(v) ? (s - t) + v : (v - t) + s;
    s = t;
  }
  [[nodiscard]] double value() const { return s + c; }
};
}  // namespace norm_detail

/// The clip's scale: mean over frames of |neck_y - nose_y| (official PoseDataset._load_them_all). Throws value_error
/// if it is zero or not finite (the official code would divide by it).
template <class T>
T neck_nose_scale(const Tensor<T>& frames, const LocalizeOptions& opt = {}) {
  norm_detail::require_frames("neck_nose_scale", frames, &opt);
  const std::size_t n = frames.shape()[0], d = frames.shape()[1];
  norm_detail::Sum sum;
  for (std::size_t t = 0; t < n; ++t) {
    const T* f = frames.data() + t * d;
    sum.add(std::abs(static_cast<double>(f[2 * opt.neck + 1]) - static_cast<double>(f[2 * opt.nose + 1])));
  }
  const double scale = sum.value() / static_cast<double>(n);
  if (!(scale > 0) || !std::isfinite(scale))
    throw value_error("neck_nose_scale: the clip's mean |neck_y - nose_y| is " + norm_detail::num(scale) +
                      " over " + std::to_string(n) + " frames; it must be finite and positive");
  return static_cast<T>(scale);
}

/// Every frame minus its own neck, divided by `scale` (official PoseDataset._load_them_all).
template <class T>
Tensor<T> localize(const Tensor<T>& frames, T scale, const LocalizeOptions& opt = {}) {
  norm_detail::require_frames("localize", frames, &opt);
  if (!(scale > 0) || !std::isfinite(scale))
    throw value_error("localize: scale " + norm_detail::num(static_cast<double>(scale)) +
                      " must be finite and positive");
  norm_detail::require_finite("localize: frames", frames);
  const std::size_t n = frames.shape()[0], d = frames.shape()[1];
  Tensor<T> out = Tensor<T>::from_shape({n, d});
  for (std::size_t t = 0; t < n; ++t) {
    const T* f = frames.data() + t * d;
    T* o = out.data() + t * d;
    const T nx = f[2 * opt.neck], ny = f[2 * opt.neck + 1];
    for (std::size_t p = 0; p < d / 2; ++p) {
      o[2 * p] = (f[2 * p] - nx) / scale;
      o[2 * p + 1] = (f[2 * p + 1] - ny) / scale;
    }
  }
  return out;
}

/// Localises a clip with its own scale (`neck_nose_scale`).
template <class T>
Localized<T> localize(const Tensor<T>& frames, const LocalizeOptions& opt = {}) {
  const T scale = neck_nose_scale(frames, opt);
  return {localize(frames, scale, opt), scale};
}

/// A 2D motion's positions as frames (N, 2 * points), interleaved x, y (the layout the functions here take).
template <class T>
Tensor<T> pose_frames(const Motion<T>& m) {
  if (m.dims() != 2 || m.positions.dimension() != 3)
    throw shape_error("pose_frames: motion '" + m.skeleton.name + "' has positions " +
                      shape_string(m.positions.shape()) + "; a 2D motion (frames, points, 2) is needed");
  Tensor<T> f = Tensor<T>::from_shape({m.frames(), m.points() * 2});
  std::copy(m.positions.data(), m.positions.data() + m.positions.size(), f.data());
  return f;
}

/// Localises a 2D motion with the clip's own scale, neck and nose found by name ("Neck", "Nose"), honouring its
/// missing points (confidence 0):
///   - the neck must be present in every frame (each frame is centred on its own neck); otherwise value_error naming
///     `source` and the first frame without it;
///   - the scale is the mean |neck_y - nose_y| over the frames whose nose is present; value_error naming `source`
///     when the nose is missing in every frame (a capture skeleton has no nose joint: retarget it with
///     bvh_to_freemo54(true), `freemo convert --approximate-nose`);
///   - a missing point is placed at the neck, (0, 0), and keeps its confidence 0 in the motion: what it holds is
///     never read by the dataset (normalize.hpp's fit_norm_stats with confidences, Dataset::fill) or the losses.
/// With every point present this is exactly the official localisation (PoseDataset._load_them_all). The official
/// code localises the (0, 0) that OpenPose writes for an undetected point like any other and averages the scale over
/// every frame; here such points and frames are left out instead.
template <class T>
Localized<T> localize(const Motion<T>& m, std::string_view source = "motion") {
  LocalizeOptions opt;
  opt.neck = m.skeleton.index("Neck");
  opt.nose = m.skeleton.index("Nose");
  const Tensor<T> raw = pose_frames(m);
  const std::string who(source);
  const std::size_t n = m.frames(), points = m.points();
  if (n == 0) throw shape_error(who + ": the motion has no frames to localise");
  norm_detail::Sum sum;
  std::size_t with_nose = 0;
  for (std::size_t t = 0; t < n; ++t) {
    if (!(m.conf(t, opt.neck) > T(0))) {
      std::size_t without = 0;
      for (std::size_t u = 0; u < n; ++u) without += m.conf(u, opt.neck) > T(0) ? 0 : 1;
      throw value_error(who + ": the Neck is missing in frame " + std::to_string(t) + " (" + std::to_string(without) +
                        " of " + std::to_string(n) + " frames); localisation centres every frame on its neck, so "
                        "fill or cut the frames without one");
    }
    if (!(m.conf(t, opt.nose) > T(0))) continue;
    ++with_nose;
    const T* f = raw.data() + t * 2 * points;
    sum.add(std::abs(static_cast<double>(f[2 * opt.neck + 1]) - static_cast<double>(f[2 * opt.nose + 1])));
  }
  if (with_nose == 0)
    throw value_error(who + ": the Nose is missing in every frame, and localisation divides by the neck-nose "
                      "distance (a capture skeleton has no nose joint: convert it with --approximate-nose, "
                      "motion::bvh_to_freemo54(true))");
  const double scale = sum.value() / static_cast<double>(with_nose);
  if (!(scale > 0) || !std::isfinite(scale))
    throw value_error(who + ": the clip's mean |neck_y - nose_y| is " + norm_detail::num(scale) + " over " +
                      std::to_string(with_nose) + " frames with a nose; it must be finite and positive");
  Tensor<T> placed = raw;  // a missing point at its frame's neck: (0, 0) once localised, whatever it held
  for (std::size_t t = 0; t < n; ++t)
    for (std::size_t p = 0; p < points; ++p)
      if (!(m.conf(t, p) > T(0))) {
        placed(t, 2 * p) = raw(t, 2 * opt.neck);
        placed(t, 2 * p + 1) = raw(t, 2 * opt.neck + 1);
      }
  return {localize(placed, static_cast<T>(scale), opt), static_cast<T>(scale)};
}

// ---- z-score statistics --------------------------------------------------------------------------------------------

/// How statistics are fitted: official norm_method "new" (one mean/std for x and one for y) or "old" (per dimension).
enum class NormMethod : int { global_xy = 0, per_dim = 1 };

inline const char* norm_method_name(NormMethod m) { return m == NormMethod::global_xy ? "global_xy" : "per_dim"; }

/// The value a zero standard deviation is replaced by (official: data_std[data_std == 0] = 1e-9).
inline constexpr double norm_zero_std = 1e-9;

/// Fitted z-score statistics: `mean` and `stddev` of shape (D,). A const NormStats is safe to use from several threads.
template <class T = float>
struct NormStats {
  NormMethod method = NormMethod::global_xy;
  Tensor<T> mean;
  Tensor<T> stddev;

  /// D, or 0 when the statistics are not set (mean and std not both (D,)).
  [[nodiscard]] std::size_t dims() const {
    return mean.dimension() == 1 && stddev.dimension() == 1 && mean.size() == stddev.size() ? mean.size() : 0;
  }

  /// Throws value_error unless mean and stddev are (D,) with D even, finite, and std > 0.
  void validate(std::string_view who = "NormStats") const {
    if (mean.dimension() != 1 || stddev.dimension() != 1 || mean.size() != stddev.size() || mean.size() == 0 ||
        mean.size() % 2 != 0)
      throw value_error(std::string(who) + ": mean " + shape_string(mean.shape()) + " and std " +
                        shape_string(stddev.shape()) + " must both be (D,) with the same even D");
    for (std::size_t i = 0; i < mean.size(); ++i) {
      if (!std::isfinite(mean(i)))
        throw value_error(std::string(who) + ": mean[" + std::to_string(i) + "] is not finite");
      if (!std::isfinite(stddev(i)) || !(stddev(i) > 0))
        throw value_error(std::string(who) + ": std[" + std::to_string(i) + "] = " +
                          norm_detail::num(static_cast<double>(stddev(i))) + " must be finite and positive");
    }
  }

  /// (x - mean) / std along the last axis of x (shape (..., D)).
  [[nodiscard]] Tensor<T> normalize(const Tensor<T>& x) const {
    Tensor<T> y = x;
    normalize_in_place(y);
    return y;
  }
  void normalize_in_place(Tensor<T>& x) const { apply_last(x, true); }
  /// x * std + mean along the last axis (the exact inverse of normalize up to rounding).
  [[nodiscard]] Tensor<T> denormalize(const Tensor<T>& x) const {
    Tensor<T> y = x;
    denormalize_in_place(y);
    return y;
  }
  void denormalize_in_place(Tensor<T>& x) const { apply_last(x, false); }

  /// The same along the channel axis of a channel-first tensor: axis 1 of (B, D, T) or axis 0 of (D, T).
  [[nodiscard]] Tensor<T> normalize_channels(const Tensor<T>& x) const {
    Tensor<T> y = x;
    apply_channels(y, true);
    return y;
  }
  void normalize_channels_in_place(Tensor<T>& x) const { apply_channels(x, true); }
  [[nodiscard]] Tensor<T> denormalize_channels(const Tensor<T>& x) const {
    Tensor<T> y = x;
    apply_channels(y, false);
    return y;
  }
  void denormalize_channels_in_place(Tensor<T>& x) const { apply_channels(x, false); }

  /// Named tensors for a checkpoint: "<prefix>mean", "<prefix>std" (scalar T) and "<prefix>method" (float64), kind
  /// extra; pass them as the `extra` tensors of io::save (prefix "norm_stats." by default).
  [[nodiscard]] std::vector<io::StoredTensor> to_stored_tensors(std::string_view prefix = "norm_stats.") const {
    validate("NormStats::to_stored_tensors");
    const std::string p(prefix);
    std::vector<io::StoredTensor> out;
    out.push_back(io::StoredTensor::from(p + "mean", io::TensorKind::extra, Shape{dims()},
                                         std::span<const T>(mean.data(), mean.size())));
    out.push_back(io::StoredTensor::from(p + "std", io::TensorKind::extra, Shape{dims()},
                                         std::span<const T>(stddev.data(), stddev.size())));
    out.push_back(io::StoredTensor::scalar_value(p + "method", static_cast<double>(static_cast<int>(method))));
    return out;
  }

  /// The official norm_stats.npy array: float64 (2, 1, 1, D), [0] = mean, [1] = std.
  [[nodiscard]] Tensor<double> to_official_array() const {
    validate("NormStats::to_official_array");
    Tensor<double> a = Tensor<double>::from_shape({2, 1, 1, dims()});
    for (std::size_t i = 0; i < dims(); ++i) {
      a.data()[i] = static_cast<double>(mean(i));
      a.data()[dims() + i] = static_cast<double>(stddev(i));
    }
    return a;
  }

 private:
  void check_width(std::string_view who, std::size_t width, const Tensor<T>& x) const {
    if (width != dims())
      throw shape_error(std::string("NormStats::") + std::string(who) + ": input has shape " +
                        shape_string(x.shape()) + " but the statistics have " + std::to_string(dims()) +
                        " dimensions");
  }
  void apply_last(Tensor<T>& x, bool forward) const {
    if (dims() == 0) throw value_error("NormStats: the statistics are not set (fit or load them first)");
    if (x.dimension() == 0) check_width(forward ? "normalize" : "denormalize", 0, x);
    check_width(forward ? "normalize" : "denormalize", x.shape().back(), x);
    const std::size_t d = dims(), rows = x.size() / d;
    for (std::size_t r = 0; r < rows; ++r) {
      T* v = x.data() + r * d;
      if (forward)
        for (std::size_t i = 0; i < d; ++i) v[i] = (v[i] - mean(i)) / stddev(i);
      else
        for (std::size_t i = 0; i < d; ++i) v[i] = v[i] * stddev(i) + mean(i);
    }
  }
  void apply_channels(Tensor<T>& x, bool forward) const {
    const char* who = forward ? "normalize_channels" : "denormalize_channels";
    if (x.dimension() != 2 && x.dimension() != 3)
      throw shape_error(std::string("NormStats::") + who + ": input has shape " + shape_string(x.shape()) +
                        ", expected (B, D, T) or (D, T)");
    if (dims() == 0) throw value_error("NormStats: the statistics are not set (fit or load them first)");
    const std::size_t axis = x.dimension() == 3 ? 1 : 0;
    check_width(who, x.shape()[axis], x);
    const std::size_t b = x.dimension() == 3 ? x.shape()[0] : 1, d = dims(), len = x.shape().back();
    for (std::size_t s = 0; s < b; ++s)
      for (std::size_t i = 0; i < d; ++i) {
        T* v = x.data() + (s * d + i) * len;
        const T m = mean(i), sd = stddev(i);
        if (forward)
          for (std::size_t t = 0; t < len; ++t) v[t] = (v[t] - m) / sd;
        else
          for (std::size_t t = 0; t < len; ++t) v[t] = v[t] * sd + m;
      }
  }
};

/// Fits statistics on the frames of several clips (each (N_c, D), localised), as MultiVidData._normalization_stats
/// does on the concatenation of all training frames: population mean and std (two passes, compensated sums in
/// double), std == 0 replaced by 1e-9. A dimension that is constant gets a std of exactly 0 (so 1e-9) here; numpy's
/// uncompensated mean can leave a rounding residue of about 1e-16 there instead (only the all-zero neck is constant
/// in real data, and both give 1e-9 for it).
///
/// With `confidence` (one (N_c, D) tensor per clip, each value's confidence), values whose confidence is 0 (missing
/// points) are left out of the sums; a dimension (per_dim) or axis (global_xy) with no value left gets mean 0 and
/// std 1. With every confidence positive the result is the same as without them.
template <class T>
NormStats<T> fit_norm_stats(std::span<const Tensor<T>> clips, NormMethod method = NormMethod::global_xy,
                            std::span<const Tensor<T>> confidence = {}) {
  if (clips.empty()) throw value_error("fit_norm_stats: no clips");
  if (!confidence.empty() && confidence.size() != clips.size())
    throw shape_error("fit_norm_stats: " + std::to_string(confidence.size()) + " confidence tensors for " +
                      std::to_string(clips.size()) + " clips");
  for (std::size_t c = 0; c < confidence.size(); ++c)
    if (confidence[c].shape() != clips[c].shape())
      throw shape_error("fit_norm_stats: clip " + std::to_string(c) + " has shape " +
                        shape_string(clips[c].shape()) + " but its confidence " +
                        shape_string(confidence[c].shape()));
  auto present = [&](std::size_t c, std::size_t k) {
    return confidence.empty() || confidence[c].data()[k] > T(0);
  };
  const std::size_t d = clips[0].dimension() == 2 ? clips[0].shape()[1] : 0;
  for (std::size_t c = 0; c < clips.size(); ++c) {
    norm_detail::require_frames("fit_norm_stats: clip " + std::to_string(c), clips[c]);
    if (clips[c].shape()[1] != d)
      throw shape_error("fit_norm_stats: clip " + std::to_string(c) + " has shape " +
                        shape_string(clips[c].shape()) + " but clip 0 has " + std::to_string(d) + " dimensions");
    norm_detail::require_finite("fit_norm_stats: clip " + std::to_string(c), clips[c]);
  }
  // Group g of dimension i: i itself (per_dim) or its axis i % 2 (global_xy).
  const std::size_t groups = method == NormMethod::per_dim ? d : 2;
  auto group = [&](std::size_t i) { return method == NormMethod::per_dim ? i : i % 2; };
  std::vector<norm_detail::Sum> sum(groups), sq(groups);
  std::vector<double> count(groups, 0.0);
  for (std::size_t c = 0; c < clips.size(); ++c)
    for (std::size_t k = 0; k < clips[c].size(); ++k) {
      if (!present(c, k)) continue;
      sum[group(k % d)].add(static_cast<double>(clips[c].data()[k]));
      count[group(k % d)] += 1;
    }
  std::vector<double> mean(groups);
  for (std::size_t g = 0; g < groups; ++g) mean[g] = count[g] > 0 ? sum[g].value() / count[g] : 0.0;
  for (std::size_t c = 0; c < clips.size(); ++c)
    for (std::size_t k = 0; k < clips[c].size(); ++k) {
      if (!present(c, k)) continue;
      const std::size_t g = group(k % d);
      const double e = static_cast<double>(clips[c].data()[k]) - mean[g];
      sq[g].add(e * e);
    }
  NormStats<T> s;
  s.method = method;
  s.mean = Tensor<T>::from_shape({d});
  s.stddev = Tensor<T>::from_shape({d});
  for (std::size_t i = 0; i < d; ++i) {
    const std::size_t g = group(i);
    const double sd = count[g] > 0 ? std::sqrt(sq[g].value() / count[g]) : 1.0;  // no value: the identity
    s.mean(i) = static_cast<T>(mean[g]);
    s.stddev(i) = sd == 0 ? static_cast<T>(norm_zero_std) : static_cast<T>(sd);
  }
  return s;
}

/// One clip.
template <class T>
NormStats<T> fit_norm_stats(const Tensor<T>& frames, NormMethod method = NormMethod::global_xy) {
  return fit_norm_stats(std::span<const Tensor<T>>(&frames, 1), method);
}

namespace norm_detail {
/// global_xy when every x mean/std is the same and every y mean/std is the same, else per_dim.
template <class T>
NormMethod infer_norm_method(const Tensor<T>& mean, const Tensor<T>& stddev) {
  for (std::size_t i = 2; i < mean.size(); ++i)
    if (mean(i) != mean(i % 2) || stddev(i) != stddev(i % 2)) return NormMethod::per_dim;
  return NormMethod::global_xy;
}
}  // namespace norm_detail

/// Statistics from the official norm_stats array: shape (2, 1, 1, D), (2, 1, D) or (2, D); [0] = mean, [1] = std.
/// The method is not stored there: it is global_xy when all x (and all y) entries agree, else per_dim.
/// `source` names the array in messages. Throws format_error for a wrong shape or values (zero, negative or
/// non-finite std, non-finite mean).
template <class T = float>
NormStats<T> norm_stats_from_official_array(const Tensor<double>& a, std::string_view source = "norm_stats") {
  const auto& sh = a.shape();
  const bool ok = (a.dimension() == 2 && sh[0] == 2) || (a.dimension() == 3 && sh[0] == 2 && sh[1] == 1) ||
                  (a.dimension() == 4 && sh[0] == 2 && sh[1] == 1 && sh[2] == 1);
  if (!ok || sh.back() == 0 || sh.back() % 2 != 0)
    throw format_error(std::string(source) + ": norm_stats array has shape " + shape_string(sh) +
                       ", expected (2, 1, 1, D), (2, 1, D) or (2, D) with D even (mean, std)");
  const std::size_t d = sh.back();
  NormStats<T> s;
  s.mean = Tensor<T>::from_shape({d});
  s.stddev = Tensor<T>::from_shape({d});
  for (std::size_t i = 0; i < d; ++i) {
    s.mean(i) = static_cast<T>(a.data()[i]);
    s.stddev(i) = static_cast<T>(a.data()[d + i]);
  }
  try {
    s.validate("norm_stats");
  } catch (const value_error& e) {
    throw format_error(std::string(source) + ": " + e.what());
  }
  s.method = norm_detail::infer_norm_method(s.mean, s.stddev);
  return s;
}

/// Reads an official norm_stats.npy (see norm_stats_from_official_array).
template <class T = float>
NormStats<T> load_norm_stats_npy(const std::filesystem::path& path) {
  return norm_stats_from_official_array<T>(io::load_npy<double>(path), path.string());
}

/// Writes the official layout, float64 (2, 1, 1, D), atomically.
template <class T>
void save_norm_stats_npy(const std::filesystem::path& path, const NormStats<T>& stats) {
  io::save_npy(path, stats.to_official_array());
}

/// Statistics from named tensors (a checkpoint's `extra` tensors; float32 or float64 storage is converted to T).
/// "<prefix>method" is optional (inferred as for the .npy file when absent). Throws format_error naming `source`
/// when a tensor is missing, has the wrong shape, or holds invalid values.
template <class T = float>
NormStats<T> norm_stats_from_stored_tensors(std::span<const io::StoredTensor> tensors,
                                            std::string_view prefix = "norm_stats.",
                                            std::string_view source = "checkpoint") {
  auto find = [&](const std::string& name) -> const io::StoredTensor* {
    for (const auto& t : tensors)
      if (t.name == name) return &t;
    return nullptr;
  };
  const std::string p(prefix), src(source);
  auto values = [&](const std::string& name) -> std::vector<double> {
    const io::StoredTensor* t = find(name);
    if (!t) throw format_error(src + ": no tensor '" + name + "' (normalisation statistics)");
    if (t->shape.size() != 1 || t->shape[0] == 0)
      throw format_error(src + ": tensor '" + name + "' has shape " + shape_string(t->shape) + ", expected (D,)");
    if (t->scalar == io::ScalarType::float64) return t->values<double>();
    const auto f = t->values<float>();
    return std::vector<double>(f.begin(), f.end());
  };
  const auto m = values(p + "mean"), sd = values(p + "std");
  if (m.size() != sd.size())
    throw format_error(src + ": '" + p + "mean' has " + std::to_string(m.size()) + " values but '" + p + "std' has " +
                       std::to_string(sd.size()));
  Tensor<double> a = Tensor<double>::from_shape({2, m.size()});
  std::copy(m.begin(), m.end(), a.data());
  std::copy(sd.begin(), sd.end(), a.data() + m.size());
  NormStats<T> s = norm_stats_from_official_array<T>(a, src);
  if (const io::StoredTensor* t = find(p + "method")) {
    if (t->size() != 1) throw format_error(src + ": tensor '" + p + "method' must hold one value");
    const double v = t->scalar == io::ScalarType::float64 ? t->values<double>()[0] : t->values<float>()[0];
    if (v != 0 && v != 1)
      throw format_error(src + ": tensor '" + p + "method' is " + norm_detail::num(v) + ", expected 0 or 1");
    s.method = v == 0 ? NormMethod::global_xy : NormMethod::per_dim;
  }
  return s;
}

/// Statistics from a loaded checkpoint (freemo::io::load_checkpoint).
template <class T = float>
NormStats<T> norm_stats_from_checkpoint(const io::Checkpoint& ckpt, std::string_view prefix = "norm_stats.",
                                        std::string_view source = "checkpoint") {
  return norm_stats_from_stored_tensors<T>(std::span<const io::StoredTensor>(ckpt.tensors), prefix, source);
}

}  // namespace freemo::motion
