// ProsodySwitch: switch codes from the audio alone, without a transcript, by onset density.
//
// FreeMo's official rule (switch_keyword.hpp) marks a chunk when a function word ("the", "and", "so", ...) starts
// in it. Function words are short and frequent, so a chunk holds one more often the more words are spoken in it;
// the rate of acoustic onsets follows the rate of syllables and words. The rule:
//
//   1. onsets: the spectral-flux onsets of the signal (audio/onset.hpp, after librosa onset_detect; default
//      options: 16 kHz grid, 10 ms hop), at times t_j in seconds;
//   2. each onset goes to chunk chunk_of_time(t_j, n) (round half to even, clamped to the last chunk: the same
//      assignment the keyword rule gives a word's start), and count[i] is the number of onsets of chunk i;
//   3. code[i] = 1 when count[i] >= max(median of count[0..n-1], min_onsets), else 0.
//
// The median makes the rule independent of the speaker's rate and of the recording's level (about half of the
// chunks are marked, as with the keyword rule on TED speech: 50-53 %); min_onsets (default 1) keeps silent chunks
// at 0. There is nothing else to tune. Agreement with the keyword rule on three real TED clips is in docs/switch.md
// (0.72 of the chunks pooled, against 0.52 for all-1 codes). Tried and dropped because they did not follow the
// keyword codes there: a switch where speech resumes after a pause (correlation -0.13 to 0.00 with the keyword
// codes) and the fraction of loud frames per chunk (-0.13 to 0.42, against 0.33 to 0.65 for onset counts).
//
// With ProsodySwitchOptions::rate = R > 0 the median in step 3 is replaced by a rate: code[i] = 1 for the
// round(R n) chunks with the most onsets (ties: the earlier chunk first), among those with at least min_onsets.
// The median rule marks about half of the chunks, as the keyword rule does on TED; a recording whose training
// windows change pose mode less often (ZEGGS: 11.5 % of the windows are c = 1) can ask for that rate instead.
//
// A ProsodySwitch holds the onset times of one signal and its duration; it is immutable after construction and
// safe to use from several threads. T is the sample type (float or double).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <span>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "freemo/audio/audio_file.hpp"
#include "freemo/audio/onset.hpp"
#include "freemo/core/error.hpp"
#include "freemo/model/switch_codes.hpp"

namespace freemo::model {

struct ProsodySwitchOptions {
  audio::OnsetOptions onset{};  ///< the onset detector's options; its sample_rate is set from the signal
  std::size_t min_onsets = 1;   ///< a chunk with fewer onsets is 0 whatever the median
  double rate = 0;              ///< > 0: mark the round(rate n) chunks with the most onsets instead of the median rule

  void validate() const {
    if (min_onsets < 1) throw value_error("ProsodySwitchOptions: min_onsets must be >= 1");
    if (!(rate >= 0 && rate <= 1)) throw value_error("ProsodySwitchOptions: rate must be in [0, 1]");
  }
};

template <class T = float>
class ProsodySwitch {
 public:
  using scalar_type = T;

  /// Onsets of a mono signal at `sample_rate` Hz (any sample scale).
  ProsodySwitch(std::span<const T> samples, double sample_rate, ProsodySwitchOptions options = {})
      : opt_((options.validate(), options)) {
    if (!(std::isfinite(sample_rate) && sample_rate > 0))
      throw value_error("ProsodySwitch: the sample rate must be > 0, got " + std::to_string(sample_rate));
    opt_.onset.sample_rate = sample_rate;
    const audio::OnsetDetector<T> detector(opt_.onset);
    onset_times_ = detector.onset_times(samples);
    duration_ = double(samples.size()) / sample_rate;
  }

  /// From a decoded file (audio::read_audio): its samples at its rate.
  explicit ProsodySwitch(const audio::Audio& a, ProsodySwitchOptions options = {}) requires std::is_same_v<T, float>
      : ProsodySwitch(std::span<const float>(a.samples), a.sample_rate, std::move(options)) {}

  const ProsodySwitchOptions& options() const { return opt_; }
  double duration() const { return duration_; }
  /// ceil(duration in seconds).
  std::size_t n_chunks() const { return chunks_for_duration(duration_); }
  /// Onset times in seconds, ascending.
  const std::vector<double>& onset_times() const { return onset_times_; }

  /// Onsets per chunk among n chunks (step 2 above).
  std::vector<std::size_t> onset_counts(std::size_t n) const {
    std::vector<std::size_t> count(n, 0);
    if (n == 0) return count;
    for (double t : onset_times_) ++count[chunk_of_time(t, n)];
    return count;
  }

  /// The codes among n chunks (step 3 above).
  std::vector<int> codes(std::size_t n) const {
    const std::vector<std::size_t> count = onset_counts(n);
    std::vector<int> code(n, 0);
    if (n == 0) return code;
    if (opt_.rate > 0) {
      std::vector<std::size_t> order(n);
      for (std::size_t i = 0; i < n; ++i) order[i] = i;
      std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return count[a] > count[b]; });
      const auto marked = static_cast<std::size_t>(std::floor(opt_.rate * double(n) + 0.5));
      for (std::size_t k = 0; k < std::min(marked, n); ++k)
        if (count[order[k]] >= opt_.min_onsets) code[order[k]] = 1;
      return code;
    }
    std::vector<std::size_t> sorted = count;
    std::sort(sorted.begin(), sorted.end());
    const double median = 0.5 * (double(sorted[(n - 1) / 2]) + double(sorted[n / 2]));
    const double threshold = std::max(median, double(opt_.min_onsets));
    for (std::size_t i = 0; i < n; ++i) code[i] = double(count[i]) >= threshold ? 1 : 0;
    return code;
  }
  /// The codes among ceil(duration) chunks.
  std::vector<int> codes() const { return codes(n_chunks()); }

 private:
  ProsodySwitchOptions opt_;
  std::vector<double> onset_times_;
  double duration_ = 0;
};

}  // namespace freemo::model
