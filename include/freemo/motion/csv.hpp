// Motions as CSV tables, for spreadsheets and plotting: one header row, then one row per frame.
//
// Columns: "time" (seconds, frame k at k / fps), then "<point>_x", "<point>_y" (and "<point>_z" in 3D) for every point
// in skeleton order, then "<point>_conf" for every point. Numbers are printed to read back exactly (9 significant
// digits for float, 17 for double); separator ',', no quoting (point names must not hold ',', '"' or line breaks).
// Reading takes the point names and dims from the header (the "_conf" columns are optional: confidence 1), the frame
// rate from the time column ((F - 1) / (t_last - t_0), rounded to an integer when within 1e-6 of one; `fps` when
// there are fewer than two frames). The skeleton is the freemo54 or body25_hands preset when the names are exactly
// its names, otherwise one without bones named after the file. Errors are freemo::format_error "<file>:<line>: ...".
#pragma once

#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include "freemo/core/error.hpp"
#include "freemo/io/atomic_file.hpp"
#include "freemo/motion/motion.hpp"
#include "freemo/motion/skeleton.hpp"
#include "freemo/motion/text_scan.hpp"

namespace freemo::motion {

namespace detail {
inline std::vector<std::string_view> split_commas(std::string_view line) {
  std::vector<std::string_view> out;
  std::size_t b = 0;
  while (true) {
    const std::size_t e = line.find(',', b);
    out.push_back(trim(line.substr(b, e == std::string_view::npos ? std::string_view::npos : e - b)));
    if (e == std::string_view::npos) break;
    b = e + 1;
  }
  return out;
}
}  // namespace detail

/// The CSV text of a motion (see the top of this header).
template <class T>
std::string csv_text(const Motion<T>& m) {
  m.validate();
  static const char* axis[3] = {"_x", "_y", "_z"};
  for (const auto& n : m.skeleton.joints)
    if (n.find_first_of(",\"\r\n") != std::string::npos)
      throw value_error("CSV export: point name '" + n + "' holds a character CSV columns cannot");
  std::string out = "time";
  for (const auto& n : m.skeleton.joints)
    for (std::size_t a = 0; a < m.dims(); ++a) {
      out += ',';  // piecewise appends: `"," + string` trips GCC 12's -Wrestrict (bug 105329)
      out += n;
      out += axis[a];
    }
  for (const auto& n : m.skeleton.joints) {
    out += ',';
    out += n;
    out += "_conf";
  }
  out += '\n';
  for (std::size_t f = 0; f < m.frames(); ++f) {
    out += detail::number_text(static_cast<double>(f) / m.fps);
    for (std::size_t p = 0; p < m.points(); ++p)
      for (std::size_t a = 0; a < m.dims(); ++a) {
        out += ',';
        out += detail::number_text(m.at(f, p, a));
      }
    for (std::size_t p = 0; p < m.points(); ++p) {
      out += ',';
      out += detail::number_text(m.conf(f, p));
    }
    out += '\n';
  }
  return out;
}

/// Writes a motion as CSV, atomically.
template <class T>
void save_csv(const std::filesystem::path& path, const Motion<T>& m) {
  io::write_file_atomically(path, csv_text(m));
}

/// Parses CSV text (named `source` in errors); `fps` is used when the table has fewer than two frames.
template <class T = float>
Motion<T> parse_csv(std::string_view text, const std::string& source = "<csv>", double fps = 25.0,
                    const std::string& name = "csv") {
  const detail::Lines lines(text);
  std::size_t li = 0;
  while (li < lines.size() && detail::trim(lines[li]).empty()) ++li;
  if (li >= lines.size()) detail::fail_at(source, 1, "empty file, expected a header row");
  const auto header = detail::split_commas(lines[li]);
  const std::size_t header_line = li + 1;
  if (header[0] != "time")
    detail::fail_at(source, header_line, "the first column must be 'time', not " + detail::quote(header[0]));
  // Position columns: <name>_x, <name>_y[, <name>_z] per point; then optional <name>_conf per point.
  Skeleton s;
  s.name = name;
  std::size_t c = 1, dims = 0;
  auto split_suffix = [](std::string_view col, std::string_view& base, std::string_view& suffix) {
    const auto u = col.rfind('_');
    if (u == std::string_view::npos || u == 0) return false;
    base = col.substr(0, u);
    suffix = col.substr(u + 1);
    return true;
  };
  while (c < header.size()) {
    std::string_view base, suffix;
    if (!split_suffix(header[c], base, suffix))
      detail::fail_at(source, header_line,
                      "column " + std::to_string(c + 1) + " " + detail::quote(header[c]) + " is not <point>_<axis>");
    if (suffix == "conf") break;
    if (suffix != "x")
      detail::fail_at(source, header_line,
                      "column " + std::to_string(c + 1) + " " + detail::quote(header[c]) + ": expected " +
                          std::string(base) + "_x");
    std::size_t d = 1;
    static const char* axes[3] = {"x", "y", "z"};
    while (d < 3 && c + d < header.size()) {
      std::string_view b2, s2;
      if (!split_suffix(header[c + d], b2, s2) || b2 != base || s2 != axes[d]) break;
      ++d;
    }
    if (d < 2) detail::fail_at(source, header_line, "point '" + std::string(base) + "' has no _y column");
    if (dims == 0) dims = d;
    if (d != dims)
      detail::fail_at(source, header_line,
                      "point '" + std::string(base) + "' has " + std::to_string(d) + " axes, the first point " +
                          std::to_string(dims));
    if (s.find(base)) detail::fail_at(source, header_line, "point '" + std::string(base) + "' appears twice");
    s.joints.emplace_back(base);
    s.parents.push_back(-1);
    c += d;
  }
  if (s.joints.empty()) detail::fail_at(source, header_line, "no point columns");
  s.dims = dims;
  const std::size_t P = s.size();
  bool has_conf = c < header.size();
  if (has_conf) {
    if (header.size() - c != P)
      detail::fail_at(source, header_line,
                      "expected one _conf column per point (" + std::to_string(P) + "), found " +
                          std::to_string(header.size() - c));
    for (std::size_t p = 0; p < P; ++p)
      if (header[c + p] != s.joints[p] + "_conf")
        detail::fail_at(source, header_line,
                        "column " + std::to_string(c + p + 1) + " should be '" + s.joints[p] + "_conf', not " +
                            detail::quote(header[c + p]));
  }
  for (const Skeleton& preset : {freemo54(), body25_hands()})
    if (preset.joints == s.joints) {
      s = preset;
      s.dims = dims;
    }
  const std::size_t width = 1 + P * dims + (has_conf ? P : 0);
  std::vector<double> times, values;
  for (++li; li < lines.size(); ++li) {
    if (detail::trim(lines[li]).empty()) continue;
    const auto cells = detail::split_commas(lines[li]);
    if (cells.size() != width)
      detail::fail_at(source, li + 1,
                      "row has " + std::to_string(cells.size()) + " values, the header " + std::to_string(width));
    for (std::size_t k = 0; k < cells.size(); ++k) {
      double v = 0;
      if (!detail::parse_double(cells[k], v))
        detail::fail_at(source, li + 1,
                        "column " + std::to_string(k + 1) + " is not a finite number: " + detail::quote(cells[k]));
      if (k == 0) {
        if (!times.empty() && !(v > times.back())) detail::fail_at(source, li + 1, "time does not increase");
        times.push_back(v);
      } else {
        if (k > P * dims && !(v >= 0 && v <= 1))
          detail::fail_at(source, li + 1, "column " + std::to_string(k + 1) + ": confidence outside [0, 1]");
        values.push_back(v);
      }
    }
  }
  const std::size_t F = times.size();
  if (F >= 2) {
    fps = static_cast<double>(F - 1) / (times.back() - times.front());
    if (std::abs(fps - std::round(fps)) <= 1e-6 * fps) fps = std::round(fps);
  }
  Motion<T> m = Motion<T>::zeros(s, F, fps);
  const std::size_t row = width - 1;
  for (std::size_t f = 0; f < F; ++f) {
    for (std::size_t k = 0; k < P * dims; ++k)
      m.positions.data()[f * P * dims + k] = static_cast<T>(values[f * row + k]);
    if (has_conf)
      for (std::size_t p = 0; p < P; ++p) m.conf(f, p) = static_cast<T>(values[f * row + P * dims + p]);
  }
  return m;
}

/// The largest CSV motion file read (io::read_file; FREEMO_MAX_INPUT_MB overrides it).
inline constexpr std::size_t csv_motion_max_bytes = std::size_t{256} << 20;

/// Reads a CSV motion file (at most csv_motion_max_bytes).
template <class T = float>
Motion<T> load_csv(const std::filesystem::path& path, double fps = 25.0) {
  return parse_csv<T>(io::read_file(path, csv_motion_max_bytes), path.string(), fps, path.stem().string());
}

}  // namespace freemo::motion
