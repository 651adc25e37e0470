// Motion import on the real recordings in FREEMO_DATA (docs/data.md; ../shared/data by default; skipped with a
// message when absent): ZEGGS BVH forward kinematics keeps every bone length constant, the hips are at 80-95 cm, the take maps
// onto the 54-point layout; the official TED initial poses load as 64 windows x 25 frames x 54 points.
#include <doctest/doctest.h>

#include "test_support.hpp"

#include <cmath>
#include <cstdlib>
#include <filesystem>

#include "freemo/motion/motion_file.hpp"
#include "freemo/motion/project.hpp"
#include "freemo/motion/resample.hpp"
#include "freemo/motion/retarget.hpp"

// Everything below is in its own namespace: tests/CMakeLists.txt compiles this file together with others as
// one translation unit, where file-local names of different files must not meet.
namespace test_motion_real_data {

using namespace freemo;
using namespace freemo::motion;
namespace fs = std::filesystem;

TEST_CASE("ZEGGS BVH: constant bone lengths, hips at 80-95 cm, 54-point mapping") {
  const fs::path file = freemo::test::data_dir() / "zeggs" / "067_Speech_2_part1.bvh";
  if (!fs::exists(file)) {
    MESSAGE("skipped: " << file << " not found (set FREEMO_DATA to the real data folder)");
    return;
  }
  const Motion<double> m = load_bvh<double>(file);
  REQUIRE(m.frames() == 1500);
  CHECK(m.points() == 96);  // 75 joints + 21 End Sites
  CHECK(m.fps == 30);
  // Every bone (parent -> child), every frame: |len_t - len_0| <= 1e-3 * len_0 (zero-length bones: <= 1e-9 cm).
  double worst = 0;
  for (auto [p, c] : m.skeleton.bones()) {
    auto len = [&](std::size_t f) {
      double s = 0;
      for (std::size_t a = 0; a < 3; ++a) s += std::pow(m.at(f, c, a) - m.at(f, p, a), 2);
      return std::sqrt(s);
    };
    const double l0 = len(0);
    for (std::size_t f = 0; f < m.frames(); ++f) {
      const double d = std::abs(len(f) - l0);
      worst = std::max(worst, l0 > 0 ? d / l0 : d);
      if (l0 > 0 ? d > 1e-3 * l0 : d > 1e-9) {
        FAIL_CHECK("bone " << m.skeleton.joints[p] << " -> " << m.skeleton.joints[c] << " frame " << f << ": " << len(f)
                           << " vs " << l0);
        break;
      }
    }
  }
  MESSAGE("largest relative bone-length change over 1500 frames: " << worst);
  const std::size_t hips = m.skeleton.index("Hips");
  for (std::size_t f = 0; f < m.frames(); ++f) {
    CHECK(m.at(f, hips, 1) >= 80);
    CHECK(m.at(f, hips, 1) <= 95);
  }
  // The actor's right arm is at -X (image left after the frontal projection).
  CHECK(m.at(0, m.skeleton.index("RightArm"), 0) < m.at(0, m.skeleton.index("LeftArm"), 0));

  const auto map = bvh_to_freemo54();
  const auto missing = missing_points(map, m.skeleton);
  CHECK(missing == std::vector<std::string>{"Nose", "REye", "LEye", "REar", "LEar"});
  const auto two_d = resample(project_2d(retarget(m, map)), 25.0);
  CHECK(two_d.frames() == 1250);
  CHECK(two_d.dims() == 2);
  CHECK(two_d.conf(0, freemo54_index::neck) == 1);
  CHECK(two_d.at(0, freemo54_index::neck, 1) < two_d.at(0, freemo54_index::r_wrist, 1));  // wrists below the neck
}

TEST_CASE("TED initial poses: 64 windows x 25 frames x 54 points, neck at the origin") {
  const fs::path dir = freemo::test::data_dir() / "ted" / "poses";
  if (!fs::exists(dir / "bill_initial.npy")) {
    MESSAGE("skipped: " << dir << " not found (set FREEMO_DATA to the real data folder)");
    return;
  }
  for (const char* who : {"bill", "dan", "daniel", "keller"}) {
    const auto set = load_motions<float>(dir / (std::string(who) + "_initial.npy"));
    REQUIRE(set.size() == 64);
    for (const auto& w : set) {
      REQUIRE(w.frames() == 25);
      REQUIRE(w.points() == 54);
      CHECK(w.dims() == 2);
    }
    // Localised units: the neck is (0, 0) and the nose about one unit above it (image y down).
    CHECK(std::abs(set[0].at(0, freemo54_index::neck, 0)) < 1e-6);
    CHECK(set[0].at(0, freemo54_index::nose, 1) < 0);
  }
}

}  // namespace test_motion_real_data
