// Seam smoothing of generated motion, as the official code does before drawing
// (TheTempAccount/Co-Speech-Motion-Generation b721f97, src/visualise/draw_utils.py `smooth`). FreeMo concatenates
// its 1 s chunks without overlap or blending, so the first frame of a chunk can jump away from the last frame of the
// one before. The official rule: for every frame t in [10, frames - 3) whose
// offset t mod 25 is one of {22, 23, 24, 0, 1, 2, 3} (the three frames before a seam and the four from it on),
// frame t := the mean of frames t-3 .. t+3, in increasing t and in place, so the frames before t in the window are
// the already-smoothed ones (the official loop assigns into the array it reads from).
//
// Generalised by SeamSmoothingOptions: chunk (25), radius (3: the window is t-radius .. t+radius and the offsets
// are chunk-radius .. chunk-1 and 0 .. radius) and begin (10). A motion with constant velocity is left unchanged
// (the mean of a straight line around t is its value at t). The means are taken in double precision. A missing value
// (NaN, as generation writes the points a model never saw) stays missing and makes the frames averaged over it
// missing.
//
// Generation itself (generate.hpp) stays the official concatenation; this is a post-process for what is shown or
// measured, offline (it needs `radius` frames past a seam).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <string>
#include <vector>

#include "freemo/core/error.hpp"
#include "freemo/core/tensor.hpp"

namespace freemo::model {

struct SeamSmoothingOptions {
  std::size_t chunk = 25;  ///< frames per generated chunk (T)
  std::size_t radius = 3;  ///< half-width of the moving mean; also how far from a seam frames are smoothed
  std::size_t begin = 10;  ///< the first frame that may be smoothed (official 10)

  void validate() const {
    if (chunk < 2) throw value_error("SeamSmoothingOptions: chunk must be at least 2 frames");
    if (radius == 0 || 2 * radius >= chunk)
      throw value_error("SeamSmoothingOptions: radius must be >= 1 and below half the chunk (" +
                        std::to_string(chunk) + " frames), got " + std::to_string(radius));
    if (begin < radius) throw value_error("SeamSmoothingOptions: begin must be >= radius");
  }
  /// Whether frame t is one of the smoothed offsets (before the range check on t).
  [[nodiscard]] bool near_seam(std::size_t t) const {
    const std::size_t o = t % chunk;
    return o <= radius || o >= chunk - radius;
  }
};

/// Smooths the seams of `motion` (frames, D) or (samples, frames, D) in place; see the top of this file.
template <class T>
void smooth_seams(Tensor<T>& motion, const SeamSmoothingOptions& opt = {}) {
  opt.validate();
  if (motion.dimension() != 2 && motion.dimension() != 3)
    throw shape_error("smooth_seams: motion has shape " + shape_string(motion.shape()) +
                      "; expected (frames, D) or (samples, frames, D)");
  for (auto v : motion)  // NaN marks a missing point (generate.hpp: absent points) and stays NaN
    if (std::isinf(static_cast<double>(v))) throw value_error("smooth_seams: the motion holds an infinity");
  const bool batched = motion.dimension() == 3;
  const std::size_t S = batched ? motion.shape()[0] : 1, F = motion.shape()[batched ? 1 : 0],
                    D = motion.shape()[batched ? 2 : 1];
  std::vector<double> mean(D);
  const double n = static_cast<double>(2 * opt.radius + 1);
  for (std::size_t s = 0; s < S; ++s) {
    T* x = motion.data() + s * F * D;
    for (std::size_t t = opt.begin; t + opt.radius < F; ++t) {
      if (!opt.near_seam(t)) continue;
      std::fill(mean.begin(), mean.end(), 0.0);
      for (std::size_t u = t - opt.radius; u <= t + opt.radius; ++u)
        for (std::size_t d = 0; d < D; ++d) mean[d] += static_cast<double>(x[u * D + d]);
      for (std::size_t d = 0; d < D; ++d) x[t * D + d] = static_cast<T>(mean[d] / n);
    }
  }
}

/// A smoothed copy.
template <class T>
Tensor<T> smoothed_seams(Tensor<T> motion, const SeamSmoothingOptions& opt = {}) {
  smooth_seams(motion, opt);
  return motion;
}

}  // namespace freemo::model
