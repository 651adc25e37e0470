// `freemo switch IN [--textgrid F.TextGrid] [--detector keyword|prosody] [--rate R]`: FreeMo's switch codes c_i of a
// speech recording, one character ('0' or '1') per 1 s chunk, printed on one line (docs/switch.md).
//
//   keyword  the official inference rule on the words of the TextGrid (model/switch_keyword.hpp; official
//            src/nets/utils.py `parse_audio`); needs --textgrid. The default when --textgrid is given.
//   prosody  from the audio alone, by onset density (model/switch_prosody.hpp). The default otherwise. With
//            --rate R in (0, 1] the round(R n) chunks with the most onsets are marked instead of the median rule
//            (ProsodySwitchOptions::rate; `freemo generate --switch prosody:R`, `freemo eval --switch-rate R`).
//
// The number of chunks is ceil(duration of IN) for both detectors, so the code has one character per chunk the
// model generates for this audio; the official code counts ceil(maxTime of the TextGrid), which is the same number
// whenever the TextGrid spans the recording. When the two differ by more than half a second a warning goes to
// standard error (the TextGrid is probably not the recording's). Bad input is an exception, which main() prints as
// one line "freemo: <reason>" with exit status 1.
#pragma once

#include <cmath>
#include <iostream>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "cli/command.hpp"
#include "freemo/audio/audio_file.hpp"
#include "freemo/core/error.hpp"
#include "freemo/model/switch_spec.hpp"
#include "freemo/text/textgrid.hpp"

namespace freemo::cli {

namespace switch_cli {

struct Settings {
  std::string input, textgrid, detector;
  std::optional<double> rate;
};

/// The detector the options ask for: --detector (default keyword with --textgrid, prosody without), at --rate.
inline model::SwitchSpec detector_spec(const Settings& s, const model::SwitchSource& source) {
  const model::SwitchSpec spec = s.detector.empty() ? model::default_switch_spec(!s.textgrid.empty())
                                                    : model::parse_switch_spec(s.detector, source);
  if (!s.rate) return spec;
  if (spec.kind != model::SwitchKind::prosody) throw value_error("switch: --rate is an option of the prosody detector");
  return model::prosody_switch_spec(*s.rate, {.command = "switch", .option = "--rate"});
}

/// The keyword codes of the audio's chunks; a warning when the TextGrid's length is not the audio's.
inline std::vector<int> keyword_codes(const Settings& s, const model::SwitchSpec& spec,
                                      const model::SwitchSource& source) {
  std::optional<text::TextGrid> grid;
  if (!s.textgrid.empty()) grid = text::read_textgrid(s.textgrid);
  model::SwitchInputs inputs{.words = grid ? &*grid : nullptr};
  if (grid) {
    const audio::AudioInfo info = audio::probe_audio(s.input);
    double duration = info.duration;
    if (!(duration >= 0)) duration = audio::read_audio(s.input).duration();  // length not in the header
    if (std::abs(duration - grid->xmax) > 0.5)
      std::cerr << "freemo: warning: the TextGrid '" << s.textgrid << "' spans " << grid->xmax << " s, the audio "
                << duration << " s\n";
    inputs.chunks = model::chunks_for_duration(duration);
  }
  return model::switch_codes(spec, inputs, source);
}

inline int run(const Settings& s) {
  const model::SwitchSource source{.command = "switch", .option = "--detector", .detector_names_only = true};
  const model::SwitchSpec spec = detector_spec(s, source);
  std::vector<int> codes;
  if (spec.kind == model::SwitchKind::keyword) {
    codes = keyword_codes(s, spec, source);
  } else {
    const audio::Audio sound = audio::read_audio(s.input);
    codes = model::switch_codes(spec, {.chunks = model::chunks_for_duration(sound.duration()), .speech = &sound},
                                source);
  }
  std::cout << model::codes_string(codes) << "\n";
  return 0;
}

}  // namespace switch_cli

inline Command add_switch(CLI::App& app) {
  auto s = std::make_shared<switch_cli::Settings>();
  CLI::App* cmd =
      app.add_subcommand("switch", "Print the switch codes of a speech recording, one character (0/1) per second");
  cmd->add_option("input", s->input, "Audio file (WAV, FLAC, OGG, ... any rate and channel count)")->required();
  cmd->add_option("--textgrid", s->textgrid, "Praat TextGrid with the recording's words (tier 1)");
  cmd->add_option("--detector", s->detector,
                  "keyword (official word rule; needs --textgrid; the default with it) or prosody (audio only; "
                  "the default without --textgrid)");
  cmd->add_option("--rate", s->rate,
                  "Prosody detector: mark this fraction of the chunks, those with the most onsets (default: the "
                  "median rule, about half)");
  return {cmd, [s] { return switch_cli::run(*s); }};
}

}  // namespace freemo::cli
