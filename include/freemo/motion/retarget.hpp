// Mapping the joints of a capture skeleton (a BVH hierarchy) onto another layout, above all FreeMo's 54 points, so
// real 3D capture can train and test the 2D model (retarget, then project_2d of freemo/motion/project.hpp).
//
// A map gives each target point a weighted sum of source joints (usually one joint with weight 1); a point whose
// joints are not all in the source skeleton, or that has none, is missing: confidence 0, position 0. The output's
// confidence is the smallest confidence of the joints used. Source names match exactly or after removing a
// namespace prefix up to the last ':' ("mixamorig:LeftArm" matches "LeftArm").
//
// bvh_to_freemo54() uses the joint names of the ZEGGS / Mixamo convention (ZEGGS: docs/data.md):
//   Neck      <- Neck                 (the base of the neck; OpenPose's neck is the mid-shoulder point, a few cm lower)
//   RShoulder <- RightArm,  RElbow <- RightForeArm,  RWrist <- RightHand      (left side: Left*)
//   hands: wrist <- <Side>Hand, thumb 1-4 <- <Side>HandThumb1-4, index 1-4 <- <Side>HandIndex1-4, likewise Middle,
//          Ring, Pinky (joint 1 is the knuckle / thumb base, joint 4 the fingertip, as OpenPose's hand points)
//   Nose, REye, LEye, REar, LEar: no joint -> missing (confidence 0).
// With approximate_nose, the Nose is placed at 0.6 · Head + 0.4 · HeadEnd (on the head's axis, about 5 cm above the
// ZEGGS Head joint; an approximation, not a measured nose) so that FreeMo's neck-nose scale can be computed.
#pragma once

#include <algorithm>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "freemo/core/error.hpp"
#include "freemo/motion/motion.hpp"
#include "freemo/motion/skeleton.hpp"

namespace freemo::motion {

struct RetargetMap {
  Skeleton target;  ///< its dims is replaced by the source's
  /// For each target point: (source joint name, weight) pairs; empty = no joint, always missing.
  std::vector<std::vector<std::pair<std::string, double>>> sources;
};

namespace detail {
inline std::string_view strip_namespace(std::string_view n) {
  const auto c = n.rfind(':');
  return c == std::string_view::npos ? n : n.substr(c + 1);
}
inline std::optional<std::size_t> find_joint(const Skeleton& s, std::string_view name) {
  if (auto i = s.find(name)) return i;
  for (std::size_t i = 0; i < s.size(); ++i)
    if (strip_namespace(s.joints[i]) == name) return i;
  return std::nullopt;
}
}  // namespace detail

/// The ZEGGS / Mixamo-named BVH skeleton onto freemo54 (see the top of this header).
inline RetargetMap bvh_to_freemo54(bool approximate_nose = false) {
  RetargetMap map;
  map.target = freemo54();
  map.sources.resize(freemo54_index::count);
  auto one = [&](std::size_t i, std::string j) { map.sources[i] = {{std::move(j), 1.0}}; };
  if (approximate_nose) map.sources[freemo54_index::nose] = {{"Head", 0.6}, {"HeadEnd", 0.4}};
  one(freemo54_index::neck, "Neck");
  one(freemo54_index::r_shoulder, "RightArm");
  one(freemo54_index::r_elbow, "RightForeArm");
  one(freemo54_index::r_wrist, "RightHand");
  one(freemo54_index::l_shoulder, "LeftArm");
  one(freemo54_index::l_elbow, "LeftForeArm");
  one(freemo54_index::l_wrist, "LeftHand");
  for (auto [side, first] : {std::pair<std::string, std::size_t>{"Left", freemo54_index::left_hand},
                             std::pair<std::string, std::size_t>{"Right", freemo54_index::right_hand}}) {
    one(first, side + "Hand");
    std::size_t k = first + 1;
    for (const char* finger : {"Thumb", "Index", "Middle", "Ring", "Pinky"})
      for (int n = 1; n <= 4; ++n) one(k++, side + "Hand" + finger + std::to_string(n));
  }
  return map;
}

/// The target points of `map` that `source` cannot fill (no joint, or a joint it lacks), by name.
inline std::vector<std::string> missing_points(const RetargetMap& map, const Skeleton& source) {
  std::vector<std::string> out;
  for (std::size_t i = 0; i < map.sources.size(); ++i) {
    bool ok = !map.sources[i].empty();
    for (const auto& [name, w] : map.sources[i]) ok = ok && detail::find_joint(source, name).has_value();
    if (!ok) out.push_back(map.target.joints[i]);
  }
  return out;
}

/// `m` on the target layout of `map` (see the top of this header).
template <class T>
Motion<T> retarget(const Motion<T>& m, const RetargetMap& map) {
  m.validate();
  if (map.sources.size() != map.target.size())
    throw value_error("retarget: the map has " + std::to_string(map.sources.size()) + " entries for " +
                      std::to_string(map.target.size()) + " target points");
  Skeleton target = map.target;
  target.dims = m.dims();
  Motion<T> out = Motion<T>::zeros(target, m.frames(), m.fps);
  for (std::size_t i = 0; i < map.sources.size(); ++i) {
    std::vector<std::pair<std::size_t, double>> src;
    for (const auto& [name, w] : map.sources[i])
      if (auto j = detail::find_joint(m.skeleton, name)) src.emplace_back(*j, w);
    const bool ok = !map.sources[i].empty() && src.size() == map.sources[i].size();
    for (std::size_t f = 0; f < m.frames(); ++f) {
      if (!ok) {
        out.conf(f, i) = T(0);
        continue;
      }
      T c = T(1);
      for (std::size_t a = 0; a < m.dims(); ++a) {
        double v = 0;
        for (const auto& [j, w] : src) v += w * static_cast<double>(m.at(f, j, a));
        out.at(f, i, a) = static_cast<T>(v);
      }
      for (const auto& [j, w] : src) c = std::min(c, m.conf(f, j));
      out.conf(f, i) = c;
    }
  }
  return out;
}

}  // namespace freemo::motion
