// The Praat TextGrid reader: hand-written long/short/UTF-8/UTF-16 fixtures with known contents, every malformed
// fixture rejected with the right line and reason, and (when the real data is present) the three TED TextGrids,
// checked against their WAV durations and against the official keyword switch codes
// (TheTempAccount/Co-Speech-Motion-Generation b721f97, src/nets/utils.py `parse_audio`), with that rule written out
// in this test.
#include <doctest/doctest.h>

#include "test_support.hpp"

#include <cfenv>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <set>
#include <sndfile.h>
#include <string>
#include <vector>

#include "freemo/text/textgrid.hpp"

// Everything below is in its own namespace: tests/CMakeLists.txt compiles this file together with others as
// one translation unit, where file-local names of different files must not meet.
namespace test_textgrid {

using namespace freemo;
using namespace freemo::text;
namespace fs = std::filesystem;

namespace {

const fs::path repo_root = freemo::test::source_dir();
const fs::path fixtures = repo_root / "tests" / "fixtures" / "textgrid";

/// The contents every well-formed fixture holds (long.TextGrid written in each encoding and form).
void check_fixture_contents(const TextGrid& g) {
  CHECK(g.xmin == 0.0);
  CHECK(g.xmax == 2.5);
  REQUIRE(g.tiers.size() == 2);
  const Tier& w = g.tiers[0];
  CHECK(w.kind == TierKind::interval);
  CHECK(w.name == "words");
  CHECK(w.xmin == 0.0);
  CHECK(w.xmax == 2.5);
  REQUIRE(w.intervals.size() == 5);
  CHECK(w.points.empty());
  const double bounds[6] = {0, 0.49, 1.5, 1.75, 2.1, 2.5};
  const char* texts[5] = {"", "and", "say \"hi\"", "caf\xC3\xA9 \xF0\x9D\x84\x9E", "two\nlines"};
  for (std::size_t i = 0; i < 5; ++i) {
    INFO("interval " << i);
    CHECK(w.intervals[i].xmin == bounds[i]);
    CHECK(w.intervals[i].xmax == bounds[i + 1]);
    CHECK(w.intervals[i].text == texts[i]);
  }
  const Tier& e = g.tiers[1];
  CHECK(e.kind == TierKind::point);
  CHECK(e.name == "events");
  REQUIRE(e.points.size() == 2);
  CHECK(e.intervals.empty());
  CHECK(e.points[0].time == 0.25);
  CHECK(e.points[0].mark == "click");
  CHECK(e.points[1].time == 1.125);
  CHECK(e.points[1].mark == "");
  CHECK(&g.tier("events") == &e);
  CHECK(g.find_tier("phones") == nullptr);
  CHECK_THROWS_AS((void)g.tier("phones"), value_error);
}

/// The message of the format_error that reading `name` throws ("" when it does not throw one).
std::string error_of(const std::string& name) {
  try {
    (void)read_textgrid(fixtures / name);
  } catch (const format_error& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST_CASE("TextGrid: long and short text formats, UTF-8 with and without BOM, UTF-16 LE/BE") {
  for (const char* name : {"long.TextGrid", "short.TextGrid", "long_utf8_bom.TextGrid", "long_utf16le.TextGrid",
                           "short_utf16be.TextGrid"}) {
    INFO(name);
    const TextGrid g = read_textgrid(fixtures / name);
    CHECK(g.long_format == (std::string(name).rfind("long", 0) == 0));
    check_fixture_contents(g);
  }
}

TEST_CASE("TextGrid: no tiers, and parsing from memory") {
  const TextGrid g = read_textgrid(fixtures / "no_tiers.TextGrid");
  CHECK(g.tiers.empty());
  CHECK(g.xmax == 1.0);
  const TextGrid m = parse_textgrid(
      "File type = \"ooTextFile\"\nObject class = \"TextGrid\"\n0 3 <exists> 1 \"IntervalTier\" \"w\" 0 3 1 0 3 \"x\"\n");
  REQUIRE(m.tiers.size() == 1);
  CHECK(!m.long_format);
  CHECK(m.tiers[0].intervals[0].text == "x");
  CHECK(m.tiers[0].intervals[0].xmax == 3.0);
}

TEST_CASE("TextGrid: malformed files name the file, the line and the reason") {
  struct Case {
    const char* file;
    const char* line;  // ":<line>:" expected in the message
    const char* reason;
  };
  const Case cases[] = {
      {"bad_count_too_many.TextGrid", ":37:",
       "expected interval 6 of 6 of tier 1 ('words'): xmin (a number), found a quoted string \"TextTier\""},
      {"bad_count_too_few.TextGrid", ":32:", "expected tier 2's class (a quoted string), found a number 2.1"},
      {"bad_number.TextGrid", ":21:", "xmax '1.5.0' is not a number"},
      {"overlap.TextGrid", ":24:", "interval 3 of 5 of tier 1 ('words'): starts before the previous interval ends"},
      {"wrong_label.TextGrid", ":20:", "labelled 'xmin', found label 'xmax'"},
      {"wrong_class.TextGrid", ":10:", "tier 1 has class \"Pitch\", not \"IntervalTier\" or \"TextTier\""},
      {"unterminated_string.TextGrid", ":31:", "string not closed before the end of the file"},
      {"truncated.TextGrid", ":22:", "the file ends where interval 3 of 5 of tier 1 ('words'): xmin should be"},
      {"xmax_before_xmin.TextGrid", ":4:", "the file's xmax is before its xmin"},
      {"not_a_textgrid.TextGrid", ":2:", "object class is \"Sound\", not \"TextGrid\""},
      {"binary.TextGrid", ":1:", "NUL bytes"},
      {"invalid_utf8.TextGrid", ":30:", "invalid UTF-8"},
      {"lone_surrogate_utf16.TextGrid", ":30:", "UTF-16 low surrogate without its high surrogate"},
      {"utf16_no_bom.TextGrid", ":1:", "UTF-16 without a byte-order mark"},
  };
  for (const Case& c : cases) {
    INFO(c.file);
    const std::string msg = error_of(c.file);
    INFO(msg);
    CHECK(msg.find((fixtures / c.file).string() + c.line) != std::string::npos);
    CHECK(msg.find(c.reason) != std::string::npos);
  }
  CHECK_THROWS_AS((void)read_textgrid(fixtures / "no_such_file.TextGrid"), io_error);
  CHECK_THROWS_WITH_AS((void)parse_textgrid("ooBinaryFile", "mem"), doctest::Contains("mem:1:"), format_error);
  CHECK_THROWS_WITH_AS((void)parse_textgrid("\"ooBinaryFile\"", "mem"),
                       doctest::Contains("Praat binary TextGrids are not supported"), format_error);
  CHECK_THROWS_WITH_AS((void)parse_textgrid("", "mem"), doctest::Contains("mem:1: not a valid TextGrid: the file ends"),
                       format_error);
  CHECK_THROWS_WITH_AS((void)parse_textgrid("\xFF\xFE\x41", "mem"), doctest::Contains("odd number of bytes"),
                       format_error);
  CHECK_THROWS_WITH_AS(
      (void)parse_textgrid("\"ooTextFile\" \"TextGrid\" 0 nan <exists> 0", "mem"),
      doctest::Contains("mem:1: not a valid TextGrid: the file's xmax 'nan' is not a finite number"), format_error);
  CHECK_THROWS_WITH_AS((void)parse_textgrid("\"ooTextFile\" \"TextGrid\" 0 1e999 <exists> 0", "mem"),
                       doctest::Contains("is not a number"), format_error);
  CHECK_THROWS_WITH_AS((void)parse_textgrid("\"ooTextFile\" \"TextGrid\" 0 1 <exists> -1", "mem"),
                       doctest::Contains("not a non-negative integer"), format_error);
}

namespace {

/// FreeMo's inference switch code (official b721f97 src/nets/utils.py `parse_audio`), written out here
/// from the description: one code per second, n = ceil(xmax); a word of tier 1 in the list sets
/// code[round(start)], or code[n-1] when round(start) or round(end) >= n; np.round rounds half to even.
std::string switch_code(const TextGrid& g) {
  static const std::set<std::string> words = {
      "but",  "as",      "to",   "that",     "with", "of",   "the",   "and",     "or",  "not",  "which",  "what",
      "this", "for",     "because", "if",    "so",   "just", "about", "like",    "by",  "how",  "from",   "whats",
      "now",  "very",    "also", "actually", "who",  "then", "well",  "where",   "even", "today", "between", "than",
      "when"};
  const auto n = static_cast<std::size_t>(std::ceil(g.xmax));
  std::string code(n, '0');
  REQUIRE(std::fegetround() == FE_TONEAREST);
  for (const Interval& iv : g.tiers.at(0).intervals) {
    if (!words.count(iv.text)) continue;
    const double s = std::nearbyint(iv.xmin), e = std::nearbyint(iv.xmax);
    if (s >= double(n) || e >= double(n)) code[n - 1] = '1';
    else code[static_cast<std::size_t>(s)] = '1';
  }
  return code;
}

double wav_duration(const fs::path& p) {
  SF_INFO info{};
  SNDFILE* f = sf_open(p.c_str(), SFM_READ, &info);
  REQUIRE(f != nullptr);
  sf_close(f);
  return double(info.frames) / double(info.samplerate);
}

}  // namespace

TEST_CASE("TextGrid: the three TED clips (real data) reproduce the official switch codes") {
  const fs::path dir = freemo::test::data_dir() / "ted" / "audio";
  if (!fs::exists(dir)) {
    MESSAGE("skipped: real data not found at " << dir.string() << " (set FREEMO_DATA to the real-data folder: docs/data.md)");
    return;
  }
  struct Clip {
    const char* name;
    const char* code;  // the official codes of these sample_audio clips (parse_audio at b721f97)
  };
  const Clip clips[] = {{"clip000028_tCAkv4ggPgI", "010111100110110000"},
                        {"clip000040_TWeBl1yQ1oI", "010110100011110111011100100010"},
                        {"clip000040_ozfGHONpdTA", "001000110111110011100"}};
  for (const Clip& c : clips) {
    INFO(c.name);
    const TextGrid g = read_textgrid(dir / (std::string(c.name) + ".TextGrid"));
    CHECK(g.long_format);
    REQUIRE(g.tiers.size() >= 1);
    const Tier& words = g.tiers[0];
    CHECK(words.name == "words");
    CHECK(words.kind == TierKind::interval);
    // Word count sanity: about 2-4 words per second of speech, every interval inside the file's domain.
    std::size_t n_words = 0;
    for (const auto& iv : words.intervals) {
      n_words += !iv.text.empty();
      CHECK(iv.xmin >= g.xmin);
      CHECK(iv.xmax <= g.xmax + 1e-9);
    }
    CHECK(n_words >= std::size_t(1.5 * g.xmax));
    CHECK(n_words <= std::size_t(5.0 * g.xmax));
    CHECK(words.intervals.front().xmin == 0.0);
    CHECK(words.intervals.back().xmax == doctest::Approx(g.xmax));
    // The alignment spans the recording: xmax within 50 ms of the WAV's duration.
    const double duration = wav_duration(dir / (std::string(c.name) + ".wav"));
    INFO("TextGrid xmax " << g.xmax << " s, WAV " << duration << " s");
    CHECK(std::abs(g.xmax - duration) < 0.05);
    CHECK(switch_code(g) == c.code);
  }
}

}  // namespace test_textgrid
