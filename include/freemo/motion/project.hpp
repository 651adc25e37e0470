// Orthographic projection of 3D joints to a 2D view, so 3D capture (BVH) can feed the 2D FreeMo model.
//
// The default is the frontal view of a Y-up capture whose actor faces +Z (the BVH convention, ZEGGS included), with
// the image axes of OpenPose (x to the right, y down):
//     image x = X,   image y = -Y      (Z, the depth, is dropped)
// so the actor's right side (-X) is on the image's left, as for a person facing the camera in a video. Units stay
// the file's (ZEGGS: centimetres); FreeMo's localisation (neck-centred, neck-nose scaled) removes them anyway.
// Other conventions pick the axes and signs (e.g. a Z-up file: x_axis 0, y_axis 2).
#pragma once

#include "freemo/core/error.hpp"
#include "freemo/motion/motion.hpp"

namespace freemo::motion {

struct Projection {
  int x_axis = 0;  ///< 3D axis giving image x (0 = X, 1 = Y, 2 = Z)
  double x_sign = 1.0;
  int y_axis = 1;        ///< 3D axis giving image y
  double y_sign = -1.0;  ///< -1: image y points down while the 3D up axis points up
};

/// The 2D motion seen through `proj`; confidences, fps and the skeleton's tree are kept (dims becomes 2).
template <class T>
Motion<T> project_2d(const Motion<T>& m, const Projection& proj = {}) {
  m.validate();
  if (m.dims() != 3) throw value_error("project_2d: the motion is " + std::to_string(m.dims()) + "D, not 3D");
  if (proj.x_axis < 0 || proj.x_axis > 2 || proj.y_axis < 0 || proj.y_axis > 2 || proj.x_axis == proj.y_axis)
    throw value_error("project_2d: the axes must be two different ones of 0, 1, 2");
  Skeleton s = m.skeleton;
  s.dims = 2;
  Motion<T> out = Motion<T>::zeros(s, m.frames(), m.fps);
  out.confidence = m.confidence;
  for (std::size_t f = 0; f < m.frames(); ++f)
    for (std::size_t p = 0; p < m.points(); ++p) {
      out.at(f, p, 0) =
          static_cast<T>(proj.x_sign * static_cast<double>(m.at(f, p, static_cast<std::size_t>(proj.x_axis))));
      out.at(f, p, 1) =
          static_cast<T>(proj.y_sign * static_cast<double>(m.at(f, p, static_cast<std::size_t>(proj.y_axis))));
    }
  return out;
}

}  // namespace freemo::motion
