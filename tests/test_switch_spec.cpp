// The command line's switch specification (freemo/model/switch_spec.hpp): every form it parses, every refusal with
// its message, and that the codes a parsed specification gives are those of the detector called directly, on the
// fixtures the CLI tests use (tests/fixtures/audio/speech_a.wav, 2.76 s: 3 chunks, onsets 5, 8, 6 per chunk;
// tests/fixtures/textgrid/speech_a.TextGrid: keyword code 101; examples/cli/switch.tests.cmake).
#include <doctest/doctest.h>

#include "test_support.hpp"

#include <cmath>
#include <cstdint>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include "freemo/audio/audio_file.hpp"
#include "freemo/model/switch_spec.hpp"
#include "freemo/text/textgrid.hpp"

// Everything below is in its own namespace: tests/CMakeLists.txt compiles this file together with others as
// one translation unit, where file-local names of different files must not meet.
namespace test_switch_spec {

using namespace freemo;
using namespace freemo::model;
namespace fs = std::filesystem;

namespace {

const fs::path fixtures = freemo::test::source_dir() / "tests" / "fixtures";
const fs::path speech_wav = fixtures / "audio" / "speech_a.wav";
const fs::path speech_tg = fixtures / "textgrid" / "speech_a.TextGrid";

const SwitchSource generate_source{.command = "generate"};
const SwitchSource detector_source{.command = "switch", .option = "--detector", .detector_names_only = true};

SwitchSpec parse(const std::string& text) { return parse_switch_spec(text, generate_source); }

/// The codes of `spec` for the speech fixture, its words and `seed`, as the commands ask for them.
std::vector<int> codes_of(const SwitchSpec& spec, const audio::Audio& speech, std::uint64_t seed = 0) {
  const text::TextGrid words = text::read_textgrid(speech_tg);
  const SwitchInputs in{.chunks = chunks_for_duration(speech.duration()), .speech = &speech, .words = &words,
                        .seed = seed};
  return switch_codes(spec, in, generate_source);
}

}  // namespace

TEST_CASE("switch spec: every form parses to its kind, parameter and description") {
  const SwitchSpec keyword = parse("keyword");
  CHECK(keyword.kind == SwitchKind::keyword);
  CHECK(keyword.what == "keyword");

  const SwitchSpec prosody = parse("prosody");
  CHECK(prosody.kind == SwitchKind::prosody);
  CHECK(prosody.parameter == 0);  // the median rule
  CHECK(prosody.what == "prosody");

  const SwitchSpec rate = parse("prosody:0.34");
  CHECK(rate.kind == SwitchKind::prosody);
  CHECK(rate.parameter == doctest::Approx(0.34));
  CHECK(rate.what == "prosody at rate 0.34");
  CHECK(parse("prosody:1").parameter == 1);

  const SwitchSpec manual = parse("manual:0110");
  CHECK(manual.kind == SwitchKind::manual);
  CHECK(manual.codes == std::vector<int>{0, 1, 1, 0});
  CHECK(manual.what == "manual");
  CHECK(parse("manual:").codes.empty());

  const SwitchSpec bernoulli = parse("bernoulli:0.5");
  CHECK(bernoulli.kind == SwitchKind::bernoulli);
  CHECK(bernoulli.parameter == 0.5);
  CHECK(bernoulli.what == "bernoulli 0.5");
  CHECK(parse("bernoulli:0").parameter == 0);
  CHECK(parse("bernoulli:1").parameter == 1);
}

TEST_CASE("switch spec: the default is keyword with words, prosody without") {
  CHECK(default_switch_spec(true).kind == SwitchKind::keyword);
  CHECK(default_switch_spec(false).kind == SwitchKind::prosody);
  CHECK(default_switch_spec(false).parameter == 0);
}

TEST_CASE("switch spec: every refusal names the command and the option") {
  CHECK_THROWS_WITH_AS(parse("sometimes"),
                       "generate: unknown --switch 'sometimes' (choose keyword, prosody, prosody:R, manual:0101... or "
                       "bernoulli:P)",
                       value_error);
  CHECK_THROWS_WITH_AS(parse(""), doctest::Contains("generate: unknown --switch ''"), value_error);
  CHECK_THROWS_WITH_AS(parse("Keyword"), doctest::Contains("unknown --switch 'Keyword'"), value_error);
  for (const char* bad : {"0", "1.5", "-0.5", "abc", "", "0.5x", "nan"})
    CHECK_THROWS_WITH_AS(parse(std::string("prosody:") + bad),
                         ("generate: --switch prosody:R needs a rate in (0, 1], got '" + std::string(bad) + "'").c_str(),
                         value_error);
  CHECK_THROWS_WITH_AS(parse("manual:01x1"),
                       "generate: --switch manual: character 3 is 'x'; a code string holds only 0 and 1", value_error);
  CHECK_THROWS_WITH_AS(parse("manual:0 1"), doctest::Contains("--switch manual: character 2 is ' '"), value_error);
  for (const char* bad : {"2", "-0.1", "x", "", "nan", "inf", "0.5.5"})
    CHECK_THROWS_WITH_AS(
        parse(std::string("bernoulli:") + bad),
        ("generate: --switch bernoulli:P needs a probability in [0, 1], got '" + std::string(bad) + "'").c_str(),
        value_error);
}

TEST_CASE("switch spec: detector names alone (freemo switch --detector)") {
  CHECK(parse_switch_spec("keyword", detector_source).kind == SwitchKind::keyword);
  CHECK(parse_switch_spec("prosody", detector_source).kind == SwitchKind::prosody);
  for (const char* bad : {"words", "prosody:0.5", "manual:010", "bernoulli:0.5"})
    CHECK_THROWS_WITH_AS(parse_switch_spec(bad, detector_source),
                         ("switch: unknown --detector '" + std::string(bad) + "' (choose keyword or prosody)").c_str(),
                         value_error);
}

TEST_CASE("switch spec: a prosody rate given as a number (freemo switch --rate, freemo eval --switch-rate)") {
  const SwitchSource rate{.command = "switch", .option = "--rate"};
  const SwitchSpec half = prosody_switch_spec(0.5, rate);
  CHECK(half.kind == SwitchKind::prosody);
  CHECK(half.parameter == 0.5);
  CHECK(half.what == "prosody at rate 0.500000");
  CHECK(prosody_switch_spec(1, rate).parameter == 1);
  CHECK_THROWS_WITH_AS(prosody_switch_spec(1.5, rate), "switch: --rate must be in (0, 1], got 1.500000", value_error);
  CHECK_THROWS_WITH_AS(prosody_switch_spec(0, rate), "switch: --rate must be in (0, 1], got 0.000000", value_error);
  CHECK_THROWS_AS(prosody_switch_spec(std::nan(""), rate), value_error);

  const SwitchSource eval{.command = "eval", .option = "--switch-rate"};
  const SwitchSpec median = prosody_switch_spec(0, eval, /*zero_is_median=*/true);
  CHECK(median.parameter == 0);
  CHECK(median.what == "prosody");
  CHECK(prosody_switch_spec(0.25, eval, true).parameter == 0.25);
  CHECK_THROWS_WITH_AS(prosody_switch_spec(2, eval, true), "eval: --switch-rate must be in [0, 1], got 2.000000",
                       value_error);
  CHECK_THROWS_WITH_AS(prosody_switch_spec(-0.1, eval, true), doctest::Contains("must be in [0, 1]"), value_error);
}

TEST_CASE("switch spec: the codes are the detectors' own") {
  const audio::Audio speech = audio::read_audio(speech_wav);
  const std::size_t n = chunks_for_duration(speech.duration());
  REQUIRE(n == 3);

  // keyword: the official rule on the TextGrid's words
  CHECK(codes_of(parse("keyword"), speech) == KeywordSwitch::from_file(speech_tg).codes(n));
  CHECK(codes_string(codes_of(parse("keyword"), speech)) == "101");

  // prosody: the median rule, and the rates of the CLI tests (onsets 5, 8, 6 per chunk)
  CHECK(codes_of(parse("prosody"), speech) == ProsodySwitch<float>(speech).codes(n));
  CHECK(codes_string(codes_of(parse("prosody"), speech)) == "011");
  const std::vector<std::pair<std::string, std::string>> rates = {{"0.34", "010"}, {"0.6667", "011"}, {"1", "111"}};
  for (const auto& [rate, expected] : rates) {
    ProsodySwitchOptions po;
    po.rate = std::stod(rate);
    const std::vector<int> codes = codes_of(parse("prosody:" + rate), speech);
    CHECK(codes == ProsodySwitch<float>(speech, po).codes(n));
    CHECK(codes_string(codes) == expected);
    CHECK(codes_of(prosody_switch_spec(po.rate, {.command = "switch", .option = "--rate"}), speech) == codes);
  }

  // manual: cut to the chunk count
  CHECK(codes_string(codes_of(parse("manual:0111"), speech)) == "011");
  CHECK(codes_string(codes_of(parse("manual:101"), speech)) == "101");

  // bernoulli: Rng(seed)
  for (std::uint64_t seed : {0u, 7u, 12345u})
    CHECK(codes_of(parse("bernoulli:0.5"), speech, seed) == BernoulliSwitch(0.5, seed).codes(n));
  CHECK(codes_string(codes_of(parse("bernoulli:1"), speech)) == "111");
  CHECK(codes_string(codes_of(parse("bernoulli:0"), speech)) == "000");
}

TEST_CASE("switch spec: the codes as freemo generate asks for them (the model's 16 kHz audio)") {
  audio::ReadOptions ro;
  ro.sample_rate = 16000;
  const audio::Audio speech = audio::read_audio(speech_wav, ro);
  const std::size_t n = chunks_for_duration(speech.duration());
  const SwitchInputs without_words{.chunks = n, .speech = &speech};
  CHECK(switch_codes(default_switch_spec(false), without_words, generate_source) ==
        ProsodySwitch<float>(speech).codes(n));
  const text::TextGrid words = text::read_textgrid(speech_tg);
  const SwitchInputs with_words{.chunks = n, .speech = &speech, .words = &words};
  CHECK(switch_codes(default_switch_spec(true), with_words, generate_source) == KeywordSwitch(words).codes(n));
}

TEST_CASE("switch spec: missing inputs and too few manual codes are refused with the option named") {
  const audio::Audio speech = audio::read_audio(speech_wav);
  CHECK_THROWS_WITH_AS(switch_codes(parse("keyword"), {.chunks = 3, .speech = &speech}, generate_source),
                       "generate: --switch keyword needs the words: give --textgrid F.TextGrid", value_error);
  CHECK_THROWS_WITH_AS(switch_codes(parse("keyword"), {.chunks = 3}, detector_source),
                       "switch: --detector keyword needs the words: give --textgrid F.TextGrid", value_error);
  CHECK_THROWS_WITH_AS(switch_codes(parse("prosody:0.5"), {.chunks = 3}, generate_source),
                       "generate: --switch prosody needs the speech", value_error);
  CHECK_THROWS_WITH_AS(switch_codes(parse("manual:01"), {.chunks = 3}, generate_source),
                       "generate: --switch manual: gives 2 codes, the audio needs 3 (one per started second)",
                       value_error);
  CHECK(switch_codes(parse("manual:"), {.chunks = 0}, generate_source).empty());
  CHECK(switch_codes(parse("bernoulli:0.5"), {.chunks = 0}, generate_source).empty());
}

}  // namespace test_switch_spec
