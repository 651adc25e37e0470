// Changing a motion's frame rate (e.g. 30 fps capture -> FreeMo's 25 fps) by linear interpolation in time.
//
// Time alignment: input frame k is at t = k / fps_in, output frame j at t = j / fps_out; both start at t = 0. The
// output has every frame whose time lies within the input's span: floor((F - 1) · fps_out / fps_in) + 1 frames
// (a 1e-9 tolerance absorbs rounding, so 1500 frames at 30 fps give 1250 at 25 fps). Output frame j interpolates the
// input frames i = floor(s) and i + 1 around s = j · fps_in / fps_out with weights 1 - (s - i) and s - i.
// Confidence: interpolated the same way, except that a point is missing (0) in the output when an input frame with a
// non-zero weight has it missing, so no point is invented from a missing one.
#pragma once

#include <cmath>
#include <cstddef>

#include "freemo/core/error.hpp"
#include "freemo/motion/motion.hpp"

namespace freemo::motion {

/// Number of output frames resample() gives for `frames` input frames.
inline std::size_t resampled_frames(std::size_t frames, double fps_in, double fps_out) {
  if (frames == 0) return 0;
  return static_cast<std::size_t>(std::floor(static_cast<double>(frames - 1) * fps_out / fps_in + 1e-9)) + 1;
}

/// `m` at `fps_out` frames per second (see the top of this header).
template <class T>
Motion<T> resample(const Motion<T>& m, double fps_out) {
  m.validate();
  check_motion_fps(fps_out, "resample: the target");
  const std::size_t F = m.frames(), n = resampled_frames(F, m.fps, fps_out), P = m.points(), D = m.dims();
  // Bounded output: at most 2^28 values (1 GiB of float), e.g. 900 hours of 54 2-D points at 25 fps.
  if (static_cast<double>(n) * static_cast<double>(P * (D + 1)) > static_cast<double>(std::size_t{1} << 28))
    throw value_error("resample: " + std::to_string(F) + " frames at " + std::to_string(m.fps) + " fps become " +
                      std::to_string(n) + " frames at " + std::to_string(fps_out) +
                      " fps, over the limit of 2^28 values of a motion");
  Motion<T> out = Motion<T>::zeros(m.skeleton, n, fps_out);
  for (std::size_t j = 0; j < n; ++j) {
    const double s = static_cast<double>(j) * m.fps / fps_out;
    std::size_t i = static_cast<std::size_t>(std::floor(s + 1e-9));
    if (i >= F - 1) i = F - 1;
    double w = s - static_cast<double>(i);
    if (w < 1e-9 || i == F - 1) w = 0;  // on an input frame (or the last one)
    const std::size_t i1 = w > 0 ? i + 1 : i;
    for (std::size_t p = 0; p < P; ++p) {
      for (std::size_t a = 0; a < D; ++a)
        out.at(j, p, a) =
            static_cast<T>((1 - w) * static_cast<double>(m.at(i, p, a)) + w * static_cast<double>(m.at(i1, p, a)));
      const double c0 = static_cast<double>(m.conf(i, p)), c1 = static_cast<double>(m.conf(i1, p));
      out.conf(j, p) = (c0 == 0 || (w > 0 && c1 == 0)) ? T(0) : static_cast<T>((1 - w) * c0 + w * c1);
    }
  }
  return out;
}

}  // namespace freemo::motion
