// Switch detectors (freemo/model/switch.hpp): the official keyword rule on a hand-written TextGrid whose codes are
// worked out by hand below (round half to even, case-sensitive matching, the end-of-clip rule, tier choice) and on
// the three real TED clips against the official codes (b721f97 src/nets/utils.py `parse_audio`); manual, constant
// and Bernoulli codes; the onset-density rule on synthetic bursts at known times; agreement of the audio-only rule
// with the keyword rule on the TED clips (the numbers of docs/switch.md), against trivial baselines; threads.
#include <doctest/doctest.h>

#include "test_support.hpp"

#include <cfenv>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include "freemo/audio/audio_file.hpp"
#include "freemo/model/switch.hpp"

// Everything below is in its own namespace: tests/CMakeLists.txt compiles this file together with others as
// one translation unit, where file-local names of different files must not meet.
namespace test_switch {

using namespace freemo;
using namespace freemo::model;
namespace fs = std::filesystem;

static_assert(check_switch_detector<KeywordSwitch>());
static_assert(check_switch_detector<ProsodySwitch<float>>());
static_assert(check_switch_detector<ProsodySwitch<double>>());
static_assert(check_switch_detector<ManualSwitch>());
static_assert(check_switch_detector<ConstantSwitch>());
static_assert(check_switch_detector<BernoulliSwitch>());

namespace {

const fs::path repo_root = freemo::test::source_dir();
const fs::path tg_fixtures = repo_root / "tests" / "fixtures" / "textgrid";
const fs::path audio_fixtures = repo_root / "tests" / "fixtures" / "audio";

struct TedClip {
  const char* name;
  const char* code;  // the official codes of these sample_audio clips (parse_audio at b721f97)
};
const TedClip ted_clips[] = {{"clip000028_tCAkv4ggPgI", "010111100110110000"},
                             {"clip000040_TWeBl1yQ1oI", "010110100011110111011100100010"},
                             {"clip000040_ozfGHONpdTA", "001000110111110011100"}};

}  // namespace

TEST_CASE("switch codes: rounding, chunk counts, code strings, agreement") {
  CHECK(round_half_even(0.5) == 0.0);
  CHECK(round_half_even(1.5) == 2.0);
  CHECK(round_half_even(2.5) == 2.0);
  CHECK(round_half_even(2.5000001) == 3.0);
  CHECK(round_half_even(2.4999999) == 2.0);
  CHECK(round_half_even(-0.5) == 0.0);
  CHECK(round_half_even(-1.5) == -2.0);
  CHECK(round_half_even(7.0) == 7.0);
  {  // independent of the rounding mode
    const int mode = std::fegetround();
    std::fesetround(FE_UPWARD);
    const double a = round_half_even(2.5), b = round_half_even(3.5), c = round_half_even(0.2);
    std::fesetround(mode);
    CHECK(a == 2.0);
    CHECK(b == 4.0);
    CHECK(c == 0.0);
  }
  CHECK(chunks_for_duration(0) == 0);
  CHECK(chunks_for_duration(2.7640625) == 3);
  CHECK(chunks_for_duration(3.0) == 3);
  CHECK(chunks_for_duration(3.001) == 4);
  CHECK_THROWS_AS((void)chunks_for_duration(-1), value_error);
  CHECK_THROWS_AS((void)chunks_for_duration(std::nan("")), value_error);
  CHECK(chunk_of_time(0.5, 3) == 0);
  CHECK(chunk_of_time(1.5, 3) == 2);
  CHECK(chunk_of_time(2.6, 3) == 2);  // rounds to 3 >= n: the last chunk
  CHECK(chunk_of_time(-0.7, 3) == 0);

  CHECK(codes_string({0, 1, 1, 0}) == "0110");
  CHECK(parse_codes("0110") == std::vector<int>{0, 1, 1, 0});
  CHECK(parse_codes("").empty());
  CHECK_THROWS_WITH_AS((void)parse_codes("01x0"), "switch codes: character 3 is 'x'; a code string holds only 0 and 1",
                       value_error);
  CHECK_THROWS_WITH_AS((void)parse_codes("0 1"), doctest::Contains("character 2 is ' '"), value_error);
  CHECK_THROWS_WITH_AS((void)parse_codes("0\n"), doctest::Contains("character 2 is byte 10"), value_error);

  const auto a = agree(parse_codes("1100110000"), parse_codes("1010100001"));
  // index: 0:1/1 1:1/0 2:0/1 3:0/0 4:1/1 5:1/0 6:0/0 7:0/0 8:0/0 9:0/1 -> same 0,3,4,6,7,8 = 6 of 10
  CHECK(a.chunks == 10);
  CHECK(a.same == 6);
  CHECK(a.true_positive == 2);
  CHECK(a.predicted_ones == 4);
  CHECK(a.reference_ones == 4);
  CHECK(a.agreement() == doctest::Approx(0.6));
  CHECK(a.precision() == doctest::Approx(0.5));
  CHECK(a.recall() == doctest::Approx(0.5));
  CHECK(agree({0, 0}, {0, 0}).precision() == 0.0);
  CHECK_THROWS_AS((void)agree({0, 1}, {0}), shape_error);
}

TEST_CASE("KeywordSwitch: the official rule on a hand-written TextGrid") {
  // switch_rules.TextGrid, xmax 4.6 (n = 5), tier 1 "words":
  //   the [0, 0.5)     s = round(0) = 0, e = round(0.5) = 0           -> code[0]
  //   cat, quick, dog  not in the list
  //   The [1.5, 1.7)   not matched: compared case-sensitively (a case-insensitive rule would set code[2])
  //   of [2.5, 2.8)    s = round(2.5) = 2 (half to even; half up would give 3) -> code[2]
  //   with [3.4, 4.6)  s = 3 but e = round(4.6) = 5 >= n              -> code[4] (not code[3])
  // tier 2 "phones": and [1.0, 1.2) -> code[1].
  const KeywordSwitch k = KeywordSwitch::from_file(tg_fixtures / "switch_rules.TextGrid");
  CHECK(k.n_chunks() == 5);
  CHECK(k.keyword_intervals().size() == 3);
  CHECK(codes_string(k.codes()) == "10101");
  CHECK(codes_string(k.codes(5)) == "10101");
  // n = 3: with [3.4, 4.6) and of [2.5, 2.8) (s = 2 < 3, e = 3 >= 3) both go to the last chunk.
  CHECK(codes_string(k.codes(3)) == "101");
  // n = 8: nothing reaches the end; of -> code[2], with (s = 3, e = 5 < 8) -> code[3].
  CHECK(codes_string(k.codes(8)) == "10110000");
  CHECK(k.codes(0).empty());

  KeywordOptions phones;
  phones.tier = "phones";
  CHECK(codes_string(KeywordSwitch::from_file(tg_fixtures / "switch_rules.TextGrid", phones).codes()) == "01000");
  KeywordOptions upper;
  upper.words = {"The"};
  CHECK(codes_string(KeywordSwitch::from_file(tg_fixtures / "switch_rules.TextGrid", upper).codes()) == "00100");
  KeywordOptions missing;
  missing.tier = "syllables";
  CHECK_THROWS_WITH_AS((void)KeywordSwitch::from_file(tg_fixtures / "switch_rules.TextGrid", missing),
                       "KeywordSwitch: the TextGrid has no tier named 'syllables'", value_error);
  CHECK_THROWS_AS((void)KeywordSwitch::from_file(tg_fixtures / "no_such.TextGrid"), io_error);
  CHECK_THROWS_AS((void)KeywordSwitch::from_file(tg_fixtures / "truncated.TextGrid"), format_error);

  text::TextGrid empty;
  empty.xmax = 2;
  CHECK_THROWS_AS((void)KeywordSwitch(empty), value_error);
  text::TextGrid points = empty;
  points.tiers.push_back({text::TierKind::point, "events", 0, 2, {}, {{0.4, "the"}}});
  CHECK_THROWS_WITH_AS((void)KeywordSwitch(points), doctest::Contains("is a point tier"), value_error);

  // The project's speech fixture: "The quick brown fox jumps over the dog." aligned by hand (docs/switch.md,
  // "Fixtures"): "The" at 0.01 s -> chunk 0, "the" at 1.80 s -> chunk 2; n = ceil(2.764) = 3.
  CHECK(codes_string(KeywordSwitch::from_file(tg_fixtures / "speech_a.TextGrid").codes()) == "101");
}

TEST_CASE("KeywordSwitch: the three TED clips (real data) give the official codes exactly") {
  const fs::path dir = freemo::test::data_dir() / "ted" / "audio";
  if (!fs::exists(dir)) {
    MESSAGE("skipped: real data not found at " << dir.string() << " (set FREEMO_DATA to the real-data folder: docs/data.md)");
    return;
  }
  for (const TedClip& c : ted_clips) {
    INFO(c.name);
    const KeywordSwitch k = KeywordSwitch::from_file(dir / (std::string(c.name) + ".TextGrid"));
    CHECK(codes_string(k.codes()) == c.code);
    // The audio's chunk count ceil(duration) is the TextGrid's ceil(maxTime) on these clips.
    const audio::AudioInfo info = audio::probe_audio(dir / (std::string(c.name) + ".wav"));
    CHECK(chunks_for_duration(info.duration) == k.n_chunks());
    KeywordOptions by_name;
    by_name.tier = "words";
    CHECK(codes_string(KeywordSwitch::from_file(dir / (std::string(c.name) + ".TextGrid"), by_name).codes()) == c.code);
  }
}

TEST_CASE("ManualSwitch, ConstantSwitch, BernoulliSwitch") {
  const ManualSwitch m("0110");
  CHECK(m.n_chunks() == 4);
  CHECK(codes_string(m.codes(4)) == "0110");
  CHECK_THROWS_WITH_AS((void)m.codes(5), "ManualSwitch: 4 codes were given, but 5 chunks are asked for", value_error);
  CHECK_THROWS_WITH_AS((void)ManualSwitch("0120"), doctest::Contains("character 3 is '2'"), value_error);
  CHECK_THROWS_AS((void)ManualSwitch(std::vector<int>{0, 1, -1}), value_error);
  CHECK(ManualSwitch(std::vector<int>{1, 0}).codes(2) == std::vector<int>{1, 0});

  CHECK(codes_string(ConstantSwitch(0).codes(3)) == "000");
  CHECK(codes_string(ConstantSwitch(1).codes(3)) == "111");
  CHECK_THROWS_AS((void)ConstantSwitch(2), value_error);

  CHECK(codes_string(BernoulliSwitch(0.0, 7).codes(50)) == std::string(50, '0'));
  CHECK(codes_string(BernoulliSwitch(1.0, 7).codes(50)) == std::string(50, '1'));
  const BernoulliSwitch b(0.3, 42);
  const auto long_codes = b.codes(20000);
  CHECK(b.codes(20000) == long_codes);  // the same seed, the same codes
  const auto short_codes = b.codes(100);
  CHECK(std::equal(short_codes.begin(), short_codes.end(), long_codes.begin()));  // a prefix
  CHECK(BernoulliSwitch(0.3, 43).codes(100) != short_codes);
  // The rate: 0.3 +- 0.015 (4.6 standard deviations of a mean of 20000 draws, sd = sqrt(0.21 / 20000) = 0.0032).
  double ones = 0;
  for (int v : long_codes) ones += v;
  CHECK(ones / 20000 == doctest::Approx(0.3).epsilon(0.05));
  // The first codes of seed 42 by the definition: uniform01() of freemo::Rng(42) below 0.3.
  Rng rng(42);
  for (std::size_t i = 0; i < 20; ++i) CHECK(short_codes[i] == (rng.uniform01() < 0.3 ? 1 : 0));
  for (double p : {-0.1, 1.1, std::nan("")}) CHECK_THROWS_AS((void)BernoulliSwitch(p), value_error);
}

namespace {

/// Digital silence with 20 ms white-noise bursts starting at the given times (seconds), at 16 kHz.
template <class T>
std::vector<T> bursts(double seconds, const std::vector<double>& starts) {
  std::vector<T> x(std::size_t(seconds * 16000), T(0));
  Rng rng(5);
  for (double s : starts)
    for (std::size_t i = 0; i < 320; ++i) x[std::size_t(s * 16000) + i] = T(0.5 * rng.uniform(-1, 1));
  return x;
}

}  // namespace

TEST_CASE_TEMPLATE("ProsodySwitch: onset density on bursts at known times", T, float, double) {
  // 3.7 s (n = 4): chunk 0 one burst, chunk 1 four, chunk 2 three, chunk 3 none (one at 3.56 s rounds to 4 >= n:
  // the last chunk, so chunk 3 has one). Counts 1, 4, 3, 1; median (1 + 3) / 2 = 2 -> codes 0110.
  const std::vector<double> starts = {0.2, 0.6, 0.85, 1.1, 1.3, 1.7, 1.95, 2.3, 3.56};
  const auto x = bursts<T>(3.7, starts);
  const ProsodySwitch<T> p(std::span<const T>(x), 16000);
  CHECK(p.n_chunks() == 4);
  REQUIRE(p.onset_times().size() == starts.size());
  for (std::size_t i = 0; i < starts.size(); ++i) CHECK(std::abs(p.onset_times()[i] - starts[i]) <= 0.021);
  CHECK(p.onset_counts(4) == std::vector<std::size_t>{1, 4, 3, 1});
  CHECK(codes_string(p.codes()) == "0110");
  // n = 2: counts 1 + 4 = 5 (chunks 0: t < 0.5; 1: the rest, t >= 1.5 rounds to >= 2) -> 1, 8: median 4.5 -> "01".
  CHECK(p.onset_counts(2) == std::vector<std::size_t>{1, 8});
  CHECK(codes_string(p.codes(2)) == "01");
  CHECK(p.codes(0).empty());

  // Silence: no onsets; min_onsets keeps every chunk at 0 (the median alone would mark them all).
  const std::vector<T> silence(16000 * 2, T(0));
  const ProsodySwitch<T> s(std::span<const T>(silence), 16000);
  CHECK(codes_string(s.codes()) == "00");
  ProsodySwitchOptions o;
  o.min_onsets = 0;
  CHECK_THROWS_AS((void)ProsodySwitch<T>(std::span<const T>(silence), 16000, o), value_error);
  CHECK_THROWS_AS((void)ProsodySwitch<T>(std::span<const T>(silence), 0), value_error);
}

TEST_CASE("ProsodySwitch: the speech fixture") {
  const audio::Audio a = audio::read_audio(audio_fixtures / "speech_a.wav");
  const ProsodySwitch<float> p(a);
  CHECK(p.n_chunks() == 3);
  const auto counts = p.onset_counts(3);
  CHECK(counts[0] + counts[1] + counts[2] == p.onset_times().size());
  CHECK(p.onset_times().size() >= 8);  // nine syllables in 2.5 s of speech
  // The rule written out once more from the counts.
  std::vector<std::size_t> sorted = counts;
  std::sort(sorted.begin(), sorted.end());
  for (std::size_t i = 0; i < 3; ++i) CHECK(p.codes()[i] == (counts[i] >= std::max<std::size_t>(sorted[1], 1)));
  MESSAGE("speech_a.wav: onsets per chunk " << counts[0] << " " << counts[1] << " " << counts[2] << ", codes "
                                            << codes_string(p.codes()));
}

TEST_CASE("ProsodySwitch with a rate: the chunks with the most onsets") {
  const audio::Audio a = audio::read_audio(audio_fixtures / "speech_a.wav");
  const auto counts = ProsodySwitch<float>(a).onset_counts(3);
  REQUIRE(counts[0] != counts[1]);
  REQUIRE(counts[1] != counts[2]);
  REQUIRE(counts[0] != counts[2]);
  // By hand from the counts: the most onsets first.
  std::vector<std::size_t> order{0, 1, 2};
  std::sort(order.begin(), order.end(), [&](std::size_t x, std::size_t y) { return counts[x] > counts[y]; });
  for (const auto& [rate, marked] : {std::pair{0.2, 1}, {0.5, 2}, {2.0 / 3, 2}, {1.0, 3}}) {
    ProsodySwitchOptions o;
    o.rate = rate;
    const auto c = ProsodySwitch<float>(a, o).codes(3);
    for (std::size_t k = 0; k < 3; ++k) CHECK(c[order[k]] == (int(k) < marked ? 1 : 0));
  }
  ProsodySwitchOptions tiny;
  tiny.rate = 0.1;  // round(0.3) = 0 chunks
  CHECK(codes_string(ProsodySwitch<float>(a, tiny).codes(3)) == "000");
  ProsodySwitchOptions bad;
  bad.rate = 1.5;
  CHECK_THROWS_AS(ProsodySwitch<float>(a, bad), value_error);
  bad.rate = -0.1;
  CHECK_THROWS_AS(ProsodySwitch<float>(a, bad), value_error);
}

TEST_CASE("ProsodySwitch against KeywordSwitch on the TED clips (real data; docs/switch.md)") {
  const fs::path dir = freemo::test::data_dir() / "ted" / "audio";
  if (!fs::exists(dir)) {
    MESSAGE("skipped: real data not found at " << dir.string() << " (set FREEMO_DATA to the real-data folder: docs/data.md)");
    return;
  }
  SwitchAgreement pooled_prosody, pooled_zero, pooled_one;
  double pooled_bernoulli = 0;
  std::size_t pooled_chunks = 0;
  for (const TedClip& c : ted_clips) {
    const KeywordSwitch k = KeywordSwitch::from_file(dir / (std::string(c.name) + ".TextGrid"));
    const audio::Audio a = audio::read_audio(dir / (std::string(c.name) + ".wav"));
    const ProsodySwitch<float> p(a);
    REQUIRE(p.n_chunks() == k.n_chunks());
    const std::size_t n = k.n_chunks();
    const auto ref = k.codes(n);
    const auto pa = agree(ref, p.codes(n)), z = agree(ref, ConstantSwitch(0).codes(n)),
               o = agree(ref, ConstantSwitch(1).codes(n));
    double rate = 0;
    for (int v : ref) rate += v;
    rate /= double(n);
    double bern = 0;  // Bernoulli at the clip's keyword rate, mean agreement over 200 seeds
    for (std::uint64_t seed = 0; seed < 200; ++seed)
      bern += agree(ref, BernoulliSwitch(rate, seed).codes(n)).agreement();
    bern /= 200;
    MESSAGE(std::string(c.name) << " (" << n << " chunks, keyword rate " << rate << "):\n  keyword "
                                << codes_string(ref) << "\n  prosody " << codes_string(p.codes(n))
                                << "\n  prosody agreement " << pa.agreement() << " precision " << pa.precision()
                                << " recall " << pa.recall() << "; all-0 " << z.agreement() << ", all-1 "
                                << o.agreement() << " (precision " << o.precision() << "), Bernoulli(" << rate << ") "
                                << bern);
    for (auto [sum, x] : {std::pair{&pooled_prosody, pa}, std::pair{&pooled_zero, z}, std::pair{&pooled_one, o}}) {
      sum->chunks += x.chunks, sum->same += x.same, sum->true_positive += x.true_positive;
      sum->predicted_ones += x.predicted_ones, sum->reference_ones += x.reference_ones;
    }
    pooled_bernoulli += bern * double(n);
    pooled_chunks += n;
    // Per clip: better than the best constant code.
    CHECK(pa.agreement() > std::max(z.agreement(), o.agreement()));
  }
  pooled_bernoulli /= double(pooled_chunks);
  MESSAGE("pooled over " << pooled_chunks << " chunks: prosody agreement " << pooled_prosody.agreement()
                         << " precision " << pooled_prosody.precision() << " recall " << pooled_prosody.recall()
                         << "; all-0 " << pooled_zero.agreement() << ", all-1 " << pooled_one.agreement()
                         << ", Bernoulli at the keyword rate " << pooled_bernoulli);
  // docs/switch.md states 0.72 pooled; the check allows a chunk or two of difference across builds.
  CHECK(pooled_prosody.agreement() >= 0.68);
  CHECK(pooled_prosody.agreement() > pooled_one.agreement() + 0.1);
  CHECK(pooled_prosody.agreement() > pooled_bernoulli + 0.1);
}

TEST_CASE("switch detectors: one const detector used from several threads") {
  const audio::Audio a = audio::read_audio(audio_fixtures / "speech_a.wav");
  const ProsodySwitch<float> p(a);
  const KeywordSwitch k = KeywordSwitch::from_file(tg_fixtures / "switch_rules.TextGrid");
  const BernoulliSwitch b(0.5, 3);
  const auto p0 = p.codes(), k0 = k.codes(), b0 = b.codes(1000);
  std::vector<int> ok(4, 0);
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t)
    threads.emplace_back([&, t] {
      bool good = true;
      for (int r = 0; r < 50; ++r) good = good && p.codes() == p0 && k.codes() == k0 && b.codes(1000) == b0;
      ok[std::size_t(t)] = good;
    });
  for (auto& th : threads) th.join();
  for (int v : ok) CHECK(v == 1);
}

}  // namespace test_switch
