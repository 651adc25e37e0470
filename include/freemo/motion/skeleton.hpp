// Skeletons: the names of a motion's points, their tree (parents) and their dimension (2 or 3).
//
// A skeleton says what each point of a motion is; its bones (parent -> child pairs) are what a drawing connects.
// Presets:
//   - freemo54(): FreeMo's 54-point upper body + hands (official code TheTempAccount/Co-Speech-Motion-Generation
//     b721f97, src/data_utils/dataloader_torch.py L77-115, `upper_body_points` and the hands): 0 Nose, 1 Neck,
//     2 RShoulder, 3 RElbow, 4 RWrist, 5 LShoulder, 6 LElbow, 7 LWrist, 8 REye, 9 LEye, 10 REar, 11 LEar, 12-32 the
//     left hand, 33-53 the right hand (OpenPose hand order: wrist, thumb 1-4, index 1-4, middle 1-4, ring 1-4,
//     pinky 1-4). Bones: the body chain of OpenPose's
//     BODY_25 rendering pairs restricted to those points (neck-nose, neck-shoulders-elbows-wrists, nose-eyes-ears)
//     plus the 20 bones of each OpenPose hand; the hand wrists are roots of their own trees (the official layout keeps
//     body wrist and hand wrist as separate points).
//   - body25_hands(): OpenPose BODY_25 (25 points, POSE_BODY_25_PAIRS_RENDER of OpenPose's poseParameters.hpp) followed
//     by the left and the right hand (21 + 21): 67 points.
//   - a BVH hierarchy (freemo/motion/bvh.hpp builds one from the file).
#pragma once

#include <cstddef>
#include <optional>
#include <string>
#include <string_view>
#include <unordered_set>
#include <utility>
#include <vector>

#include "freemo/core/error.hpp"

namespace freemo::motion {

/// Names, tree and dimension of a motion's points. parents[i] is the index of point i's parent, or -1 for a root.
struct Skeleton {
  std::string name;                 ///< "freemo54", "body25_hands", or the BVH file's stem
  std::size_t dims = 2;             ///< coordinates per point: 2 or 3
  std::vector<std::string> joints;  ///< one name per point, unique
  std::vector<int> parents;         ///< same length as joints; -1 = root

  std::size_t size() const { return joints.size(); }

  /// Index of the point called `joint_name`, if there is one.
  std::optional<std::size_t> find(std::string_view joint_name) const {
    for (std::size_t i = 0; i < joints.size(); ++i)
      if (joints[i] == joint_name) return i;
    return std::nullopt;
  }

  /// Index of the point called `joint_name`; freemo::value_error naming the skeleton when it has none.
  std::size_t index(std::string_view joint_name) const {
    if (auto i = find(joint_name)) return *i;
    throw value_error("skeleton '" + name + "' has no joint named '" + std::string(joint_name) + "'");
  }

  /// The bones (parent, child) for drawing, in child order.
  std::vector<std::pair<std::size_t, std::size_t>> bones() const {
    std::vector<std::pair<std::size_t, std::size_t>> b;
    for (std::size_t i = 0; i < parents.size(); ++i)
      if (parents[i] >= 0) b.emplace_back(static_cast<std::size_t>(parents[i]), i);
    return b;
  }

  /// Throws freemo::value_error unless dims is 2 or 3, names are non-empty and unique, and parents form a forest.
  void validate() const {
    const std::string who = "skeleton '" + name + "': ";
    if (dims != 2 && dims != 3) throw value_error(who + "dims must be 2 or 3, not " + std::to_string(dims));
    if (parents.size() != joints.size())
      throw value_error(who + std::to_string(joints.size()) + " joint names but " + std::to_string(parents.size()) +
                        " parents");
    std::unordered_set<std::string_view> seen;  // linear in the number of joints, however many there are
    seen.reserve(joints.size());
    for (std::size_t i = 0; i < joints.size(); ++i) {
      if (joints[i].empty()) throw value_error(who + "joint " + std::to_string(i) + " has an empty name");
      if (!seen.insert(joints[i]).second) throw value_error(who + "joint name '" + joints[i] + "' is used twice");
      const int p = parents[i];
      if (p < -1 || p >= static_cast<int>(joints.size()) || p == static_cast<int>(i))
        throw value_error(who + "joint '" + joints[i] + "' has parent index " + std::to_string(p));
    }
    // No cycles: walking up from any point reaches a root. Each joint is walked once (0 not yet, 1 on the current
    // walk, 2 known to reach a root), so a deep chain costs linear time too.
    std::vector<unsigned char> state(joints.size(), 0);
    std::vector<std::size_t> walk;
    for (std::size_t i = 0; i < joints.size(); ++i) {
      walk.clear();
      std::size_t j = i;
      while (state[j] == 0) {
        state[j] = 1;
        walk.push_back(j);
        if (parents[j] < 0) break;
        j = static_cast<std::size_t>(parents[j]);
        if (state[j] == 1) throw value_error(who + "the parents of joint '" + joints[i] + "' form a cycle");
      }
      for (std::size_t k : walk) state[k] = 2;
    }
  }

  /// The skeleton of the points `keep` (indices, in that order); each one's parent becomes its nearest kept ancestor.
  Skeleton subset(const std::vector<std::size_t>& keep) const {
    Skeleton s;
    s.name = name;
    s.dims = dims;
    std::vector<int> new_index(joints.size(), -1);
    for (std::size_t k = 0; k < keep.size(); ++k) {
      if (keep[k] >= joints.size())
        throw value_error("skeleton '" + name + "': subset index " + std::to_string(keep[k]) + " out of range");
      if (new_index[keep[k]] >= 0)
        throw value_error("skeleton '" + name + "': joint '" + joints[keep[k]] + "' selected twice");
      new_index[keep[k]] = static_cast<int>(k);
    }
    for (std::size_t k = 0; k < keep.size(); ++k) {
      s.joints.push_back(joints[keep[k]]);
      int p = parents[keep[k]];
      while (p >= 0 && new_index[static_cast<std::size_t>(p)] < 0) p = parents[static_cast<std::size_t>(p)];
      s.parents.push_back(p >= 0 ? new_index[static_cast<std::size_t>(p)] : -1);
    }
    return s;
  }

  /// The indices of the points called `names`, in that order (freemo::value_error for an unknown name).
  std::vector<std::size_t> indices(const std::vector<std::string>& names) const {
    std::vector<std::size_t> out;
    out.reserve(names.size());
    for (const auto& n : names) out.push_back(index(n));
    return out;
  }
};

/// Names of the 21 OpenPose hand points with a side prefix ("L" or "R"): Wrist, Thumb1-4, Index1-4, ... Pinky1-4.
inline std::vector<std::string> openpose_hand_names(std::string_view side) {
  std::vector<std::string> n{std::string(side) + "HandWrist"};
  for (const char* finger : {"Thumb", "Index", "Middle", "Ring", "Pinky"})
    for (int k = 1; k <= 4; ++k) n.push_back(std::string(side) + finger + std::to_string(k));
  return n;
}

/// Parents of the 21 OpenPose hand points (hand-local indices; the wrist is -1): every finger is a chain from the
/// wrist (OpenPose HAND_PAIRS_RENDER: 0-1-2-3-4, 0-5-6-7-8, 0-9-..., 0-13-..., 0-17-...).
inline std::vector<int> openpose_hand_parents(int offset) {
  std::vector<int> p{-1};
  for (int f = 0; f < 5; ++f)
    for (int k = 0; k < 4; ++k) p.push_back(k == 0 ? offset : offset + 1 + 4 * f + k - 1);
  return p;
}

/// Indices into the FreeMo 54-point layout.
namespace freemo54_index {
inline constexpr std::size_t nose = 0, neck = 1, r_shoulder = 2, r_elbow = 3, r_wrist = 4, l_shoulder = 5, l_elbow = 6,
                             l_wrist = 7, r_eye = 8, l_eye = 9, r_ear = 10, l_ear = 11;
inline constexpr std::size_t left_hand = 12;   ///< first of the 21 left-hand points (12-32)
inline constexpr std::size_t right_hand = 33;  ///< first of the 21 right-hand points (33-53)
inline constexpr std::size_t count = 54;
}  // namespace freemo54_index

/// BODY_25 indices of the 12 upper-body points FreeMo keeps, in its order (dataloader_torch.py `upper_body_points`).
inline constexpr std::size_t freemo_upper_body_points[12] = {0, 1, 2, 3, 4, 5, 6, 7, 15, 16, 17, 18};

/// FreeMo's 54-point 2D layout (see the top of this header).
inline Skeleton freemo54() {
  Skeleton s;
  s.name = "freemo54";
  s.dims = 2;
  s.joints = {"Nose",   "Neck",   "RShoulder", "RElbow", "RWrist", "LShoulder",
              "LElbow", "LWrist", "REye",      "LEye",   "REar",   "LEar"};
  //            Nose Neck RSho RElb RWr LSho LElb LWr REye LEye REar LEar
  s.parents = {1, -1, 1, 2, 3, 1, 5, 6, 0, 0, 8, 9};
  for (const char* side : {"L", "R"}) {
    const int offset = static_cast<int>(s.joints.size());
    for (auto& n : openpose_hand_names(side)) s.joints.push_back(n);
    for (int p : openpose_hand_parents(offset)) s.parents.push_back(p);
  }
  return s;
}

/// OpenPose BODY_25 followed by the left and the right hand: 67 2D points.
inline Skeleton body25_hands() {
  Skeleton s;
  s.name = "body25_hands";
  s.dims = 2;
  s.joints = {"Nose", "Neck",    "RShoulder", "RElbow", "RWrist",  "LShoulder", "LElbow", "LWrist", "MidHip",
              "RHip", "RKnee",   "RAnkle",    "LHip",   "LKnee",   "LAnkle",    "REye",   "LEye",   "REar",
              "LEar", "LBigToe", "LSmallToe", "LHeel",  "RBigToe", "RSmallToe", "RHeel"};
  s.parents = {1, -1, 1, 2, 3, 1, 5, 6, 1, 8, 9, 10, 8, 12, 13, 0, 0, 15, 16, 14, 19, 14, 11, 22, 11};
  for (const char* side : {"L", "R"}) {
    const int offset = static_cast<int>(s.joints.size());
    for (auto& n : openpose_hand_names(side)) s.joints.push_back(n);
    for (int p : openpose_hand_parents(offset)) s.parents.push_back(p);
  }
  return s;
}

/// A preset by name: "freemo54" or "body25_hands" (freemo::value_error otherwise).
inline Skeleton skeleton_preset(std::string_view preset) {
  if (preset == "freemo54") return freemo54();
  if (preset == "body25_hands") return body25_hands();
  throw value_error("unknown skeleton '" + std::string(preset) + "' (known: freemo54, body25_hands)");
}

/// True when both skeletons have the same dims, names and parents (the name field is not compared).
inline bool same_layout(const Skeleton& a, const Skeleton& b) {
  return a.dims == b.dims && a.joints == b.joints && a.parents == b.parents;
}

}  // namespace freemo::motion
