// Motions as JSON in the official FreeMo layout: [samples][frames][P·D], each frame interleaved x0, y0, x1, y1, ...
// (the official inference writes its (64, 25·n, 108) output this way: TheTempAccount/Co-Speech-Motion-Generation
// b721f97 src/nets/freeMo_dev.py `infer_on_audio`, and generate_on_audio.py of the Oct-2021 release 5641b54).
// Reading also accepts [frames][P·D] as one sample. The layout holds neither frame rate nor confidences: the caller
// gives the rate (FreeMo: 25 fps), confidences are 1. Writing stores the positions only (a present point's
// confidence is lost, as in the official files) and writes a missing point (confidence 0) as null in every
// coordinate; reading takes null for a coordinate as a missing point (confidence 0, position 0), so missing points
// survive a round trip.
#pragma once

#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "freemo/core/error.hpp"
#include "freemo/io/atomic_file.hpp"
#include "freemo/motion/motion.hpp"

namespace freemo::motion {

/// Parses official-layout JSON text (named `source` in errors) into motions of `skeleton` (dims from the width).
template <class T = float>
MotionSet<T> parse_official_json(std::string_view text, Skeleton skeleton, double fps = 25.0,
                                 const std::string& source = "<json>") {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const nlohmann::json::parse_error& e) {
    throw format_error(source + ": invalid JSON at byte " + std::to_string(e.byte) + ": " + e.what());
  } catch (const nlohmann::json::exception& e) {  // e.g. out_of_range 406: a number too large for a double
    throw format_error(source + ": invalid JSON: " + e.what());
  }
  const std::size_t P = skeleton.size();
  auto fail = [&](const std::string& why) -> MotionSet<T> { throw format_error(source + ": " + why); };
  if (!j.is_array()) return fail("expected [samples][frames][values], the top level is not an array");
  // [frames][values] (one sample) when the first element's first element is a number or null.
  const bool one_sample = !j.empty() && j[0].is_array() && !j[0].empty() && !j[0][0].is_array();
  const nlohmann::json wrapped = one_sample ? nlohmann::json::array({j}) : nlohmann::json();
  const nlohmann::json& samples = one_sample ? wrapped : j;
  MotionSet<T> out;
  std::size_t width = 0;
  for (std::size_t s = 0; s < samples.size(); ++s) {
    const auto& frames = samples[s];
    const std::string where = "sample " + std::to_string(s);
    if (!frames.is_array()) return fail(where + " is not an array of frames");
    for (std::size_t f = 0; f < frames.size(); ++f) {
      const auto& row = frames[f];
      if (!row.is_array()) return fail(where + ", frame " + std::to_string(f) + " is not an array of values");
      if (width == 0) {
        width = row.size();
        if (P == 0 || width % P != 0 || (width / P != 2 && width / P != 3))
          return fail(where + ", frame " + std::to_string(f) + " has " + std::to_string(width) +
                      " values, which is not " + std::to_string(P) + " points x 2 or 3 dims");
        skeleton.dims = width / P;
      }
      if (row.size() != width)
        return fail(where + ", frame " + std::to_string(f) + " has " + std::to_string(row.size()) +
                    " values, the first frame has " + std::to_string(width));
    }
    if (width == 0 && !frames.empty()) return fail(where + " has empty frames");
    Skeleton sk = skeleton;
    if (width == 0) sk.dims = skeleton.dims;
    Motion<T> m = Motion<T>::zeros(sk, frames.size(), fps);
    for (std::size_t f = 0; f < frames.size(); ++f)
      for (std::size_t k = 0; k < width; ++k) {
        const auto& v = frames[f][k];
        const std::size_t p = k / sk.dims;
        if (v.is_null()) {
          m.conf(f, p) = T(0);
          continue;
        }
        if (!v.is_number())
          return fail(where + ", frame " + std::to_string(f) + ", value " + std::to_string(k) + " is not a number");
        const double d = v.get<double>();
        if (!std::isfinite(d))
          return fail(where + ", frame " + std::to_string(f) + ", value " + std::to_string(k) + " is not finite");
        m.positions.data()[f * width + k] = static_cast<T>(d);
      }
    for (std::size_t k = 0; k < m.positions.size(); ++k)  // a point with any null coordinate is missing entirely
      if (m.confidence.data()[k / sk.dims] == T(0)) m.positions.data()[k] = T(0);
    out.push_back(std::move(m));
  }
  return out;
}

/// The largest JSON motion file read (io::read_file; FREEMO_MAX_INPUT_MB overrides it): a parsed JSON document takes
/// several times its text, so this keeps a read within about 2 GB.
inline constexpr std::size_t json_motion_max_bytes = std::size_t{128} << 20;

/// Reads an official-layout JSON file (at most json_motion_max_bytes).
template <class T = float>
MotionSet<T> load_official_json(const std::filesystem::path& path, const Skeleton& skeleton, double fps = 25.0) {
  return parse_official_json<T>(io::read_file(path, json_motion_max_bytes), skeleton, fps, path.string());
}

/// The official-layout JSON text of motions: [samples][frames][P·D], numbers, and null for a missing point.
template <class T>
std::string official_json_text(const MotionSet<T>& set) {
  nlohmann::json j = nlohmann::json::array();
  for (const auto& m : set) {
    m.validate();
    nlohmann::json frames = nlohmann::json::array();
    for (std::size_t f = 0; f < m.frames(); ++f) {
      nlohmann::json row = nlohmann::json::array();
      for (std::size_t p = 0; p < m.points(); ++p)
        for (std::size_t a = 0; a < m.dims(); ++a) {
          if (m.conf(f, p) > T(0))
            row.push_back(static_cast<double>(m.at(f, p, a)));
          else
            row.push_back(nullptr);
        }
      frames.push_back(std::move(row));
    }
    j.push_back(std::move(frames));
  }
  return j.dump();
}

/// Writes motions as official-layout JSON, atomically.
template <class T>
void save_official_json(const std::filesystem::path& path, const MotionSet<T>& set) {
  io::write_file_atomically(path, official_json_text(set));
}

}  // namespace freemo::motion
