// BVH (Biovision hierarchy) motion files: parsing, forward kinematics to joint positions, and writing.
//
// Reading. The HIERARCHY section is a forest of ROOT/JOINT nodes, each with an OFFSET and a CHANNELS list (any subset
// of Xposition Yposition Zposition Xrotation Yrotation Zrotation, in any order, each at most once, all on the CHANNELS
// line), and End Site leaves with an OFFSET only. The MOTION section gives "Frames: N", "Frame Time: t" and then N
// lines of exactly as many numbers as there are channels, in node order and each node's channel order. Every
// deviation is a freemo::format_error "<file>:<line>: <reason>": an empty or truncated file, a missing brace, an
// unknown channel, a channel count that disagrees with the names after it, a non-numeric or non-finite value, a frame
// line with the wrong number of values, fewer or more frame lines than Frames says.
//
// Forward kinematics (after the common BVH convention, as e.g. Blender's import_bvh.py and the CMU/Biovision readers):
// a node's local translation is its OFFSET, with each axis that has a position channel replaced by that channel's
// value; its local rotation is the product of its rotation channels in the order listed, angles in degrees, applied
// intrinsically: R = R_first · R_second · R_third (column vectors, right-handed elementary rotations). Then
//     R_global(node) = R_global(parent) · R_local,     p(node) = p(parent) + R_global(parent) · t_local,
// and an End Site is at p(parent) + R_global(parent) · OFFSET. Positions come out in the file's units (ZEGGS:
// centimetres, Y up). A BVH gives one point per joint and per End Site, in file order; an End Site is named
// "<parent>_end" ("<parent>_end2", ... if a joint has several).
//
// Writing (save_bvh) takes a 3D motion of any skeleton whose rotations are unknown: every point becomes a node with
// the three channels "Xposition Yposition Zposition" and no rotation channels. A root's channels hold its position, a
// child's hold its position minus its parent's (the translation from the parent); OFFSETs are those values in frame
// 0. Reading the file back with the rules above gives exactly the written positions (to the printed precision:
// 9 significant digits for float, 17 for double). Nodes are written depth-first from each root in index order
// (several roots give several ROOT blocks), leaves as JOINTs without an End Site; confidences are not stored, so a
// motion with a missing point (confidence 0) is refused.
#pragma once

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <numbers>
#include <string>
#include <string_view>
#include <unordered_set>
#include <vector>

#include "freemo/core/error.hpp"
#include "freemo/io/atomic_file.hpp"
#include "freemo/motion/motion.hpp"
#include "freemo/motion/skeleton.hpp"
#include "freemo/motion/text_scan.hpp"

namespace freemo::motion {

/// One BVH channel: a translation or a rotation about one axis (axis 0 = X, 1 = Y, 2 = Z).
struct BvhChannel {
  bool rotation = false;
  int axis = 0;
};

inline std::string bvh_channel_name(BvhChannel c) {
  return std::string(1, static_cast<char>('X' + c.axis)) + (c.rotation ? "rotation" : "position");
}

/// A node of the hierarchy, in file order (a parent always comes before its children).
struct BvhNode {
  std::string name;
  int parent = -1;                   ///< index of the parent node, -1 for a ROOT
  std::array<double, 3> offset{};    ///< OFFSET x y z
  std::vector<BvhChannel> channels;  ///< empty for an End Site
  std::size_t first_channel = 0;     ///< column of its first channel in a frame line
  bool end_site = false;
};

/// A parsed BVH file: hierarchy and raw channel values.
struct Bvh {
  std::vector<BvhNode> nodes;
  std::size_t channel_count = 0;  ///< numbers per frame line
  std::size_t frames = 0;
  double frame_time = 0;       ///< seconds per frame
  std::vector<double> values;  ///< frames x channel_count, row-major
  std::string name;            ///< the file's stem ("bvh" when parsed from memory)

  /// 1 / frame_time, rounded to the nearest integer when within 1e-6 of it (0.0333333 s -> 30 fps).
  double fps() const {
    const double f = 1.0 / frame_time;
    return std::abs(f - std::round(f)) <= 1e-6 * f ? std::round(f) : f;
  }
};

namespace detail {

inline bool parse_channel_name(std::string_view s, BvhChannel& c) {
  if (s.size() != 9 || (s[0] != 'X' && s[0] != 'Y' && s[0] != 'Z')) return false;
  c.axis = s[0] - 'X';
  if (s.substr(1) == "rotation")
    c.rotation = true;
  else if (s.substr(1) == "position")
    c.rotation = false;
  else
    return false;
  return true;
}

}  // namespace detail

/// Parses BVH text; `source` names it in error messages (see the top of this header for the rules).
inline Bvh parse_bvh(std::string_view text, const std::string& source = "<bvh>") {
  using detail::quote;
  const detail::Lines lines(text);
  detail::Tokens tok(lines, source);
  Bvh bvh;
  if (tok.at_end()) detail::fail_at(source, 1, "empty file, expected HIERARCHY");
  if (tok.next("HIERARCHY") != "HIERARCHY") tok.fail("expected HIERARCHY at the start of the file");

  // Iterative descent: `stack` holds the open nodes; a '}' closes the innermost one. `names` makes the name checks
  // linear in the number of nodes.
  std::vector<int> stack;
  std::unordered_set<std::string> names;
  auto read_offset = [&](BvhNode& n) {
    const std::string_view kw = tok.next("OFFSET");
    if (kw != "OFFSET") tok.fail("expected OFFSET for '" + n.name + "', found " + quote(kw));
    for (auto& v : n.offset) v = tok.number("an OFFSET value");
  };
  auto open_brace = [&](const std::string& who) {
    const std::string_view b = tok.next("'{'");
    if (b != "{") tok.fail("expected '{' after " + who + ", found " + quote(b));
  };
  auto node_name = [&](const char* kw) {
    std::string_view n = tok.rest_of_line();
    bool brace = false;
    if (!n.empty() && n.back() == '{') {  // "JOINT name {" on one line
      n.remove_suffix(1);
      n = detail::trim(n);
      brace = true;
    }
    if (n.empty()) tok.fail(std::string(kw) + " without a name");
    return std::pair<std::string, bool>(std::string(n), brace);
  };

  while (true) {
    if (tok.at_end()) {
      if (!stack.empty())
        detail::fail_at(
            source, lines.size(),
            "unexpected end of file inside '" + bvh.nodes[static_cast<std::size_t>(stack.back())].name + "'");
      detail::fail_at(source, lines.size(), "unexpected end of file, expected MOTION");
    }
    const std::string_view kw = tok.next("a keyword");
    if (kw == "MOTION") {
      if (!stack.empty())
        tok.fail("MOTION inside the block of '" + bvh.nodes[static_cast<std::size_t>(stack.back())].name + "'");
      break;
    }
    if (kw == "}") {
      if (stack.empty()) tok.fail("'}' without an open ROOT or JOINT");
      stack.pop_back();
      continue;
    }
    if (kw == "ROOT" || kw == "JOINT") {
      if (kw == "ROOT" && !stack.empty()) tok.fail("ROOT inside another node");
      if (kw == "JOINT" && stack.empty()) tok.fail("JOINT outside a ROOT");
      if (!stack.empty() && bvh.nodes[static_cast<std::size_t>(stack.back())].end_site)
        tok.fail("JOINT inside an End Site");
      BvhNode n;
      auto [name, brace] = node_name(kw == "ROOT" ? "ROOT" : "JOINT");
      n.name = std::move(name);
      n.parent = stack.empty() ? -1 : stack.back();
      if (!names.insert(n.name).second) tok.fail("two nodes are named '" + n.name + "'");
      if (!brace) open_brace("'" + n.name + "'");
      read_offset(n);
      const std::string_view ch = tok.next("CHANNELS");
      if (ch != "CHANNELS") tok.fail("expected CHANNELS for '" + n.name + "', found " + quote(ch));
      std::uint64_t count = 0;
      const std::string_view ct = tok.next("a channel count");
      if (!detail::parse_count(ct, 6, count))
        tok.fail("channel count of '" + n.name + "' must be 0 to 6, found " + quote(ct));
      const std::size_t count_line = tok.last_line();
      for (std::uint64_t k = 0; k < count; ++k) {
        if (tok.at_end() || tok.line() != count_line) {
          detail::fail_at(
              source, count_line,
              "'" + n.name + "' declares " + std::to_string(count) + " channels but lists " + std::to_string(k));
        }
        const std::string_view cn = tok.next("a channel name");
        BvhChannel c;
        if (!detail::parse_channel_name(cn, c)) tok.fail("unknown channel " + quote(cn) + " of '" + n.name + "'");
        for (const auto& o : n.channels)
          if (o.rotation == c.rotation && o.axis == c.axis)
            tok.fail("channel " + quote(cn) + " of '" + n.name + "' listed twice");
        n.channels.push_back(c);
      }
      if (!tok.at_end() && tok.line() == count_line) {
        tok.next("");
        tok.fail("'" + n.name + "' declares " + std::to_string(count) + " channels but lists more");
      }
      n.first_channel = bvh.channel_count;
      bvh.channel_count += n.channels.size();
      stack.push_back(static_cast<int>(bvh.nodes.size()));
      bvh.nodes.push_back(std::move(n));
      continue;
    }
    if (kw == "End") {
      if (stack.empty()) tok.fail("End Site outside a JOINT");
      if (bvh.nodes[static_cast<std::size_t>(stack.back())].end_site) tok.fail("End Site inside an End Site");
      const std::string_view site = tok.next("Site");
      if (site != "Site") tok.fail("expected 'End Site', found 'End " + std::string(site) + "'");
      BvhNode n;
      n.end_site = true;
      n.parent = stack.back();
      const std::string base = bvh.nodes[static_cast<std::size_t>(n.parent)].name + "_end";
      n.name = base;
      for (int k = 2; names.count(n.name) != 0; ++k) n.name = base + std::to_string(k);
      names.insert(n.name);
      open_brace("End Site");
      read_offset(n);
      n.first_channel = bvh.channel_count;
      stack.push_back(static_cast<int>(bvh.nodes.size()));
      bvh.nodes.push_back(std::move(n));
      continue;
    }
    tok.fail("unexpected " + quote(kw) + " in HIERARCHY");
  }
  if (bvh.nodes.empty()) tok.fail("MOTION before any ROOT");
  if (bvh.channel_count == 0) tok.fail("the hierarchy has no channels");

  // "Frames: N" and "Frame Time: t" (also accepted: "Frames : N").
  std::string_view t = tok.next("'Frames:'");
  if (t == "Frames") {
    if (tok.next("':'") != ":") tok.fail("expected 'Frames:'");
  } else if (t != "Frames:") {
    tok.fail("expected 'Frames:', found " + quote(t));
  }
  std::uint64_t frames = 0;
  t = tok.next("the number of frames");
  if (!detail::parse_count(t, std::uint64_t(1) << 40, frames))
    tok.fail("expected the number of frames, found " + quote(t));
  t = tok.next("'Frame Time:'");
  if (t != "Frame") tok.fail("expected 'Frame Time:', found " + quote(t));
  t = tok.next("'Time:'");
  if (t == "Time") {
    if (tok.next("':'") != ":") tok.fail("expected 'Frame Time:'");
  } else if (t != "Time:") {
    tok.fail("expected 'Frame Time:', found 'Frame " + std::string(t) + "'");
  }
  bvh.frame_time = tok.number("the frame time");
  if (!(bvh.frame_time > 0)) tok.fail("the frame time must be positive");
  if (!(bvh.frame_time >= 1.0 / max_motion_fps && bvh.frame_time <= 1.0 / min_motion_fps))
    tok.fail("the frame time " + detail::number_text(bvh.frame_time) + " s is outside [" +
             detail::number_text(1.0 / max_motion_fps) + ", " + detail::number_text(1.0 / min_motion_fps) +
             "] s (" + detail::number_text(min_motion_fps) + " to " + detail::number_text(max_motion_fps) + " fps)");
  if (!tok.rest_of_line().empty()) tok.fail("unexpected text after the frame time");

  // Frame lines: one per frame, exactly channel_count numbers each; blank lines are skipped.
  std::size_t got = 0;
  for (std::size_t li = tok.line_index(); li < lines.size(); ++li) {
    const auto fields = detail::split_ws(lines[li]);
    if (fields.empty()) continue;
    if (got == frames)
      detail::fail_at(source, li + 1, "more frame lines than 'Frames: " + std::to_string(frames) + "'");
    if (fields.size() != bvh.channel_count)
      detail::fail_at(source, li + 1,
                      "frame " + std::to_string(got) + " has " + std::to_string(fields.size()) +
                          " values, the hierarchy has " + std::to_string(bvh.channel_count) + " channels");
    for (std::size_t k = 0; k < fields.size(); ++k) {
      double v = 0;
      if (!detail::parse_double(fields[k], v))
        detail::fail_at(source, li + 1,
                        "value " + std::to_string(k + 1) + " of frame " + std::to_string(got) +
                            " is not a finite number: " + quote(fields[k]));
      bvh.values.push_back(v);
    }
    ++got;
  }
  if (got != frames)
    detail::fail_at(
        source, lines.size(),
        "truncated: 'Frames: " + std::to_string(frames) + "' but the file has " + std::to_string(got) + " frame lines");
  bvh.frames = static_cast<std::size_t>(frames);
  return bvh;
}

/// The largest BVH file read (io::read_file; FREEMO_MAX_INPUT_MB overrides it).
inline constexpr std::size_t bvh_max_bytes = std::size_t{256} << 20;

/// Reads and parses a BVH file (at most bvh_max_bytes).
inline Bvh read_bvh(const std::filesystem::path& path) {
  Bvh b = parse_bvh(io::read_file(path, bvh_max_bytes), path.string());
  b.name = path.stem().string();
  return b;
}

/// Which points bvh_positions returns.
struct BvhOptions {
  std::vector<std::string> joints;  ///< names to keep, in this order; empty = every node in file order
  bool end_sites = true;            ///< with an empty `joints`: include the End Sites
};

/// The 3D skeleton of all nodes (joints and End Sites) in file order.
inline Skeleton bvh_skeleton(const Bvh& bvh) {
  Skeleton s;
  s.name = bvh.name.empty() ? "bvh" : bvh.name;
  s.dims = 3;
  for (const auto& n : bvh.nodes) {
    s.joints.push_back(n.name);
    s.parents.push_back(n.parent);
  }
  return s;
}

/// Forward kinematics of every frame (see the top of this header): a 3D motion at 1 / frame_time fps, confidence 1.
template <class T = float>
Motion<T> bvh_positions(const Bvh& bvh, const BvhOptions& options = {}) {
  const std::size_t n = bvh.nodes.size();
  Motion<T> all = Motion<T>::zeros(bvh_skeleton(bvh), bvh.frames, bvh.fps());
  std::vector<std::array<double, 9>> rot(n);  // global rotation per node, row-major 3x3
  std::vector<std::array<double, 3>> pos(n);
  auto mul = [](const std::array<double, 9>& a, const std::array<double, 9>& b) {
    std::array<double, 9> c{};
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) c[3 * i + j] = a[3 * i] * b[j] + a[3 * i + 1] * b[3 + j] + a[3 * i + 2] * b[6 + j];
    return c;
  };
  const std::array<double, 9> identity{1, 0, 0, 0, 1, 0, 0, 0, 1};
  for (std::size_t f = 0; f < bvh.frames; ++f) {
    const double* row = bvh.values.data() + f * bvh.channel_count;
    for (std::size_t i = 0; i < n; ++i) {
      const BvhNode& node = bvh.nodes[i];
      std::array<double, 3> t = node.offset;
      std::array<double, 9> r = identity;
      for (std::size_t c = 0; c < node.channels.size(); ++c) {
        const double v = row[node.first_channel + c];
        const BvhChannel ch = node.channels[c];
        if (!ch.rotation) {
          t[static_cast<std::size_t>(ch.axis)] = v;
          continue;
        }
        const double a = v * std::numbers::pi / 180.0, cs = std::cos(a), sn = std::sin(a);
        std::array<double, 9> e{};
        if (ch.axis == 0)
          e = {1, 0, 0, 0, cs, -sn, 0, sn, cs};
        else if (ch.axis == 1)
          e = {cs, 0, sn, 0, 1, 0, -sn, 0, cs};
        else
          e = {cs, -sn, 0, sn, cs, 0, 0, 0, 1};
        r = mul(r, e);  // intrinsic: later channels multiply on the right
      }
      if (node.parent < 0) {
        pos[i] = t;
        rot[i] = r;
      } else {
        const auto& pr = rot[static_cast<std::size_t>(node.parent)];
        const auto& pp = pos[static_cast<std::size_t>(node.parent)];
        for (int k = 0; k < 3; ++k) pos[i][k] = pp[k] + pr[3 * k] * t[0] + pr[3 * k + 1] * t[1] + pr[3 * k + 2] * t[2];
        rot[i] = mul(pr, r);
      }
      for (std::size_t k = 0; k < 3; ++k) {
        const T v = static_cast<T>(pos[i][k]);
        if (!std::isfinite(v))  // values such as 1e308 pass the parser and overflow here
          throw format_error("BVH frame " + std::to_string(f) + ", joint '" + node.name + "': its position is not "
                             "finite in " + (sizeof(T) == 4 ? "float" : "double") +
                             " (the channel values or offsets are too large)");
        all.at(f, i, k) = v;
      }
    }
  }
  if (!options.joints.empty()) return all.select(all.skeleton.indices(options.joints));
  if (!options.end_sites) {
    std::vector<std::size_t> keep;
    for (std::size_t i = 0; i < n; ++i)
      if (!bvh.nodes[i].end_site) keep.push_back(i);
    return all.select(keep);
  }
  return all;
}

/// Reads a BVH file and returns its joint positions (forward kinematics).
template <class T = float>
Motion<T> load_bvh(const std::filesystem::path& path, const BvhOptions& options = {}) {
  const Bvh b = read_bvh(path);
  try {
    return bvh_positions<T>(b, options);
  } catch (const format_error& e) {
    throw format_error("'" + path.string() + "': " + e.what());
  }
}

/// BVH text of a 3D motion with position channels only (see the top of this header).
template <class T>
std::string bvh_text(const Motion<T>& m) {
  m.validate();
  if (m.dims() != 3)
    throw value_error("BVH export needs a 3D motion; skeleton '" + m.skeleton.name + "' has " +
                      std::to_string(m.dims()) + " dimensions");
  if (m.points() == 0) throw value_error("BVH export: the skeleton has no points");
  for (std::size_t k = 0; k < m.confidence.size(); ++k)  // BVH has no way to say a point is missing
    if (!(m.confidence.data()[k] > T(0)))
      throw value_error("BVH export: point '" + m.skeleton.joints[k % m.points()] + "' is missing in frame " +
                        std::to_string(k / m.points()) + " and BVH cannot mark a missing point (write .npy, .csv "
                        "or .json, or leave the point out with --joints)");
  const std::size_t n = m.points();
  std::vector<std::vector<std::size_t>> children(n);
  std::vector<std::size_t> roots;
  for (std::size_t i = 0; i < n; ++i) {
    if (m.skeleton.parents[i] < 0)
      roots.push_back(i);
    else
      children[static_cast<std::size_t>(m.skeleton.parents[i])].push_back(i);
  }
  for (const auto& name : m.skeleton.joints)
    for (char c : name)
      if (c == '\n' || c == '\r' || c == '{' || c == '}')
        throw value_error("BVH export: joint name '" + name + "' contains a character BVH cannot hold");
  auto local = [&](std::size_t f, std::size_t i, std::size_t k) {
    const double p = static_cast<double>(m.at(f, i, k));
    const int par = m.skeleton.parents[i];
    return par < 0 ? p : p - static_cast<double>(m.at(f, static_cast<std::size_t>(par), k));
  };
  std::string out = "HIERARCHY\n";
  std::vector<std::size_t> order;  // depth-first, the order of the channels
  // Explicit stack of (node, phase): phase 0 opens the node, phase 1 closes it.
  for (std::size_t root : roots) {
    std::vector<std::pair<std::size_t, int>> stack{{root, 0}};
    while (!stack.empty()) {
      auto [i, phase] = stack.back();
      stack.pop_back();
      std::size_t depth = 0;
      for (int p = m.skeleton.parents[i]; p >= 0; p = m.skeleton.parents[static_cast<std::size_t>(p)]) ++depth;
      const std::string ind(depth, '\t');
      if (phase == 1) {
        out += ind + "}\n";
        continue;
      }
      order.push_back(i);
      out += ind + (m.skeleton.parents[i] < 0 ? "ROOT " : "JOINT ") + m.skeleton.joints[i] + "\n" + ind + "{\n";
      out += ind + "\tOFFSET";
      for (std::size_t k = 0; k < 3; ++k) {
        out += ' ';  // piecewise appends: `" " + string` trips GCC 12's -Wrestrict (bug 105329)
        out += detail::number_text(m.frames() ? local(0, i, k) : 0.0);
      }
      out += '\n';
      out += ind;
      out += "\tCHANNELS 3 Xposition Yposition Zposition\n";
      stack.emplace_back(i, 1);
      for (auto c = children[i].rbegin(); c != children[i].rend(); ++c) stack.emplace_back(*c, 0);
    }
  }
  out += "MOTION\nFrames: " + std::to_string(m.frames()) + "\nFrame Time: " + detail::number_text(1.0 / m.fps) + "\n";
  for (std::size_t f = 0; f < m.frames(); ++f) {
    for (std::size_t j = 0; j < order.size(); ++j)
      for (std::size_t k = 0; k < 3; ++k) {
        if (j || k) out += ' ';
        out += sizeof(T) <= 4 ? detail::number_text(static_cast<float>(local(f, order[j], k)))
                              : detail::number_text(local(f, order[j], k));
      }
    out += '\n';
  }
  return out;
}

/// Writes a 3D motion as BVH (position channels only), atomically.
template <class T>
void save_bvh(const std::filesystem::path& path, const Motion<T>& m) {
  io::write_file_atomically(path, bvh_text(m));
}

}  // namespace freemo::motion
