// Motions in NumPy .npy arrays (the official sample_initial_pose/<speaker>_initial.npy files and our own exports).
//
// Accepted shapes, for a skeleton of P points (dims D is taken from the array: the last axis is P·D or D):
//   (F, P·D)        one motion, each frame interleaved x0, y0, x1, y1, ... (FreeMo's 108 = 54 x 2)
//   (F, P, D)       one motion
//   (W, F, P·D)     W windows of F frames (the official initial-pose files: (64, 25, 108))
//   (W, F, P, D)    W windows
// A rank-3 array is (F, P, D) when its last two axes are exactly P and D in {2, 3}, windows otherwise. .npy holds
// no frame rate and no confidences: the caller gives the rate (FreeMo: 25 fps); confidences are 1, except that a
// point with a NaN or infinite coordinate is read as missing (confidence 0, position 0).
// Writing: one motion as float32 (F, P, D); several motions (of equal frame counts) as (W, F, P, D). A missing point
// (confidence 0) is written as NaN in every coordinate, so it reads back missing; the confidence of a present point
// is not stored (it reads back as 1): keep detector scores in CSV or OpenPose JSON.
#pragma once

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <string>

#include "freemo/core/error.hpp"
#include "freemo/core/tensor.hpp"
#include "freemo/io/npy.hpp"
#include "freemo/motion/motion.hpp"

namespace freemo::motion {

/// Splits an array of one of the shapes above into motions of `skeleton` (its dims replaced by the array's).
template <class T = float>
MotionSet<T> motions_from_array(const Tensor<T>& a, Skeleton skeleton, double fps = 25.0,
                                const std::string& source = "array") {
  const std::size_t P = skeleton.size();
  const auto& sh = a.shape();
  auto bad = [&]() -> MotionSet<T> {
    throw shape_error(source + ": shape " + shape_string(sh) + " does not hold motions of the " + std::to_string(P) +
                      "-point skeleton '" + skeleton.name + "' (expected (frames, " + std::to_string(P) +
                      "*dims), (frames, " + std::to_string(P) + ", dims), (windows, frames, " + std::to_string(P) +
                      "*dims) or (windows, frames, " + std::to_string(P) + ", dims), dims 2 or 3)");
  };
  if (P == 0) return bad();
  std::size_t windows = 1, frames = 0, dims = 0;
  auto flat_dims = [&](std::size_t last) { return last % P == 0 ? last / P : 0; };
  if (a.dimension() == 2) {
    frames = sh[0];
    dims = flat_dims(sh[1]);
  } else if (a.dimension() == 3 && sh[1] == P && (sh[2] == 2 || sh[2] == 3)) {
    frames = sh[0];
    dims = sh[2];
  } else if (a.dimension() == 3) {
    windows = sh[0];
    frames = sh[1];
    dims = flat_dims(sh[2]);
  } else if (a.dimension() == 4 && sh[2] == P) {
    windows = sh[0];
    frames = sh[1];
    dims = sh[3];
  }
  if (dims != 2 && dims != 3) return bad();
  skeleton.dims = dims;
  MotionSet<T> out;
  for (std::size_t w = 0; w < windows; ++w) {
    Motion<T> m = Motion<T>::zeros(skeleton, frames, fps);
    const T* src = a.data() + w * frames * P * dims;
    std::copy(src, src + frames * P * dims, m.positions.data());
    for (std::size_t k = 0; k < m.positions.size(); ++k)
      if (!std::isfinite(static_cast<double>(m.positions.data()[k]))) {  // NaN/inf marks a missing point
        m.positions.data()[k] = T(0);
        m.confidence.data()[k / dims] = T(0);
      }
    out.push_back(std::move(m));
  }
  return out;
}

/// Reads a .npy file of motions (see the top of this header).
template <class T = float>
MotionSet<T> load_npy_motions(const std::filesystem::path& path, const Skeleton& skeleton, double fps = 25.0) {
  return motions_from_array<T>(io::load_npy<T>(path), skeleton, fps, path.string());
}

/// The array of motions: (F, P, D) for one, (W, F, P, D) for several of the same frame count and skeleton; the
/// coordinates of a missing point (confidence 0) are NaN.
template <class T>
Tensor<T> motions_to_array(const MotionSet<T>& set) {
  if (set.empty()) throw value_error("npy export: no motions");
  for (const auto& m : set) {
    m.validate();
    if (m.frames() != set[0].frames() || !same_layout(m.skeleton, set[0].skeleton))
      throw value_error("npy export: the motions differ in frame count or skeleton; one .npy holds equal windows");
  }
  const std::size_t F = set[0].frames(), P = set[0].points(), D = set[0].dims();
  Tensor<T> a = set.size() == 1 ? Tensor<T>::from_shape({F, P, D}) : Tensor<T>::from_shape({set.size(), F, P, D});
  for (std::size_t w = 0; w < set.size(); ++w) {
    const Motion<T>& m = set[w];
    T* out = a.data() + w * F * P * D;
    for (std::size_t k = 0; k < F * P * D; ++k)
      out[k] = m.confidence.data()[k / D] > T(0) ? m.positions.data()[k] : std::numeric_limits<T>::quiet_NaN();
  }
  return a;
}

/// Writes motions as a float32 .npy file, atomically.
template <class T>
void save_npy_motions(const std::filesystem::path& path, const MotionSet<T>& set) {
  const Tensor<T> a = motions_to_array(set);
  Tensor<float> f = Tensor<float>::from_shape(shape_of(a));
  for (std::size_t k = 0; k < a.size(); ++k) f.data()[k] = static_cast<float>(a.data()[k]);
  io::save_npy(path, f);
}

}  // namespace freemo::motion
