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
#include "freemo/model/switch.hpp"
#include "freemo/text/textgrid.hpp"

namespace freemo::cli {

inline Command add_switch(CLI::App& app) {
  struct Settings {
    std::string input, textgrid, detector;
    std::optional<double> rate;
  };
  auto s = std::make_shared<Settings>();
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
  return {cmd, [s] {
            std::string detector = s->detector;
            if (detector.empty()) detector = s->textgrid.empty() ? "prosody" : "keyword";
            if (detector != "keyword" && detector != "prosody")
              throw value_error("switch: unknown detector '" + detector + "' (choose keyword or prosody)");
            if (detector == "keyword" && s->textgrid.empty())
              throw value_error("switch: the keyword detector needs the words: give --textgrid F.TextGrid");
            if (s->rate && detector != "prosody")
              throw value_error("switch: --rate is an option of the prosody detector");
            if (s->rate && !(*s->rate > 0 && *s->rate <= 1))
              throw value_error("switch: --rate must be in (0, 1], got " + std::to_string(*s->rate));
            std::vector<int> codes;
            if (detector == "keyword") {
              const text::TextGrid grid = text::read_textgrid(s->textgrid);
              const model::KeywordSwitch keyword(grid);
              audio::AudioInfo info = audio::probe_audio(s->input);
              double duration = info.duration;
              if (!(duration >= 0)) duration = audio::read_audio(s->input).duration();  // length not in the header
              if (std::abs(duration - grid.xmax) > 0.5)
                std::cerr << "freemo: warning: the TextGrid '" << s->textgrid << "' spans " << grid.xmax
                          << " s, the audio " << duration << " s\n";
              codes = keyword.codes(model::chunks_for_duration(duration));
            } else {
              const audio::Audio sound = audio::read_audio(s->input);
              model::ProsodySwitchOptions po;
              po.rate = s->rate.value_or(0.0);
              const model::ProsodySwitch<float> prosody(sound, po);
              codes = prosody.codes();
            }
            std::cout << model::codes_string(codes) << "\n";
            return 0;
          }};
}

}  // namespace freemo::cli
