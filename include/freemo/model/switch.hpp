// Switch detectors c_i (FreeMo paper sec. 3.1; official src/nets/utils.py `parse_audio`): all of them, and the
// check that each satisfies the model's SwitchDetector concept (freemo/model/concepts.hpp). See docs/switch.md.
//
//   KeywordSwitch    the official rule from the words of a Praat TextGrid (switch_keyword.hpp)
//   ProsodySwitch    from the audio alone, by onset density (switch_prosody.hpp)
//   ManualSwitch, ConstantSwitch, BernoulliSwitch (switch_simple.hpp)
//   shared helpers: chunk counts, the rounding rule, code strings, agreement (switch_codes.hpp)
#pragma once

#include "freemo/model/concepts.hpp"
#include "freemo/model/switch_codes.hpp"
#include "freemo/model/switch_keyword.hpp"
#include "freemo/model/switch_prosody.hpp"
#include "freemo/model/switch_simple.hpp"

namespace freemo::model {

static_assert(SwitchDetector<KeywordSwitch>);
static_assert(SwitchDetector<ProsodySwitch<float>>);
static_assert(SwitchDetector<ProsodySwitch<double>>);
static_assert(SwitchDetector<ManualSwitch>);
static_assert(SwitchDetector<ConstantSwitch>);
static_assert(SwitchDetector<BernoulliSwitch>);

}  // namespace freemo::model
