// A motion: frames x points x dims positions (row-major), a frame rate, per-point confidences and the skeleton.
//
// Confidence follows OpenPose: a detector's score in [0, 1]; 1 when the source has none (.npy, BVH); 0 means the
// point is missing in that frame (no person detected, a point a layout cannot fill). The positions of a missing point
// are kept as read (usually 0) and mean nothing. Frame k is at time k / fps seconds.
#pragma once

#include <cmath>
#include <cstddef>
#include <sstream>
#include <string>
#include <vector>

#include "freemo/core/error.hpp"
#include "freemo/core/tensor.hpp"
#include "freemo/motion/skeleton.hpp"

namespace freemo::motion {

/// The frame rates a motion may have: 0.01 to 1000 frames per second (the command line's range too). Anything else (a
/// BVH "Frame Time: 1e300", an input rate of 1e-300) is a broken file or a typo, and would make resampling or
/// rendering use absurd sizes.
inline constexpr double min_motion_fps = 0.01, max_motion_fps = 1000.0;

/// value_error naming `what` unless fps lies in [min_motion_fps, max_motion_fps].
inline void check_motion_fps(double fps, const std::string& what) {
  if (!(fps >= min_motion_fps && fps <= max_motion_fps)) {
    std::ostringstream s;
    s << what << ": the frame rate " << fps << " fps is outside [" << min_motion_fps << ", " << max_motion_fps
      << "] frames per second";
    throw value_error(s.str());
  }
}

template <class T = float>
struct Motion {
  Skeleton skeleton;
  double fps = 25.0;
  Tensor<T> positions;   ///< (frames, points, dims)
  Tensor<T> confidence;  ///< (frames, points)

  /// `frames` frames of zeros with confidence 1.
  static Motion zeros(Skeleton s, std::size_t frames, double fps = 25.0) {
    Motion m;
    m.positions = Tensor<T>::from_shape({frames, s.size(), s.dims});
    m.positions.fill(T(0));
    m.confidence = Tensor<T>::from_shape({frames, s.size()});
    m.confidence.fill(T(1));
    m.skeleton = std::move(s);
    m.fps = fps;
    return m;
  }

  std::size_t frames() const { return positions.dimension() == 3 ? positions.shape()[0] : 0; }
  std::size_t points() const { return skeleton.size(); }
  std::size_t dims() const { return skeleton.dims; }
  double duration() const { return frames() > 0 ? static_cast<double>(frames() - 1) / fps : 0.0; }

  T& at(std::size_t frame, std::size_t point, std::size_t axis) {
    return positions.data()[(frame * points() + point) * dims() + axis];
  }
  T at(std::size_t frame, std::size_t point, std::size_t axis) const {
    return positions.data()[(frame * points() + point) * dims() + axis];
  }
  T& conf(std::size_t frame, std::size_t point) { return confidence.data()[frame * points() + point]; }
  T conf(std::size_t frame, std::size_t point) const { return confidence.data()[frame * points() + point]; }

  /// Throws freemo::shape_error / value_error unless shapes agree with the skeleton, fps lies in [min_motion_fps,
  /// max_motion_fps], confidences lie in [0, 1] and every present point (confidence > 0) has a finite position.
  void validate() const {
    skeleton.validate();
    check_motion_fps(fps, "motion");
    require_shape("motion", "positions", positions, {0, skeleton.size(), skeleton.dims});
    require_shape("motion", "confidence", confidence, {positions.shape()[0], skeleton.size()});
    const std::size_t D = skeleton.dims;
    for (std::size_t k = 0; k < confidence.size(); ++k) {
      const T c = confidence.data()[k];
      if (!(c >= T(0) && c <= T(1)))
        throw value_error("motion: confidence " + std::to_string(static_cast<double>(c)) + " of frame " +
                          std::to_string(k / skeleton.size()) + ", point '" + skeleton.joints[k % skeleton.size()] +
                          "' is outside [0, 1]");
      // A present point needs a finite position; a missing one (confidence 0) may hold anything (NaN in .npy files).
      if (c > T(0))
        for (std::size_t a = 0; a < D; ++a)
          if (!std::isfinite(static_cast<double>(positions.data()[k * D + a])))
            throw value_error("motion: frame " + std::to_string(k / skeleton.size()) + ", point '" +
                              skeleton.joints[k % skeleton.size()] + "' has a non-finite position (" +
                              std::to_string(static_cast<double>(positions.data()[k * D + a])) +
                              ") but confidence " + std::to_string(static_cast<double>(c)) +
                              " (give it confidence 0 to mark it missing)");
    }
  }

  /// The same motion with only the points `keep` (indices, in that order).
  Motion select(const std::vector<std::size_t>& keep) const {
    Motion m = zeros(skeleton.subset(keep), frames(), fps);
    for (std::size_t f = 0; f < frames(); ++f)
      for (std::size_t k = 0; k < keep.size(); ++k) {
        for (std::size_t a = 0; a < dims(); ++a) m.at(f, k, a) = at(f, keep[k], a);
        m.conf(f, k) = conf(f, keep[k]);
      }
    return m;
  }
};

/// Several motions: the windows of a .npy file or the samples of an official JSON file.
template <class T = float>
using MotionSet = std::vector<Motion<T>>;

}  // namespace freemo::motion
