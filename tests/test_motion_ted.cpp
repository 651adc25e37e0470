// Normalisation and switch pseudo-labels on real data: the official TED initial-pose windows
// (<FREEMO_DATA>/ted/poses/{bill,dan,daniel,keller}_initial.npy, float64 (64, 25, 108), already localised; see
// docs/data.md). Skipped with a message when the data are absent. Never copied into the repository.
//   - z-score statistics (global and per dimension) fitted on all 6400 frames, against a plain long-double
//     computation; normalise -> denormalise round trip within 1e-9 (double), also through a checkpoint and .npy;
//   - auto_label on every ordered pair of a speaker's windows (one as M_{i-1}, the other as M_i: 4 x 4096 windows of
//     50 frames) with the speaker's official thresholds: the label counts are reported, all three labels occur, and
//     every cue value and label agrees with tests/reference/auto_label_reference.py (run with /usr/bin/python3, or
//     $FREEMO_PYTHON, when numpy is available there; otherwise that comparison is skipped with a message).
#include <doctest/doctest.h>

#include "test_support.hpp"

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <unistd.h>
#include <vector>

#include "freemo/io/checkpoint.hpp"
#include "freemo/io/npy.hpp"
#include "freemo/motion/auto_label.hpp"
#include "freemo/motion/normalize.hpp"

// Everything below is in its own namespace: tests/CMakeLists.txt compiles this file together with others as
// one translation unit, where file-local names of different files must not meet.
namespace test_motion_ted {

using namespace freemo;
using namespace freemo::motion;
namespace fs = std::filesystem;

namespace {
const fs::path repo_root = freemo::test::source_dir();

struct Speaker {
  const char* file;
  const char* official;  // the name in the official threshold table
};
const Speaker speakers[4] = {{"bill", "Bill_Gates"}, {"dan", "Dan_Ariely"}, {"daniel", "daniel_susskind"},
                             {"keller", "Keller_Rinaudo"}};

fs::path pose_file(const Speaker& s) { return freemo::test::data_dir() / "ted" / "poses" / (std::string(s.file) + "_initial.npy"); }

bool have_data() {
  for (const auto& s : speakers)
    if (!fs::exists(pose_file(s))) return false;
  return true;
}
#define REQUIRE_TED_DATA()                                                                                      \
  if (!have_data()) {                                                                                           \
    MESSAGE("skipped: the TED pose windows are not in " << (freemo::test::data_dir() / "ted" / "poses").string()              \
                                                        << " (set FREEMO_DATA to the real-data folder: docs/data.md)");     \
    return;                                                                                                     \
  }

/// (64, 25, 108) -> frames (1600, 108).
Tensor<double> frames_of(const Tensor<double>& w) {
  Tensor<double> f = w;
  f.reshape({w.shape()[0] * w.shape()[1], w.shape()[2]});
  return f;
}

double max_abs_diff(const Tensor<double>& a, const Tensor<double>& b) {
  REQUIRE(a.shape() == b.shape());
  double m = 0;
  for (std::size_t i = 0; i < a.size(); ++i) m = std::max(m, std::abs(a.data()[i] - b.data()[i]));
  return m;
}

std::string python() {
  if (const char* e = std::getenv("FREEMO_PYTHON"); e && *e) return e;
  return "/usr/bin/python3";
}
bool python_has_numpy() {
  const std::string cmd = "'" + python() + "' -c 'import numpy' >/dev/null 2>&1";
  return fs::exists(python()) && std::system(cmd.c_str()) == 0;
}
}  // namespace

TEST_CASE("TED windows: the files are localised (neck at the origin, nose about one unit above)") {
  REQUIRE_TED_DATA();
  for (const auto& s : speakers) {
    const Tensor<double> w = io::load_npy<double>(pose_file(s));
    REQUIRE(w.shape() == std::vector<std::size_t>{64, 25, 108});
    const Tensor<double> f = frames_of(w);
    double neck = 0, nose = 0;
    for (std::size_t t = 0; t < f.shape()[0]; ++t) {
      neck = std::max({neck, std::abs(f(t, 2)), std::abs(f(t, 3))});
      nose += std::abs(f(t, 1) - f(t, 3)) / static_cast<double>(f.shape()[0]);
    }
    CHECK(neck == 0.0);
    MESSAGE(std::string(s.file) << ": mean |neck_y - nose_y| over the 1600 frames = " << nose
                   << " (1 within a clip; these windows come from several clips)");
    CHECK(nose == doctest::Approx(1.0).epsilon(0.1));
    CHECK(neck_nose_scale(f) == doctest::Approx(nose).epsilon(1e-14));
  }
}

TEST_CASE("TED windows: statistics, and normalisation round trips within 1e-9") {
  REQUIRE_TED_DATA();
  std::vector<Tensor<double>> clips;
  for (const auto& s : speakers) clips.push_back(frames_of(io::load_npy<double>(pose_file(s))));
  const std::size_t n = 4 * 1600;
  // Independent statistics: plain long-double sums.
  long double sx = 0, sy = 0;
  std::vector<long double> sd(108, 0);
  for (const auto& c : clips)
    for (std::size_t t = 0; t < 1600; ++t)
      for (std::size_t j = 0; j < 108; ++j) {
        (j % 2 ? sy : sx) += c(t, j);
        sd[j] += c(t, j);
      }
  const long double mx = sx / (n * 54), my = sy / (n * 54);
  long double vx = 0, vy = 0;
  std::vector<long double> vd(108, 0);
  for (const auto& c : clips)
    for (std::size_t t = 0; t < 1600; ++t)
      for (std::size_t j = 0; j < 108; ++j) {
        const long double e = c(t, j) - (j % 2 ? my : mx), ed = c(t, j) - sd[j] / n;
        (j % 2 ? vy : vx) += e * e;
        vd[j] += ed * ed;
      }
  const NormStats<double> g = fit_norm_stats(std::span<const Tensor<double>>(clips), NormMethod::global_xy);
  const NormStats<double> p = fit_norm_stats(std::span<const Tensor<double>>(clips), NormMethod::per_dim);
  CHECK(g.mean(0) == doctest::Approx(static_cast<double>(mx)).epsilon(1e-13));
  CHECK(g.mean(1) == doctest::Approx(static_cast<double>(my)).epsilon(1e-13));
  CHECK(g.stddev(0) == doctest::Approx(std::sqrt(static_cast<double>(vx / (n * 54)))).epsilon(1e-13));
  CHECK(g.stddev(1) == doctest::Approx(std::sqrt(static_cast<double>(vy / (n * 54)))).epsilon(1e-13));
  MESSAGE("global statistics over the 4 speakers: mean (" << g.mean(0) << ", " << g.mean(1) << "), std ("
                                                          << g.stddev(0) << ", " << g.stddev(1) << ")");
  for (std::size_t j = 0; j < 108; ++j) {
    REQUIRE(p.mean(j) == doctest::Approx(static_cast<double>(sd[j] / n)).epsilon(1e-12).scale(1e-12));
    const double expect = std::sqrt(static_cast<double>(vd[j] / n));
    REQUIRE(p.stddev(j) == doctest::Approx(expect == 0 ? 1e-9 : expect).epsilon(1e-12));
  }
  CHECK(p.stddev(2) == 1e-9);  // the neck
  CHECK(p.stddev(3) == 1e-9);

  const fs::path dir = fs::temp_directory_path() / ("freemo-ted-test-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  double worst = 0;
  for (const NormStats<double>* s : {&g, &p}) {
    // Through a checkpoint and through norm_stats.npy: the same numbers.
    io::save_checkpoint(dir / "m.ckpt", io::Checkpoint{"test", {}, s->to_stored_tensors()});
    const NormStats<double> from_ckpt = norm_stats_from_checkpoint<double>(io::load_checkpoint(dir / "m.ckpt"));
    save_norm_stats_npy(dir / "norm_stats.npy", *s);
    const NormStats<double> from_npy = load_norm_stats_npy<double>(dir / "norm_stats.npy");
    CHECK(from_npy.method == s->method);
    for (const auto& c : clips) {
      const Tensor<double> z = s->normalize(c);
      CHECK(max_abs_diff(from_ckpt.normalize(c), z) == 0.0);
      CHECK(max_abs_diff(from_npy.normalize(c), z) == 0.0);
      const double e = max_abs_diff(s->denormalize(z), c);
      worst = std::max(worst, e);
      CHECK(e < 1e-9);
      // Channel-first windows (64, 108, 25), as the networks take them.
      Tensor<double> ch = Tensor<double>::from_shape({64, 108, 25});
      for (std::size_t b = 0; b < 64; ++b)
        for (std::size_t j = 0; j < 108; ++j)
          for (std::size_t t = 0; t < 25; ++t) ch(b, j, t) = c(b * 25 + t, j);
      CHECK(max_abs_diff(s->denormalize_channels(s->normalize_channels(ch)), ch) < 1e-9);
    }
  }
  MESSAGE("worst |denormalize(normalize(x)) - x| on the TED windows (double): " << worst);
  fs::remove_all(dir);
}

TEST_CASE("TED windows: auto_label on every ordered pair of a speaker's windows, against the numpy reference") {
  REQUIRE_TED_DATA();
  const bool cross_check = python_has_numpy();
  if (!cross_check) MESSAGE("numpy reference not run: no numpy for " << python() << " (set FREEMO_PYTHON)");
  const fs::path dir = fs::temp_directory_path() / ("freemo-ted-label-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  int total[3] = {0, 0, 0};
  std::size_t compared = 0;
  for (const auto& s : speakers) {
    CAPTURE(s.file);
    const Tensor<double> w = io::load_npy<double>(pose_file(s));
    const AutoLabelOptions opt = auto_label_options_for(s.official);
    Tensor<double> ref;
    if (cross_check) {
      const fs::path out = dir / (std::string(s.file) + ".npy");
      const fs::path script = repo_root / "tests" / "reference" / "auto_label_reference.py";
      const std::string cmd = "'" + python() + "' '" + script.string() +
                              "' pairs '" + pose_file(s).string() + "' '" + out.string() + "'";
      REQUIRE_MESSAGE(std::system(cmd.c_str()) == 0, "the reference failed: " << cmd);
      ref = io::load_npy<double>(out);
      REQUIRE(ref.shape() == std::vector<std::size_t>{64 * 64, 17});
    }
    // Which result column holds this speaker's label: default (3, 2) for Bill_Gates and Dan_Ariely.
    const std::size_t label_col = std::string(s.official) == "daniel_susskind"  ? 15
                                  : std::string(s.official) == "Keller_Rinaudo" ? 16
                                                                                : 14;
    int counts[3] = {0, 0, 0};
    Tensor<double> pair = Tensor<double>::from_shape({50, 108});
    for (std::size_t i = 0; i < 64; ++i)
      for (std::size_t j = 0; j < 64; ++j) {
        std::copy(w.data() + i * 25 * 108, w.data() + (i + 1) * 25 * 108, pair.data());
        std::copy(w.data() + j * 25 * 108, w.data() + (j + 1) * 25 * 108, pair.data() + 25 * 108);
        const AutoLabelResult r = auto_label_detail(pair, opt);
        ++counts[r.label + 1];
        if (!cross_check) continue;
        const double* e = ref.data() + (i * 64 + j) * 17;
        const double got[14] = {r.distance,    r.angle,       r.offset_y,    r.offset_x,    r.position[0],
                                r.position[1], r.position[2], r.position[3], r.velocity[0], r.velocity[1],
                                r.velocity[2], r.velocity[3], double(r.positives), double(r.negatives)};
        bool ok = r.label == static_cast<int>(e[label_col]);
        for (int c = 0; c < 14; ++c) ok = ok && std::abs(got[c] - e[c]) <= 1e-12 * (1 + std::abs(e[c]));
        if (!ok) {
          CAPTURE(i);
          CAPTURE(j);
          CHECK(r.label == static_cast<int>(e[label_col]));
          for (int c = 0; c < 14; ++c) CHECK(got[c] == doctest::Approx(e[c]).epsilon(1e-12));
        }
        ++compared;
      }
    MESSAGE(std::string(s.official) << " (" << std::string(s.file) << "), 4096 pairs: label -1: " << counts[0]
                                     << ", 0: " << counts[1] << ", 1: " << counts[2]);
    for (int k = 0; k < 3; ++k) total[k] += counts[k];
  }
  MESSAGE("all speakers: -1: " << total[0] << ", 0: " << total[1] << ", 1: " << total[2] << "; compared with numpy: "
                               << compared << " pairs");
  CHECK(total[0] > 0);
  CHECK(total[1] > 0);
  CHECK(total[2] > 0);
  if (cross_check) CHECK(compared == 4 * 4096);
  fs::remove_all(dir);
}

}  // namespace test_motion_ted
