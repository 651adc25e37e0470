// Datasets (freemo/motion/dataset.hpp): manifests and their errors, seeded splits, folder scans, windows, labels,
// statistics, batches and epochs, on the project's fixtures (tests/fixtures/dataset, made by make_fixtures.py with
// numpy expectations; audio: the espeak-ng fixtures, whose psf_dev MFCC goldens are in tests/golden/mfcc).
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <set>
#include <string>
#include <unistd.h>
#include <vector>

#include "freemo/io/npy.hpp"
#include "freemo/motion/dataset.hpp"

#ifndef FREEMO_GOLDEN_DIR
#define FREEMO_GOLDEN_DIR "tests/golden"
#endif

// Everything below is in its own namespace: tests/CMakeLists.txt compiles this file together with others as
// one translation unit, where file-local names of different files must not meet.
namespace test_dataset {

using namespace freemo;
using namespace freemo::motion;
namespace fs = std::filesystem;

namespace {
const fs::path fixtures = fs::path(__FILE__).parent_path() / "fixtures" / "dataset";
const fs::path audio_fixtures = fs::path(__FILE__).parent_path() / "fixtures" / "audio";

fs::path temp_dir(const std::string& tag) {
  fs::path d = fs::temp_directory_path() / ("freemo-dataset-test-" + std::to_string(::getpid()) + "-" + tag);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

const Dataset<double>& fixture_dataset() {
  static const Dataset<double> d = Dataset<double>::load(load_manifest(fixtures / "manifest.txt"));
  return d;
}

std::string error_of(const fs::path& manifest) {
  try {
    load_manifest(manifest);
  } catch (const format_error& e) {
    return e.what();
  }
  return "(no format_error)";
}
}  // namespace

TEST_CASE("the fixture manifest: comments, blank lines, quotes, splits, speaker, paths relative to the manifest") {
  const Manifest m = load_manifest(fixtures / "manifest.txt");
  REQUIRE(m.clips.size() == 3);
  CHECK(m.clips[0].line == 4);
  CHECK(m.clips[0].split == Split::train);
  CHECK(m.clips[0].speaker == "Bill_Gates");
  CHECK(m.clips[0].key == "clip_a.npy");
  CHECK(fs::equivalent(m.clips[0].audio, audio_fixtures / "speech_a.wav"));
  CHECK(m.clips[1].split == Split::val);
  CHECK(m.clips[1].speaker.empty());
  CHECK(m.clips[2].split == Split::test);
  CHECK(fs::equivalent(m.clips[2].audio, audio_fixtures / "speech_b.wav"));  // the quoted path
  CHECK(m.where(m.clips[1]) == (fixtures / "manifest.txt").string() + ":5");
}

TEST_CASE("bad manifests are format errors naming the file, the line and the reason") {
  struct Case {
    const char* file;
    const char* expected;
  };
  const Case cases[] = {
      {"bad_one_column.txt", ":4: expected '<audio file> <motion file> [train|val|test] [speaker=<name>]', found 1"},
      {"bad_too_many.txt", ":1: expected at most 4 columns"},
      {"bad_split.txt", ":2: unknown split 'Training' in column 3"},
      {"bad_two_splits.txt", ":1: two split words"},
      {"bad_missing_audio.txt", ":2: audio file '../audio/no_such.wav' does not exist"},
      {"bad_missing_motion.txt", ":4: motion file 'clip_z.npy' does not exist"},
      {"bad_duplicate.txt", ":2: motion file './clip_a.npy' is already the clip of line 1"},
      {"bad_quote.txt", ":1: unterminated quoted path"},
      {"bad_empty.txt", "lists no clips"},
  };
  for (const Case& c : cases) {
    CAPTURE(c.file);
    const std::string what = error_of(fixtures / c.file);
    CAPTURE(what);
    CHECK(what.find(c.expected) != std::string::npos);
    CHECK(what.find(c.file) != std::string::npos);
  }
  CHECK_THROWS_AS(load_manifest(fixtures / "no_such_manifest.txt"), io_error);
}

TEST_CASE("manifest text edge cases") {
  ManifestOptions no_check;
  no_check.check_files = false;
  // CRLF line ends, a BOM, tabs, a comment right after a quoted path, no final newline.
  const Manifest m = parse_manifest("\xEF\xBB\xBF" "a.wav\tm1.npy\r\nb.wav \"m 3.npy\"# x\r\n"
                                    "\"my dir/b c.wav\" m2.npy val",
                                    "/data", "inline", no_check);
  REQUIRE(m.clips.size() == 3);
  CHECK(m.clips[0].audio == fs::path("/data/a.wav"));
  CHECK(m.clips[0].motion == fs::path("/data/m1.npy"));
  CHECK(m.clips[1].motion == fs::path("/data/m 3.npy"));
  CHECK(m.clips[2].audio == fs::path("/data/my dir/b c.wav"));
  CHECK(m.clips[2].line == 3);
  // A quoted path and a comment leave one column: an error.
  CHECK_THROWS_WITH_AS(parse_manifest("a.wav m.npy\n\"b c.wav\"# x\n", "/d", "inline", no_check),
                       doctest::Contains("inline:2: expected"), format_error);
  CHECK_THROWS_WITH_AS(parse_manifest("a.wav m\"x.npy\n", "/d", "inline", no_check),
                       doctest::Contains("inline:1: a quote inside a path"), format_error);
  CHECK_THROWS_WITH_AS(parse_manifest("a.wav \"\" \n", "/d", "inline", no_check), doctest::Contains("empty quoted"),
                       format_error);
  CHECK_THROWS_WITH_AS(parse_manifest(std::string("a.wav m.npy\n\0\n", 14), "/d", "inline", no_check),
                       doctest::Contains("NUL"), format_error);
  CHECK_THROWS_WITH_AS(parse_manifest("a.wav m.npy speaker=\n", "/d", "inline", no_check),
                       doctest::Contains("empty speaker"), format_error);
  CHECK_THROWS_AS(parse_manifest("a.wav m.npy speaker=a speaker=b\n", "/d", "inline", no_check), format_error);
  // Absolute paths are kept.
  const Manifest abs = parse_manifest("/x/a.wav /y/m.npy test speaker=S\n", "/d", "inline", no_check);
  CHECK(abs.clips[0].audio == fs::path("/x/a.wav"));
  CHECK(abs.clips[0].split == Split::test);
  CHECK(abs.clips[0].speaker == "S");
  // Random bytes never crash the parser: they parse or throw format_error.
  Rng rng(7);
  for (int trial = 0; trial < 300; ++trial) {
    std::string s(static_cast<std::size_t>(uniform_index(rng, 80)), ' ');
    const char alphabet[] = "ab.wv/ \t\n\r#\"=trainvalspeker\x01\xff";
    for (auto& ch : s) ch = alphabet[uniform_index(rng, sizeof alphabet - 1)];
    try {
      parse_manifest(s, "/d", "fuzz", no_check);
    } catch (const format_error&) {
    }
  }
}

TEST_CASE("splits: written ones kept, missing ones drawn by seed, stably and at the configured fractions") {
  ManifestOptions no_check;
  no_check.check_files = false;
  std::string text;
  for (int i = 0; i < 2000; ++i) text += "a" + std::to_string(i) + ".wav m" + std::to_string(i) + ".npy\n";
  text += "x.wav fixed.npy val\n";
  const Manifest m = parse_manifest(text, "/d", "many", no_check);
  const std::vector<Split> s = assign_splits(m);
  REQUIRE(s.size() == 2001);
  CHECK(s.back() == Split::val);
  int count[3] = {0, 0, 0};
  for (int i = 0; i < 2000; ++i) ++count[static_cast<int>(s[static_cast<std::size_t>(i)])];
  MESSAGE("drawn splits of 2000 clips (0.8/0.1/0.1): " << count[0] << " / " << count[1] << " / " << count[2]);
  CHECK(std::abs(count[0] - 1600) < 90);  // binomial sd 18; 5 sd
  CHECK(std::abs(count[1] - 200) < 70);
  CHECK(std::abs(count[2] - 200) < 70);
  // The same seed gives the same draw; a clip keeps its split whatever the other clips are.
  CHECK(assign_splits(m) == s);
  const Manifest one = parse_manifest("q.wav m17.npy\n", "/elsewhere", "one", no_check);
  CHECK(assign_splits(one)[0] == s[17]);
  // Another seed changes some draws; other fractions are followed.
  SplitOptions other;
  other.seed = 2;
  const auto s2 = assign_splits(m, other);
  CHECK(std::count_if(s2.begin(), s2.end() - 1, [&, i = 0](Split x) mutable { return x != s[i++]; }) > 100);
  SplitOptions all_test;
  all_test.train = 0;
  all_test.val = 0;
  all_test.test = 1;
  const auto s3 = assign_splits(m, all_test);
  CHECK(std::count(s3.begin(), s3.end(), Split::test) == 2000);
  SplitOptions bad;
  bad.train = 0.5;
  CHECK_THROWS_AS(assign_splits(m, bad), value_error);
  CHECK(parse_split("val") == Split::val);
  CHECK_FALSE(parse_split("Val"));
  CHECK(std::string(split_name(Split::test)) == "test");
}

TEST_CASE("a folder of pairs matched by stem") {
  const fs::path d = temp_dir("scan");
  fs::copy_file(audio_fixtures / "speech_a.wav", d / "talk1.wav");
  fs::copy_file(fixtures / "clip_a.npy", d / "talk1.npy");
  fs::copy_file(audio_fixtures / "speech_b.wav", d / "talk0.WAV");
  fs::copy_file(fixtures / "clip_b.npy", d / "talk0.npy");
  fs::create_directory(d / "unrelated_folder");
  const Manifest m = load_manifest(d);
  REQUIRE(m.clips.size() == 2);
  CHECK(m.clips[0].key == "talk0.npy");  // sorted by stem
  CHECK(m.clips[1].audio.filename() == "talk1.wav");
  CHECK(m.clips[0].line == 0);
  CHECK_FALSE(m.clips[0].split);
  fs::copy_file(fixtures / "clip_c.npy", d / "lonely.npy");
  CHECK_THROWS_WITH_AS(load_manifest(d), doctest::Contains("'lonely.npy' has no audio file"), format_error);
  fs::remove(d / "lonely.npy");
  fs::copy_file(fixtures / "clip_c.npy", d / "talk1.csv");
  CHECK_THROWS_WITH_AS(load_manifest(d), doctest::Contains("stem 'talk1' has 1 audio and 2 motion"), format_error);
  fs::remove(d / "talk1.csv");
  fs::copy_file(audio_fixtures / "speech_b.wav", d / "alone.wav");
  CHECK_THROWS_WITH_AS(load_manifest(d), doctest::Contains("'alone.wav' has no motion file"), format_error);
  fs::remove_all(d);
  const fs::path empty = temp_dir("empty");
  CHECK_THROWS_AS(load_manifest(empty), format_error);
  fs::remove_all(empty);
}

TEST_CASE("clips are localised as the official loader does (numpy expectations)") {
  const Dataset<double>& d = fixture_dataset();
  REQUIRE(d.clips().size() == 3);
  const char* names[3] = {"clip_a", "clip_b", "clip_c"};
  for (std::size_t i = 0; i < 3; ++i) {
    CAPTURE(names[i]);
    const Clip<double>& c = d.clips()[i];
    const double scale = io::load_npy<double>(fixtures / "expected" / (std::string(names[i]) + "_scale.npy"))(0);
    CHECK(c.scale == doctest::Approx(scale).epsilon(1e-13));
    // Independently: (raw - raw neck) / scale, from the file itself.
    const Tensor<double> raw = io::load_npy<double>(fixtures / (std::string(names[i]) + ".npy"));
    REQUIRE(c.frames.shape() == raw.shape());
    double err = 0;
    for (std::size_t t = 0; t < raw.shape()[0]; ++t)
      for (std::size_t j = 0; j < 108; ++j)
        err = std::max(err, std::abs(c.frames(t, j) - (raw(t, j) - raw(t, 2 + j % 2)) / scale));
    CHECK(err < 1e-12);
    for (std::size_t k = 0; k < c.confidence.size(); ++k) REQUIRE(c.confidence.data()[k] == 1.0);  // .npy: none
    CHECK(c.features.shape()[1] == 64);  // psf_dev
  }
  CHECK(d.clips()[0].speaker == "Bill_Gates");
  CHECK(d.clips()[0].features.shape()[0] == 70);
  CHECK(d.clips()[1].features.shape()[0] == 50);
}

TEST_CASE("windows, labels and statistics match the numpy expectations") {
  const Dataset<double>& d = fixture_dataset();
  // Starts in [0, N - 51): 29, 9 and 69; clip_c's starts from 25 on have no audio row for M_i (speech_b: 50 rows).
  CHECK(d.windows(Split::train).size() == 29);
  CHECK(d.windows(Split::val).size() == 9);
  CHECK(d.windows(Split::test).size() == 25);
  CHECK(d.dropped_windows() == 44);
  const char* names[3] = {"clip_a", "clip_b", "clip_c"};
  const Split splits[3] = {Split::train, Split::val, Split::test};
  for (std::size_t i = 0; i < 3; ++i) {
    CAPTURE(names[i]);
    const Tensor<double> expected =
        io::load_npy<double>(fixtures / "expected" / (std::string(names[i]) + "_labels.npy"));
    const auto w = d.windows(splits[i]);
    int counts[3] = {0, 0, 0};
    for (std::size_t k = 0; k < w.size(); ++k) {
      CHECK(w[k].clip == i);
      CHECK(w[k].start == k);
      CHECK(w[k].label == static_cast<int>(expected(k)));
      ++counts[w[k].label + 1];
    }
    MESSAGE(std::string(names[i]) << " labels -1/0/1: " << counts[0] << " / " << counts[1] << " / " << counts[2]);
    CHECK(d.windows(splits[i], 1).size() == static_cast<std::size_t>(counts[2]));
    CHECK(d.windows(splits[i], 0).size() == static_cast<std::size_t>(counts[1]));
  }
  CHECK(d.windows(Split::train, 1).size() > 0);
  CHECK(d.windows(Split::train, 0).size() > 0);
  CHECK_THROWS_AS((void)d.windows(Split::train, -1), value_error);
  // Statistics: global x / y over every frame of the training clip (official "new").
  const Tensor<double> g = io::load_npy<double>(fixtures / "expected" / "stats_global.npy");
  CHECK(d.stats().method == NormMethod::global_xy);
  for (std::size_t j = 0; j < 108; ++j) {
    REQUIRE(d.stats().mean(j) == doctest::Approx(g(0, j)).epsilon(1e-12));
    REQUIRE(d.stats().stddev(j) == doctest::Approx(g(1, j)).epsilon(1e-12));
  }
  // Per-dimension ("old"), with the neck's zero std -> 1e-9.
  DatasetOptions o;
  o.norm = NormMethod::per_dim;
  const auto p = Dataset<double>::load(load_manifest(fixtures / "manifest.txt"), o);
  const Tensor<double> e = io::load_npy<double>(fixtures / "expected" / "stats_per_dim.npy");
  for (std::size_t j = 0; j < 108; ++j) {
    REQUIRE(p.stats().mean(j) == doctest::Approx(e(0, j)).epsilon(1e-12).scale(1e-9));
    REQUIRE(p.stats().stddev(j) == doctest::Approx(e(1, j)).epsilon(1e-12));
  }
  CHECK(p.stats().stddev(2) == 1e-9);  // neck x
}

TEST_CASE("batches: FreeMo's (B, 108, T) layout, normalised poses, rhythm target, audio chunks") {
  const Dataset<double>& d = fixture_dataset();
  const Tensor<double> gold_a = io::load_npy<double>(fs::path(FREEMO_GOLDEN_DIR) / "mfcc" / "speech_a.psf_dev.npy");
  const Tensor<double> gold_b = io::load_npy<double>(fs::path(FREEMO_GOLDEN_DIR) / "mfcc" / "speech_b.psf_dev.npy");
  REQUIRE(gold_a.shape()[0] == 70);
  Batch<double> b;
  const std::vector<WindowRef> refs{d.windows(Split::train)[3], d.windows(Split::train)[28], d.windows(Split::val)[8]};
  d.fill(refs, b);
  REQUIRE(b.size() == 3);
  CHECK(b.poses.shape() == std::vector<std::size_t>{3, 108, 25});
  CHECK(b.pre_poses.shape() == std::vector<std::size_t>{3, 108, 25});
  CHECK(b.conf.shape() == std::vector<std::size_t>{3, 108, 25});
  CHECK(b.audio.shape() == std::vector<std::size_t>{3, 64, 25});
  CHECK(d.audio_rows() == 25);
  const auto& s = d.stats();
  for (std::size_t k = 0; k < 3; ++k) {
    const Clip<double>& c = d.clips()[refs[k].clip];
    const std::size_t st = refs[k].start;
    CHECK(b.labels[k] == refs[k].label);
    for (std::size_t j = 0; j < 108; ++j) {
      double mean = 0;
      for (std::size_t t = 0; t < 25; ++t) {
        REQUIRE(b.pre_poses(k, j, t) == doctest::Approx((c.frames(st + t, j) - s.mean(j)) / s.stddev(j)));
        REQUIRE(b.poses(k, j, t) == doctest::Approx((c.frames(st + 25 + t, j) - s.mean(j)) / s.stddev(j)));
        mean += b.poses(k, j, t) / 25;
      }
      for (std::size_t t = 0; t < 25; ++t)
        REQUIRE(std::abs(b.rhythm_target(k, j, t) - (b.poses(k, j, t) - mean)) < 1e-12);
    }
  }
  // Audio = python_speech_features' psf_dev rows of M_i's frames [s + 25, s + 50).
  auto check_rows = [&](std::size_t k, const Tensor<double>& gold, std::size_t row, std::size_t gold_row) {
    for (std::size_t q = 0; q < 64; ++q)
      REQUIRE(b.audio(k, q, row) == doctest::Approx(gold(gold_row, q)).epsilon(1e-6).scale(1.0));
  };
  for (std::size_t r = 0; r < 25; ++r) check_rows(0, gold_a, r, 3 + 25 + r);
  // clip_a window 28: rows [53, 78) of 70: 17 rows, then numpy 'reflect' (68, 67, ...).
  for (std::size_t r = 0; r < 17; ++r) check_rows(1, gold_a, r, 53 + r);
  for (std::size_t r = 17; r < 25; ++r) check_rows(1, gold_a, r, 53 + 32 - r);
  // clip_b window 8: rows [33, 58) of 50: 17 rows, then 48, 47, ...
  for (std::size_t r = 0; r < 17; ++r) check_rows(2, gold_b, r, 33 + r);
  for (std::size_t r = 17; r < 25; ++r) check_rows(2, gold_b, r, 33 + 32 - r);
  // The same batch again reuses the memory and gives the same values.
  Batch<double> again;
  d.fill(refs, again);
  d.fill(refs, again);
  CHECK(again.audio == b.audio);
  CHECK(again.poses == b.poses);
  // Zero padding instead of reflection.
  DatasetOptions zo;
  zo.pad = audio::ChunkPadding::zeros;
  const auto dz = Dataset<double>::load(load_manifest(fixtures / "manifest.txt"), zo);
  Batch<double> bz;
  dz.fill(std::vector<WindowRef>{dz.windows(Split::val)[8]}, bz);
  CHECK(bz.audio(0, 5, 16) == b.audio(2, 5, 16));
  CHECK(bz.audio(0, 5, 17) == 0.0);
  // A window that does not belong to the dataset is refused.
  CHECK_THROWS_AS(d.fill(std::vector<WindowRef>{WindowRef{9, 0, 0}}, b), value_error);
  CHECK_THROWS_AS(d.fill(std::vector<WindowRef>{WindowRef{1, 40, 0}}, b), value_error);
}

TEST_CASE("epochs: shuffled c = 1 and c = 0 batches, zipped, remainder dropped, seeded") {
  const Dataset<double>& d = fixture_dataset();
  const std::size_t nt = d.windows(Split::train, 1).size(), nz = d.windows(Split::train, 0).size();
  Rng rng(1);
  const EpochPlan p = plan_epoch(d, Split::train, 4, rng);
  CHECK(p.steps() == std::min(nt, nz) / 4);
  REQUIRE(p.steps() >= 1);
  std::set<std::uint32_t> seen;
  for (std::size_t k = 0; k < p.steps(); ++k) {
    for (const WindowRef& w : p.trans_batch(k)) {
      CHECK(w.label == 1);
      CHECK(seen.insert(w.start).second);  // no window twice in an epoch
    }
    for (const WindowRef& w : p.zero_batch(k)) CHECK(w.label == 0);
    Batch<float> unused;
    (void)unused;
  }
  CHECK_THROWS_AS((void)p.trans_batch(p.steps()), value_error);
  Rng same(1), other(2);
  const EpochPlan q = plan_epoch(d, Split::train, 4, same), r = plan_epoch(d, Split::train, 4, other);
  auto starts = [](const std::vector<WindowRef>& v) {
    std::vector<std::uint32_t> s;
    for (const auto& w : v) s.push_back(w.start);
    return s;
  };
  CHECK(starts(q.trans) == starts(p.trans));
  CHECK(starts(r.trans) != starts(p.trans));
  auto sorted = starts(r.trans);
  std::sort(sorted.begin(), sorted.end());
  auto all = starts(std::vector<WindowRef>(d.windows(Split::train, 1).begin(), d.windows(Split::train, 1).end()));
  CHECK(sorted == all);  // a permutation
  CHECK_THROWS_AS(plan_epoch(d, Split::train, 0, rng), value_error);
  CHECK(plan_epoch(d, Split::val, 4, rng).steps() == 0);  // clip_b has no c = 1 window
}

TEST_CASE("options: stride, range, given statistics, no localisation, the paper model's features, float") {
  const Manifest m = load_manifest(fixtures / "manifest.txt");
  DatasetOptions o;
  o.stride = 5;
  o.official_range = false;  // starts <= N - 50
  const auto d = Dataset<double>::load(m, o);
  CHECK(d.windows(Split::train).size() == 7);  // 0, 5, ..., 30 (N = 80)
  CHECK(d.windows(Split::train).back().start == 30);
  // Statistics given (e.g. from a checkpoint) are used as they are.
  NormStats<double> given;
  given.mean = Tensor<double>::from_shape({108});
  given.stddev = Tensor<double>::from_shape({108});
  given.mean.fill(0.5);
  given.stddev.fill(2.0);
  o = {};
  o.stats = given;
  const auto g = Dataset<double>::load(m, o);
  CHECK(g.stats().mean(7) == 0.5);
  Batch<double> b;
  g.fill(std::vector<WindowRef>{g.windows(Split::val)[0]}, b);
  CHECK(b.poses(0, 3, 0) == doctest::Approx((g.clips()[1].frames(25, 3) - 0.5) / 2.0));
  NormStats<double> wrong = given;
  wrong.mean = Tensor<double>::from_shape({4});
  wrong.stddev = Tensor<double>::from_shape({4});
  wrong.stddev.fill(1);
  wrong.mean.fill(0);
  o.stats = wrong;
  CHECK_THROWS_AS(Dataset<double>::load(m, o), shape_error);
  // No localisation: the frames stay in pixels.
  o = {};
  o.localize = false;
  const auto raw = Dataset<double>::load(m, o);
  CHECK(raw.clips()[0].scale == 1.0);
  CHECK(raw.clips()[0].frames(0, 2) == doctest::Approx(io::load_npy<double>(fixtures / "clip_a.npy")(0, 2)));
  // The paper model's features: 13 coefficients, 4 rows per motion frame, 100 per chunk.
  o = {};
  o.features = audio::MfccOptions::psf_paper();
  const auto paper = Dataset<float>::load(m, o);
  CHECK(paper.audio_rows() == 100);
  CHECK(paper.feature_coefficients() == 13);
  Batch<float> pb;
  const Tensor<double> gold = io::load_npy<double>(fs::path(FREEMO_GOLDEN_DIR) / "mfcc" / "speech_a.psf_paper.npy");
  paper.fill(std::vector<WindowRef>{paper.windows(Split::train)[2]}, pb);
  CHECK(pb.audio.shape() == std::vector<std::size_t>{1, 13, 100});
  for (std::size_t r = 0; r < 100; ++r)
    REQUIRE(pb.audio(0, 4, r) == doctest::Approx(gold((2 + 25) * 4 + r, 4)).epsilon(1e-4).scale(1.0));
  // Labels per speaker, or one threshold set for all.
  o = {};
  AutoLabelOptions strict;
  strict.positive_threshold = 4;
  o.labels = strict;
  const auto s = Dataset<double>::load(m, o);
  CHECK(s.windows(Split::train, 1).size() <= fixture_dataset().windows(Split::train, 1).size());
  // Bad options.
  o = {};
  o.window = 0;
  CHECK_THROWS_AS(Dataset<double>::load(m, o), value_error);
  o = {};
  o.fps = 24;  // 25 psf_dev rows per second are not a whole number per frame
  CHECK_THROWS_AS(Dataset<double>::load(m, o), value_error);
}

TEST_CASE("clip loading errors name the manifest line") {
  const fs::path d = temp_dir("bad-clips");
  fs::copy_file(audio_fixtures / "speech_a.wav", d / "a.wav");
  io::save_npy(d / "wrong.npy", Tensor<float>::from_shape({80, 100}));
  Tensor<float> flat = Tensor<float>::from_shape({80, 108});
  flat.fill(3.0f);  // the nose at the neck's height: no scale
  io::save_npy(d / "flat.npy", flat);
  io::write_file_atomically(d / "m1.txt", "a.wav wrong.npy train\n");
  CHECK_THROWS_WITH(Dataset<double>::load(load_manifest(d / "m1.txt")), doctest::Contains("m1.txt:1: "));
  io::write_file_atomically(d / "m2.txt", "# x\na.wav flat.npy train\n");
  CHECK_THROWS_WITH_AS(Dataset<double>::load(load_manifest(d / "m2.txt")), doctest::Contains("m2.txt:2: "),
                       value_error);
  io::write_file_atomically(d / "noise.wav", "RIFF not really a wave file");
  fs::copy_file(fixtures / "clip_a.npy", d / "clip_a.npy");
  io::write_file_atomically(d / "m3.txt", "noise.wav clip_a.npy train\n");
  CHECK_THROWS_WITH_AS(Dataset<double>::load(load_manifest(d / "m3.txt")), doctest::Contains("m3.txt:1: "),
                       format_error);
  io::write_file_atomically(d / "m4.txt", "a.wav clip_a.npy val\n");
  CHECK_THROWS_WITH_AS(Dataset<double>::load(load_manifest(d / "m4.txt")), doctest::Contains("no training clip"),
                       value_error);
  CHECK(window_starts(51, 25, 1).empty());          // N - 2T - 1 = 0 starts
  CHECK(window_starts(52, 25, 1).size() == 1);
  CHECK(window_starts(50, 25, 1, false).size() == 1);
  CHECK_THROWS_AS(window_starts(80, 25, 0), value_error);
  fs::remove_all(d);
}

namespace {
/// A labeller of one's own, from the window's content (the first frame's x of point 4 plus the last frame's y); it
/// counts its calls.
struct ContentLabeller {
  mutable std::size_t calls = 0;
  /// -1, 0 or 1 from the thousandths of v (so windows get all three).
  static int rule(double v) { return static_cast<int>(((static_cast<long>(std::floor(v * 1000)) % 3) + 3) % 3) - 1; }
  int label(const Tensor<double>& window, const Clip<double>& clip, const DatasetOptions& options) const {
    REQUIRE(window.shape() == Shape{2 * options.window, clip.frames.shape()[1]});
    ++calls;
    return rule(window(0, 8) + window(2 * options.window - 1, 9));
  }
};
}  // namespace

TEST_CASE("a training labeller of one's own decides every window's label; auto_label is the default") {
  const ContentLabeller mine;
  const Dataset<double> d = Dataset<double>::load(load_manifest(fixtures / "manifest.txt"), {}, mine);
  CHECK(mine.calls == d.windows(Split::train).size() + d.windows(Split::val).size() + d.windows(Split::test).size());
  std::set<int> seen;
  for (const Split s : {Split::train, Split::val, Split::test})
    for (const auto& w : d.windows(s)) {
      const auto& f = d.clips()[w.clip].frames;
      CHECK(w.label == ContentLabeller::rule(f(w.start, 8) + f(w.start + 2 * d.options().window - 1, 9)));
      seen.insert(w.label);
    }
  CHECK(seen.size() == 3);
  const Dataset<double>& official = fixture_dataset();
  const Dataset<double> again = Dataset<double>::load(load_manifest(fixtures / "manifest.txt"), {}, AutoLabeller{});
  REQUIRE(again.windows(Split::train).size() == official.windows(Split::train).size());
  for (std::size_t i = 0; i < again.windows(Split::train).size(); ++i)
    CHECK(again.windows(Split::train)[i].label == official.windows(Split::train)[i].label);
  struct Wrong {
    int label(const Tensor<double>&, const Clip<double>&, const DatasetOptions&) const { return 2; }
  };
  CHECK_THROWS_WITH_AS(Dataset<double>::load(load_manifest(fixtures / "manifest.txt"), {}, Wrong{}),
                       doctest::Contains("labels are 1, 0 or -1"), value_error);
}

}  // namespace test_dataset
