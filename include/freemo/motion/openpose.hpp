// OpenPose JSON keypoint files (one file per video frame) to and from motions.
//
// Reading follows the official FreeMo dataloader (src/data_utils/dataloader_torch.py L77-115): of each frame file
// it takes people[0] and its "pose_keypoints_2d" (BODY_25: 25 x [x, y, c]), "hand_left_keypoints_2d" and
// "hand_right_keypoints_2d" (21 x [x, y, c] each). Into the freemo54 layout it selects BODY_25 points
// upper_body_points = [0,1,2,3,4,5,6,7,15,16,17,18], then the left hand, then the right hand; into body25_hands it
// copies all 67. The confidence of a point is OpenPose's c.
//   - A frame with no person ("people": []) gives every point confidence 0 (positions 0).
//   - A missing or empty keypoint array (OpenPose writes [] when hand detection is off) gives its points confidence 0.
//   - Anything else malformed is a freemo::format_error naming the file: invalid or truncated JSON (with the byte
//     offset), a keypoint array whose length is not 75 / 63, a non-numeric or non-finite value, c outside [0, 1].
// A folder is read as all its files ending in "_keypoints.json", in natural order of their names (digit runs compared
// as numbers; OpenPose's 12-digit frame counters sort the same either way). OpenPose files hold no frame rate: the
// caller gives it (FreeMo: 25 fps).
//
// Writing produces the same structure (version 1.3, one person with person_id [-1], the face and 3D arrays empty):
// for freemo54 the BODY_25 points FreeMo does not keep are written as 0, 0, 0. A frame whose points all have
// confidence 0 is written with "people": [], so reading it back gives the same motion.
#pragma once

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "freemo/core/error.hpp"
#include "freemo/io/atomic_file.hpp"
#include "freemo/motion/motion.hpp"
#include "freemo/motion/skeleton.hpp"

namespace freemo::motion {

namespace detail {

/// Which OpenPose layout a skeleton is: 54 (freemo54) or 67 (body25_hands); value_error otherwise.
inline std::size_t openpose_layout(const Skeleton& s, const char* who) {
  if (same_layout(s, freemo54())) return 54;
  if (same_layout(s, body25_hands())) return 67;
  throw value_error(std::string(who) + ": OpenPose files hold the freemo54 or the body25_hands layout, not skeleton '" +
                    s.name + "' (" + std::to_string(s.size()) + " points, " + std::to_string(s.dims) + "D)");
}

/// Natural order: digit runs compare as numbers, the rest as characters.
inline bool natural_less(const std::string& a, const std::string& b) {
  std::size_t i = 0, j = 0;
  while (i < a.size() && j < b.size()) {
    if (std::isdigit(static_cast<unsigned char>(a[i])) && std::isdigit(static_cast<unsigned char>(b[j]))) {
      std::size_t ie = i, je = j;
      while (ie < a.size() && std::isdigit(static_cast<unsigned char>(a[ie]))) ++ie;
      while (je < b.size() && std::isdigit(static_cast<unsigned char>(b[je]))) ++je;
      std::size_t ia = i, jb = j;  // skip leading zeros
      while (ia + 1 < ie && a[ia] == '0') ++ia;
      while (jb + 1 < je && b[jb] == '0') ++jb;
      if (ie - ia != je - jb) return ie - ia < je - jb;
      const int c = a.compare(ia, ie - ia, b, jb, je - jb);
      if (c != 0) return c < 0;
      i = ie;
      j = je;
    } else {
      if (a[i] != b[j]) return a[i] < b[j];
      ++i;
      ++j;
    }
  }
  return a.size() - i < b.size() - j;
}

/// Reads one keypoint array of `points` x [x, y, c] into (x, y, c) triples; empty/missing -> all zeros.
inline std::vector<double> keypoint_array(const nlohmann::json& person, const char* key, std::size_t points,
                                          const std::string& source) {
  std::vector<double> out(points * 3, 0.0);
  const auto it = person.find(key);
  if (it == person.end() || it->is_null()) return out;
  if (!it->is_array()) throw format_error(source + ": \"" + key + "\" is not an array");
  if (it->empty()) return out;
  if (it->size() != points * 3)
    throw format_error(source + ": \"" + key + "\" has " + std::to_string(it->size()) + " values, expected " +
                       std::to_string(points * 3) + " (" + std::to_string(points) + " points x [x, y, c])");
  for (std::size_t k = 0; k < out.size(); ++k) {
    const auto& v = (*it)[k];
    if (!v.is_number()) throw format_error(source + ": \"" + key + "\"[" + std::to_string(k) + "] is not a number");
    out[k] = v.get<double>();
    if (!std::isfinite(out[k]))
      throw format_error(source + ": \"" + key + "\"[" + std::to_string(k) + "] is not a finite number");
    if (k % 3 == 2 && !(out[k] >= 0.0 && out[k] <= 1.0))
      throw format_error(source + ": \"" + key + "\"[" + std::to_string(k) + "]: confidence " + std::to_string(out[k]) +
                         " is outside [0, 1]");
  }
  return out;
}

}  // namespace detail

/// Parses one OpenPose frame (JSON text named `source` in errors) into frame `frame` of `m` (freemo54/body25_hands).
template <class T>
void parse_openpose_frame(std::string_view text, const std::string& source, Motion<T>& m, std::size_t frame) {
  const std::size_t layout = detail::openpose_layout(m.skeleton, "OpenPose reader");
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const nlohmann::json::parse_error& e) {
    throw format_error(source + ": invalid JSON at byte " + std::to_string(e.byte) + ": " + e.what());
  } catch (const nlohmann::json::exception& e) {  // e.g. out_of_range 406: a number too large for a double
    throw format_error(source + ": invalid JSON: " + e.what());
  }
  if (!j.is_object()) throw format_error(source + ": not an OpenPose keypoint file (the top level is not an object)");
  const auto people = j.find("people");
  if (people == j.end() || !people->is_array())
    throw format_error(source + ": not an OpenPose keypoint file (no \"people\" array)");
  for (std::size_t p = 0; p < m.points(); ++p) {
    m.conf(frame, p) = T(0);
    for (std::size_t a = 0; a < m.dims(); ++a) m.at(frame, p, a) = T(0);
  }
  if (people->empty()) return;  // no person detected: every point missing
  const nlohmann::json& person = (*people)[0];
  if (!person.is_object()) throw format_error(source + ": people[0] is not an object");
  const auto body = detail::keypoint_array(person, "pose_keypoints_2d", 25, source);
  const auto left = detail::keypoint_array(person, "hand_left_keypoints_2d", 21, source);
  const auto right = detail::keypoint_array(person, "hand_right_keypoints_2d", 21, source);
  auto put = [&](std::size_t point, const std::vector<double>& src, std::size_t k) {
    m.at(frame, point, 0) = static_cast<T>(src[3 * k]);
    m.at(frame, point, 1) = static_cast<T>(src[3 * k + 1]);
    m.conf(frame, point) = static_cast<T>(src[3 * k + 2]);
  };
  std::size_t point = 0;
  if (layout == 54)
    for (std::size_t k : freemo_upper_body_points) put(point++, body, k);
  else
    for (std::size_t k = 0; k < 25; ++k) put(point++, body, k);
  for (std::size_t k = 0; k < 21; ++k) put(point++, left, k);
  for (std::size_t k = 0; k < 21; ++k) put(point++, right, k);
}

/// The "*_keypoints.json" files of a folder in natural order; format_error when there are none.
inline std::vector<std::filesystem::path> openpose_frame_files(const std::filesystem::path& dir) {
  std::error_code ec;
  std::vector<std::filesystem::path> files;
  for (std::filesystem::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string n = it->path().filename().string();
    if (n.size() >= 15 && n.ends_with("_keypoints.json")) files.push_back(it->path());
  }
  if (ec) throw io_error("cannot list '" + dir.string() + "': " + ec.message());
  if (files.empty()) throw format_error(dir.string() + ": no OpenPose frame files (*_keypoints.json) in this folder");
  std::sort(files.begin(), files.end(), [](const auto& a, const auto& b) {
    return detail::natural_less(a.filename().string(), b.filename().string());
  });
  return files;
}

/// The largest OpenPose frame file read (io::read_file; FREEMO_MAX_INPUT_MB overrides it): one frame is a few KB.
inline constexpr std::size_t openpose_frame_max_bytes = std::size_t{16} << 20;

/// Reads OpenPose frame files (one frame each, in the given order) into a 2D motion of `layout` at `fps`.
template <class T = float>
Motion<T> read_openpose(const std::vector<std::filesystem::path>& files, const Skeleton& layout = freemo54(),
                        double fps = 25.0) {
  detail::openpose_layout(layout, "OpenPose reader");
  Motion<T> m = Motion<T>::zeros(layout, files.size(), fps);
  for (std::size_t f = 0; f < files.size(); ++f)
    parse_openpose_frame(io::read_file(files[f], openpose_frame_max_bytes), files[f].string(), m, f);
  return m;
}

/// Reads a folder of OpenPose frame files (see openpose_frame_files).
template <class T = float>
Motion<T> load_openpose_folder(const std::filesystem::path& dir, const Skeleton& layout = freemo54(),
                               double fps = 25.0) {
  return read_openpose<T>(openpose_frame_files(dir), layout, fps);
}

/// The OpenPose JSON text of frame `frame` of a freemo54 or body25_hands motion.
template <class T>
std::string openpose_frame_text(const Motion<T>& m, std::size_t frame) {
  const std::size_t layout = detail::openpose_layout(m.skeleton, "OpenPose writer");
  auto triple = [&](nlohmann::json& arr, std::size_t point) {
    arr.push_back(static_cast<double>(m.at(frame, point, 0)));
    arr.push_back(static_cast<double>(m.at(frame, point, 1)));
    arr.push_back(static_cast<double>(m.conf(frame, point)));
  };
  bool any = false;
  for (std::size_t p = 0; p < m.points(); ++p) any = any || m.conf(frame, p) > T(0);
  nlohmann::json j = {{"version", 1.3}, {"people", nlohmann::json::array()}};
  if (any) {
    nlohmann::json body = nlohmann::json::array(), left = nlohmann::json::array(), right = nlohmann::json::array();
    std::size_t hand0 = 25;
    if (layout == 54) {
      hand0 = 12;
      for (std::size_t k = 0; k < 25; ++k) {
        const auto* it = std::find(std::begin(freemo_upper_body_points), std::end(freemo_upper_body_points), k);
        if (it != std::end(freemo_upper_body_points))
          triple(body, static_cast<std::size_t>(it - std::begin(freemo_upper_body_points)));
        else
          for (int z = 0; z < 3; ++z) body.push_back(0.0);
      }
    } else {
      for (std::size_t k = 0; k < 25; ++k) triple(body, k);
    }
    for (std::size_t k = 0; k < 21; ++k) triple(left, hand0 + k);
    for (std::size_t k = 0; k < 21; ++k) triple(right, hand0 + 21 + k);
    j["people"].push_back({{"person_id", {-1}},
                           {"pose_keypoints_2d", body},
                           {"face_keypoints_2d", nlohmann::json::array()},
                           {"hand_left_keypoints_2d", left},
                           {"hand_right_keypoints_2d", right},
                           {"pose_keypoints_3d", nlohmann::json::array()},
                           {"face_keypoints_3d", nlohmann::json::array()},
                           {"hand_left_keypoints_3d", nlohmann::json::array()},
                           {"hand_right_keypoints_3d", nlohmann::json::array()}});
  }
  return j.dump();
}

/// Writes one file per frame, "<dir>/<prefix>_<12-digit frame>_keypoints.json", each atomically; creates `dir`.
template <class T>
void save_openpose_folder(const std::filesystem::path& dir, const Motion<T>& m, const std::string& prefix = "frame") {
  m.validate();
  detail::openpose_layout(m.skeleton, "OpenPose writer");
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) throw io_error("cannot create the folder '" + dir.string() + "': " + ec.message());
  for (std::size_t f = 0; f < m.frames(); ++f) {
    char num[64];
    std::snprintf(num, sizeof num, "_%012zu_keypoints.json", f);
    io::write_file_atomically(dir / (prefix + num), openpose_frame_text(m, f));
  }
}

}  // namespace freemo::motion
