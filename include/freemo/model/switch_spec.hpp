// The switch specification of the command line (`freemo generate --switch`, `freemo switch --detector / --rate`,
// `freemo eval --switch-rate`), parsed in one place: which detector gives a recording's switch codes c_i, with which
// parameter, and the codes it gives (docs/switch.md).
//
//   keyword         the official word rule on a TextGrid's words (switch_keyword.hpp; official
//                   TheTempAccount/Co-Speech-Motion-Generation b721f97, src/nets/utils.py `parse_audio`)
//   prosody         from the audio alone, by onset density, with its median rule (switch_prosody.hpp)
//   prosody:R       the round(R n) chunks with the most onsets, R in (0, 1] (ProsodySwitchOptions::rate)
//   manual:0101...  one code per chunk by hand (the official switch string `code`, src/nets/freeMo_dev.py
//                   `infer_on_audio`); a longer string is cut to the chunk count, a shorter one refused
//   bernoulli:P     each chunk 1 with probability P in [0, 1], from Rng(seed) (switch_simple.hpp)
//
// parse_switch_spec reads the text, switch_codes turns a spec and its inputs (the chunk count, the speech, the
// words, the seed) into the codes with the detectors of switch.hpp. Every refusal is a value_error that names the
// command and the option the spec came from (SwitchSource): "generate: --switch prosody:R needs a rate in (0, 1],
// got '0'".
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <exception>
#include <string>
#include <string_view>
#include <vector>

#include "freemo/audio/audio_file.hpp"
#include "freemo/core/error.hpp"
#include "freemo/model/switch.hpp"
#include "freemo/text/textgrid.hpp"

namespace freemo::model {

enum class SwitchKind { keyword, prosody, manual, bernoulli };

/// A parsed switch specification.
struct SwitchSpec {
  SwitchKind kind = SwitchKind::prosody;
  double parameter = 0;    ///< prosody: the rate R (0: the median rule); bernoulli: the probability P; else 0
  std::vector<int> codes;  ///< manual: the codes as given
  std::string what;        ///< for summaries: "keyword", "prosody", "prosody at rate 0.34", "manual", "bernoulli 0.5"
};

/// Where a specification came from, for the messages: "<command>: <option> ...".
struct SwitchSource {
  std::string command;                          ///< e.g. "generate"
  std::string option = "--switch";              ///< the option that holds the specification
  std::string words = "--textgrid F.TextGrid";  ///< how to give the words the keyword rule needs
  bool detector_names_only = false;             ///< only "keyword" and "prosody" (freemo switch --detector)
};

/// Every form a full specification may take, as messages list them.
inline constexpr std::string_view switch_spec_forms = "keyword, prosody, prosody:R, manual:0101... or bernoulli:P";

namespace detail {

inline std::string switch_message(const SwitchSource& source, const std::string& text) {
  return source.command + ": " + text;
}

/// The whole of `text` as a number, or false.
inline bool parse_switch_number(std::string_view text, double& value) {
  try {
    const std::string s(text);
    std::size_t used = 0;
    value = std::stod(s, &used);
    return used == s.size();
  } catch (const std::exception&) {
    return false;
  }
}

inline SwitchSpec parse_prosody_rate(std::string_view rate, const SwitchSource& source) {
  double r = 0;
  if (!parse_switch_number(rate, r) || !(r > 0 && r <= 1))
    throw value_error(switch_message(source, source.option + " prosody:R needs a rate in (0, 1], got '" +
                                                 std::string(rate) + "'"));
  return {SwitchKind::prosody, r, {}, "prosody at rate " + std::string(rate)};
}

inline SwitchSpec parse_manual(std::string_view code, const SwitchSource& source) {
  try {
    return {SwitchKind::manual, 0, parse_codes(code), "manual"};
  } catch (const value_error& e) {  // "switch codes: character 3 is 'x'; ...": said of the option instead
    std::string reason = e.what();
    const std::string_view prefix = "switch codes: ";
    if (reason.rfind(prefix, 0) == 0) reason.erase(0, prefix.size());
    throw value_error(switch_message(source, source.option + " manual: " + reason));
  }
}

inline SwitchSpec parse_bernoulli(std::string_view probability, const SwitchSource& source) {
  double p = 0;
  if (!parse_switch_number(probability, p) || !(std::isfinite(p) && p >= 0 && p <= 1))
    throw value_error(switch_message(source, source.option + " bernoulli:P needs a probability in [0, 1], got '" +
                                                 std::string(probability) + "'"));
  return {SwitchKind::bernoulli, p, {}, "bernoulli " + std::string(probability)};
}

}  // namespace detail

/// The specification a command takes when none is given: keyword when there are words, prosody otherwise.
inline SwitchSpec default_switch_spec(bool have_words) {
  return have_words ? SwitchSpec{SwitchKind::keyword, 0, {}, "keyword"}
                    : SwitchSpec{SwitchKind::prosody, 0, {}, "prosody"};
}

/// The specification in `text` (the forms at the top of this file); value_error naming `source` otherwise.
inline SwitchSpec parse_switch_spec(std::string_view text, const SwitchSource& source) {
  if (text == "keyword") return default_switch_spec(true);
  if (text == "prosody") return default_switch_spec(false);
  if (source.detector_names_only)
    throw value_error(detail::switch_message(source, "unknown " + source.option + " '" + std::string(text) +
                                                         "' (choose keyword or prosody)"));
  if (text.starts_with("prosody:")) return detail::parse_prosody_rate(text.substr(8), source);
  if (text.starts_with("manual:")) return detail::parse_manual(text.substr(7), source);
  if (text.starts_with("bernoulli:")) return detail::parse_bernoulli(text.substr(10), source);
  throw value_error(detail::switch_message(source, "unknown " + source.option + " '" + std::string(text) +
                                                       "' (choose " + std::string(switch_spec_forms) + ")"));
}

/// The prosody rule at `rate`, given as a number by an option of its own (freemo switch --rate, freemo eval
/// --switch-rate): `rate` in (0, 1], or in [0, 1] with 0 for the median rule when `zero_is_median`.
inline SwitchSpec prosody_switch_spec(double rate, const SwitchSource& source, bool zero_is_median = false) {
  const bool in_range = zero_is_median ? rate >= 0 && rate <= 1 : rate > 0 && rate <= 1;
  if (!in_range)
    throw value_error(detail::switch_message(source, source.option + " must be in " +
                                                         (zero_is_median ? "[0, 1]" : "(0, 1]") + ", got " +
                                                         std::to_string(rate)));
  if (rate == 0) return default_switch_spec(false);
  return {SwitchKind::prosody, rate, {}, "prosody at rate " + std::to_string(rate)};
}

/// What switch_codes reads; each kind reads only its own.
struct SwitchInputs {
  std::size_t chunks = 0;                 ///< codes wanted: one per 1 s chunk (chunks_for_duration)
  const audio::Audio* speech = nullptr;   ///< prosody: the recording, decoded
  const text::TextGrid* words = nullptr;  ///< keyword: the recording's words (tier 1)
  std::uint64_t seed = 0;                 ///< bernoulli: the seed of its Rng
};

/// The `inputs.chunks` codes `spec` gives; value_error naming `source` when an input it needs is missing or, for
/// manual codes, when fewer codes than chunks were given.
inline std::vector<int> switch_codes(const SwitchSpec& spec, const SwitchInputs& inputs, const SwitchSource& source) {
  const std::size_t n = inputs.chunks;
  switch (spec.kind) {
    case SwitchKind::keyword:
      if (!inputs.words)
        throw value_error(detail::switch_message(source, source.option + " keyword needs the words: give " +
                                                             source.words));
      return KeywordSwitch(*inputs.words).codes(n);
    case SwitchKind::prosody: {
      if (!inputs.speech)
        throw value_error(detail::switch_message(source, source.option + " prosody needs the speech"));
      ProsodySwitchOptions po;
      po.rate = spec.parameter;
      return ProsodySwitch<float>(*inputs.speech, po).codes(n);
    }
    case SwitchKind::manual: {
      if (spec.codes.size() < n)
        throw value_error(detail::switch_message(
            source, source.option + " manual: gives " + std::to_string(spec.codes.size()) + " codes, the audio needs " +
                        std::to_string(n) + " (one per started second)"));
      return std::vector<int>(spec.codes.begin(), spec.codes.begin() + static_cast<std::ptrdiff_t>(n));
    }
    case SwitchKind::bernoulli:
      return BernoulliSwitch(spec.parameter, inputs.seed).codes(n);
  }
  throw value_error(detail::switch_message(source, source.option + ": unknown switch kind"));
}

}  // namespace freemo::model
