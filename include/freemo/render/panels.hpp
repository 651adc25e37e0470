// Which motions a rendering shows: the samples picked from a file (`--samples 0,2,5`), each optionally beside the
// matching motion of a second file (`--compare`, e.g. the ground truth beside generated samples).
//
// Pairing: a compare file with one motion is shown beside every picked sample; one with as many motions as the
// main file is paired sample by sample. Both must have the same frame count and skeleton (else shape_error).
#pragma once

#include <cctype>
#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

#include "freemo/core/error.hpp"
#include "freemo/motion/motion.hpp"
#include "freemo/render/html_page.hpp"
#include "freemo/render/scene.hpp"

namespace freemo::render {

/// Parses "0,1,2" (also "0-3", "1,4-6") into indices below `count`; value_error naming the bad item otherwise.
/// An empty text means every index.
inline std::vector<std::size_t> parse_sample_list(std::string_view text, std::size_t count) {
  std::vector<std::size_t> out;
  auto fail = [&](const std::string& why) -> std::vector<std::size_t> {
    throw value_error("--samples '" + std::string(text) + "': " + why);
  };
  if (text.empty()) {
    for (std::size_t k = 0; k < count; ++k) out.push_back(k);
    return out;
  }
  auto number = [&](std::string_view s) -> std::size_t {
    if (s.empty() || s.size() > 9) fail("'" + std::string(s) + "' is not a sample index");
    std::size_t v = 0;
    for (char c : s) {
      if (!std::isdigit(static_cast<unsigned char>(c))) fail("'" + std::string(s) + "' is not a sample index");
      v = v * 10 + static_cast<std::size_t>(c - '0');
    }
    if (v >= count)
      fail("sample " + std::to_string(v) + " does not exist (the file has " + std::to_string(count) + " sample" +
           (count == 1 ? "" : "s") + ", 0 to " + std::to_string(count - 1) + ")");
    return v;
  };
  std::size_t start = 0;
  while (start <= text.size()) {
    const std::size_t comma = std::min(text.find(',', start), text.size());
    const std::string_view item = text.substr(start, comma - start);
    const std::size_t dash = item.find('-');
    if (dash == std::string_view::npos) {
      out.push_back(number(item));
    } else {
      const std::size_t a = number(item.substr(0, dash)), b = number(item.substr(dash + 1));
      if (b < a) fail("range '" + std::string(item) + "' runs backwards");
      for (std::size_t k = a; k <= b; ++k) out.push_back(k);
    }
    start = comma + 1;
  }
  for (std::size_t i = 0; i < out.size(); ++i)
    for (std::size_t j = 0; j < i; ++j)
      if (out[i] == out[j]) fail("sample " + std::to_string(out[i]) + " is listed twice");
  return out;
}

/// The panels and the page views of a rendering.
struct Selection {
  std::vector<Panel> panels;
  std::vector<PageView> views;  ///< one per picked sample (with its comparison), plus "all" when it helps
};

/// Picks `samples` of `main` (labelled "<main_name> <k>") and puts the matching motion of `compare` (labelled
/// `compare_name`) beside each; an empty `compare` adds none.
template <class T>
Selection select_panels(const motion::MotionSet<T>& main, const std::vector<std::size_t>& samples,
                        const motion::MotionSet<T>& compare = {}, const std::string& main_name = "sample",
                        const std::string& compare_name = "compare") {
  if (main.empty()) throw value_error("render: the motion file holds no motion");
  if (!compare.empty() && compare.size() != 1 && compare.size() != main.size())
    throw shape_error("--compare holds " + std::to_string(compare.size()) + " motions; it needs 1 or as many as the "
                      "main file (" + std::to_string(main.size()) + ")");
  auto to_double = [](const motion::Motion<T>& m) {
    motion::Motion<double> d = motion::Motion<double>::zeros(m.skeleton, m.frames(), m.fps);
    for (std::size_t k = 0; k < m.positions.size(); ++k) d.positions.data()[k] = static_cast<double>(m.positions.data()[k]);
    for (std::size_t k = 0; k < m.confidence.size(); ++k)
      d.confidence.data()[k] = static_cast<double>(m.confidence.data()[k]);
    return d;
  };
  for (const auto& c : compare) {
    if (c.frames() != main[0].frames() || !motion::same_layout(c.skeleton, main[0].skeleton))
      throw shape_error("--compare motion is " + std::to_string(c.frames()) + " frames x " +
                        std::to_string(c.points()) + " points x " + std::to_string(c.dims()) + "D, the motion is " +
                        std::to_string(main[0].frames()) + " frames x " + std::to_string(main[0].points()) +
                        " points x " + std::to_string(main[0].dims()) + "D: they must match");
  }
  Selection s;
  std::vector<int> all;
  for (std::size_t k : samples) {
    if (k >= main.size()) throw value_error("render: sample " + std::to_string(k) + " does not exist");
    PageView v;
    v.label = main_name + " " + std::to_string(k);
    v.panels.push_back(static_cast<int>(s.panels.size()));
    s.panels.push_back({v.label, to_double(main[k])});
    if (!compare.empty()) {
      v.label += " + " + compare_name;
      v.panels.push_back(static_cast<int>(s.panels.size()));
      s.panels.push_back({compare_name, to_double(compare[compare.size() == 1 ? 0 : k])});
    }
    all.insert(all.end(), v.panels.begin(), v.panels.end());
    s.views.push_back(std::move(v));
  }
  if (samples.size() > 1 && all.size() <= 8) s.views.insert(s.views.begin(), PageView{"all side by side", all});
  return s;
}

}  // namespace freemo::render
