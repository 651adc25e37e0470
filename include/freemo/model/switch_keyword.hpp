// KeywordSwitch: FreeMo's inference switch rule from forced-aligned words (official code
// TheTempAccount/Co-Speech-Motion-Generation b721f97, src/nets/utils.py `parse_audio`, identical in the Oct-2021
// release 5641b54).
//
// Rule, exactly as the official code: n = ceil(maxTime of the TextGrid) chunks; for every interval of the word tier
// whose text is one of the official words below, s = np.round(start), e = np.round(end) (round half to even);
// if s >= n or e >= n then code[n-1] = 1, else code[s] = 1. Every other chunk is 0.
//
// Word tier: the official code reads tier 0 of the TextGrid (`tg[0]`, named "words" in MFA output); that is the
// default here, and KeywordOptions::tier names another tier. Matching: the interval text is compared as it is,
// case-sensitively and without trimming (the official code tests `mark in word_list`; MFA writes lower-case words,
// so "The" or "the " do not match, as they do not in the official code). KeywordOptions::words replaces the list.
//
// codes(n) applies the rule with n chunks (the model asks for as many chunks as it generates, usually
// ceil(duration of the audio), see switch_codes.hpp); codes() uses the official n = ceil(maxTime).
// A KeywordSwitch is immutable after construction and safe to use from several threads.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <filesystem>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "freemo/core/error.hpp"
#include "freemo/model/switch_codes.hpp"
#include "freemo/text/textgrid.hpp"

namespace freemo::model {

/// The official list of switch words (src/nets/utils.py `parse_audio`), in its order.
inline const std::vector<std::string>& official_switch_words() {
  static const std::vector<std::string> words = {
      "but",  "as",       "to",  "that", "with", "of",    "the",  "and",   "or",      "not",  "which", "what", "this",
      "for",  "because",  "if",  "so",   "just", "about", "like", "by",    "how",     "from", "whats", "now",  "very",
      "also", "actually", "who", "then", "well", "where", "even", "today", "between", "than", "when"};
  return words;
}

struct KeywordOptions {
  std::string tier;                                          ///< empty: tier 0 (official); else the tier of this name
  std::vector<std::string> words = official_switch_words();  ///< compared as they are with each interval's text
};

class KeywordSwitch {
 public:
  /// The word intervals of `grid` that match. value_error when the tier is missing or is a point tier.
  explicit KeywordSwitch(const text::TextGrid& grid, KeywordOptions options = {}) : opt_(std::move(options)) {
    const text::Tier* tier = nullptr;
    if (opt_.tier.empty()) {
      if (grid.tiers.empty()) throw value_error("KeywordSwitch: the TextGrid has no tiers");
      tier = &grid.tiers[0];
    } else {
      tier = grid.find_tier(opt_.tier);
      if (!tier) throw value_error("KeywordSwitch: the TextGrid has no tier named '" + opt_.tier + "'");
    }
    if (tier->kind != text::TierKind::interval)
      throw value_error("KeywordSwitch: tier '" + tier->name + "' is a point tier; the words are an interval tier");
    for (const auto& iv : tier->intervals)
      if (std::find(opt_.words.begin(), opt_.words.end(), iv.text) != opt_.words.end())
        hits_.push_back({iv.xmin, iv.xmax});
    max_time_ = grid.xmax;
  }

  /// Reads the TextGrid at `path` (io_error / format_error as text::read_textgrid).
  static KeywordSwitch from_file(const std::filesystem::path& path, KeywordOptions options = {}) {
    return KeywordSwitch(text::read_textgrid(path), std::move(options));
  }

  const KeywordOptions& options() const { return opt_; }
  /// The official chunk count: ceil(maxTime of the TextGrid).
  std::size_t n_chunks() const { return chunks_for_duration(max_time_); }
  /// (start, end) in seconds of every matching word, in tier order.
  const std::vector<std::pair<double, double>>& keyword_intervals() const { return hits_; }

  /// The official rule with n chunks (empty for n = 0).
  std::vector<int> codes(std::size_t n) const {
    std::vector<int> code(n, 0);
    if (n == 0) return code;
    for (const auto& [start, end] : hits_) {
      const double s = round_half_even(start), e = round_half_even(end);
      if (s >= double(n) || e >= double(n))
        code[n - 1] = 1;
      else
        code[chunk_of_time(start, n)] = 1;
    }
    return code;
  }
  /// The official rule with the official n = ceil(maxTime).
  std::vector<int> codes() const { return codes(n_chunks()); }

 private:
  KeywordOptions opt_;
  std::vector<std::pair<double, double>> hits_;
  double max_time_ = 0;
};

}  // namespace freemo::model
