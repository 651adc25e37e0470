// Loading and saving motions in any supported format, chosen from the path (what `freemo convert` uses).
//
//   .npy            NumPy array (freemo/motion/npy_motion.hpp)
//   .json           reading: an OpenPose frame file when the top level is an object with "people", otherwise the
//                   official layout [samples][frames][P·D]; writing: the official layout (json_motion.hpp)
//   .csv            CSV table (csv.hpp)
//   .bvh            BVH (bvh.hpp)
//   a folder        OpenPose frame files (openpose.hpp); for writing, a path that is an existing folder, ends in '/'
//                   or has no extension
// Formats without a skeleton (.npy, official JSON) use the layout named in the options (freemo54 by default); formats
// without a frame rate (.npy, JSON, OpenPose) use options.fps (FreeMo's 25 by default).
#pragma once

#include <cctype>
#include <filesystem>
#include <string>
#include <vector>

#include "freemo/core/error.hpp"
#include "freemo/io/atomic_file.hpp"
#include "freemo/motion/bvh.hpp"
#include "freemo/motion/csv.hpp"
#include "freemo/motion/json_motion.hpp"
#include "freemo/motion/motion.hpp"
#include "freemo/motion/npy_motion.hpp"
#include "freemo/motion/openpose.hpp"

namespace freemo::motion {

enum class MotionFormat { npy, official_json, openpose_frame, openpose_folder, csv, bvh };

inline const char* format_name(MotionFormat f) {
  switch (f) {
    case MotionFormat::npy:
      return "npy";
    case MotionFormat::official_json:
      return "official JSON";
    case MotionFormat::openpose_frame:
      return "OpenPose frame";
    case MotionFormat::openpose_folder:
      return "OpenPose folder";
    case MotionFormat::csv:
      return "CSV";
    default:
      return "BVH";
  }
}

namespace detail {
inline std::string lower_extension(const std::filesystem::path& p) {
  std::string e = p.extension().string();
  for (auto& c : e) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return e;
}
}  // namespace detail

/// The format of a file to write, from its path.
inline MotionFormat format_for_writing(const std::filesystem::path& path) {
  const std::string s = path.string();
  if (!s.empty() && s.back() == '/') return MotionFormat::openpose_folder;
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) return MotionFormat::openpose_folder;
  const std::string e = detail::lower_extension(path);
  if (e == ".npy") return MotionFormat::npy;
  if (e == ".json") return MotionFormat::official_json;
  if (e == ".csv") return MotionFormat::csv;
  if (e == ".bvh") return MotionFormat::bvh;
  if (e.empty()) return MotionFormat::openpose_folder;
  throw value_error("'" + s + "': unknown output format '" + e + "' (use .npy, .json, .csv, .bvh or a folder)");
}

struct LoadOptions {
  std::string skeleton = "freemo54";  ///< layout of .npy / JSON / OpenPose input (freemo54 or body25_hands)
  double fps = 25.0;                  ///< frame rate of input that has none (.npy, JSON, OpenPose)
  BvhOptions bvh;                     ///< joints / End Sites of a BVH input
};

/// Loads the motions of a file or folder (see the top of this header).
template <class T = float>
MotionSet<T> load_motions(const std::filesystem::path& path, const LoadOptions& options = {}) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec))
    return {load_openpose_folder<T>(path, skeleton_preset(options.skeleton), options.fps)};
  const std::string e = detail::lower_extension(path);
  if (e == ".npy") return load_npy_motions<T>(path, skeleton_preset(options.skeleton), options.fps);
  if (e == ".csv") return {load_csv<T>(path, options.fps)};
  if (e == ".bvh") return {load_bvh<T>(path, options.bvh)};
  if (e == ".json") {
    const std::string text = io::read_file(path, json_motion_max_bytes);
    std::size_t i = 0;
    while (i < text.size() && std::isspace(static_cast<unsigned char>(text[i]))) ++i;
    if (i < text.size() && text[i] == '{') {
      Motion<T> m = Motion<T>::zeros(skeleton_preset(options.skeleton), 1, options.fps);
      parse_openpose_frame(text, path.string(), m, 0);
      return {std::move(m)};
    }
    return parse_official_json<T>(text, skeleton_preset(options.skeleton), options.fps, path.string());
  }
  if (!std::filesystem::exists(path, ec)) throw io_error("cannot read '" + path.string() + "': no such file or folder");
  throw value_error("'" + path.string() + "': unknown input format '" + e +
                    "' (use .npy, .json, .csv, .bvh or a folder of OpenPose *_keypoints.json files)");
}

/// Saves motions in the format of `path` (see format_for_writing). Formats that hold one motion (CSV, BVH, OpenPose
/// folder) take exactly one; every file is written atomically.
template <class T>
void save_motions(const std::filesystem::path& path, const MotionSet<T>& set) {
  const MotionFormat f = format_for_writing(path);
  if (set.empty()) throw value_error("nothing to write to '" + path.string() + "': no motions");
  if (set.size() != 1 && f != MotionFormat::npy && f != MotionFormat::official_json)
    throw value_error("cannot write '" + path.string() + "': " + format_name(f) + " output holds one motion, the " +
                      "input has " + std::to_string(set.size()) + " (pick one, or write .npy / .json)");
  try {
    switch (f) {
      case MotionFormat::npy:
        save_npy_motions(path, set);
        break;
      case MotionFormat::official_json:
        save_official_json(path, set);
        break;
      case MotionFormat::csv:
        save_csv(path, set[0]);
        break;
      case MotionFormat::bvh:
        save_bvh(path, set[0]);
        break;
      default: {
        std::string prefix = path.filename().string();
        if (prefix.empty()) prefix = path.parent_path().filename().string();
        if (prefix.empty()) prefix = "frame";
        save_openpose_folder(path, set[0], prefix);
      }
    }
  } catch (const value_error& e) {  // what the format cannot hold (a 2D motion as BVH, ...): name the file
    throw value_error("cannot write '" + path.string() + "': " + e.what());
  }
}

}  // namespace freemo::motion
