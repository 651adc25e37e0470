// BVH: forward kinematics of a tiny hand-written file against hand-computed positions (two channel orders),
// malformed files (every prefix, wrong counts, non-numeric values), joint subsets, and write -> read round trips.
#include <doctest/doctest.h>
#include <unistd.h>

#include <array>
#include <cmath>
#include <filesystem>
#include <string>

#include "freemo/io/atomic_file.hpp"
#include "freemo/motion/bvh.hpp"

// Everything below is in its own namespace: tests/CMakeLists.txt compiles this file together with others as
// one translation unit, where file-local names of different files must not meet.
namespace test_bvh {

using namespace freemo;
using namespace freemo::motion;
namespace fs = std::filesystem;

namespace {
const fs::path fixtures = fs::path(__FILE__).parent_path() / "fixtures" / "motion";

void check_point(const Motion<double>& m, std::size_t f, const std::string& joint, std::array<double, 3> want) {
  const std::size_t p = m.skeleton.index(joint);
  for (std::size_t a = 0; a < 3; ++a) {
    INFO("frame " << f << ", joint " << joint << ", axis " << a);
    CHECK(std::abs(m.at(f, p, a) - want[a]) <= 1e-12);  // absolute, in file units
  }
}

std::string format_error_of(std::string_view text) {
  try {
    parse_bvh(text, "t.bvh");
  } catch (const format_error& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST_CASE("hierarchy of the tiny BVH: joints and End Sites in file order, channels, offsets") {
  const Bvh b = read_bvh(fixtures / "tiny.bvh");
  CHECK(b.name == "tiny");
  REQUIRE(b.nodes.size() == 8);
  const std::vector<std::string> names{"Hips", "Chest", "Head", "Head_end", "Arm", "Arm_end", "Leg", "Leg_end"};
  const std::vector<int> parents{-1, 0, 1, 2, 1, 4, 0, 6};
  for (std::size_t i = 0; i < 8; ++i) {
    CHECK(b.nodes[i].name == names[i]);
    CHECK(b.nodes[i].parent == parents[i]);
  }
  CHECK(b.channel_count == 16);
  CHECK(b.frames == 3);
  CHECK(b.fps() == 25.0);
  CHECK(b.nodes[4].channels.size() == 4);
  CHECK(bvh_channel_name(b.nodes[4].channels[0]) == "Zrotation");
  CHECK(bvh_channel_name(b.nodes[4].channels[1]) == "Xposition");
  CHECK(b.nodes[6].offset == std::array<double, 3>{2, -1, 0});
  CHECK(b.nodes[7].end_site);
}

TEST_CASE("forward kinematics matches hand-computed positions") {
  // Channels per frame: Hips [Xp Yp Zp Zr Xr Yr], Chest [Xr Yr Zr], Head [Yr], Arm [Zr Xp Yp Zp], Leg [Xr Zr].
  // Rotations: Rx(90)(x,y,z) = (x,-z,y), Ry(90)(x,y,z) = (z,y,-x), Rz(90)(x,y,z) = (-y,x,z); R = R_first R_second ...
  const Motion<double> m = load_bvh<double>(fixtures / "tiny.bvh");
  REQUIRE(m.frames() == 3);
  REQUIRE(m.points() == 8);
  CHECK(m.fps == 25.0);
  CHECK(m.dims() == 3);

  SUBCASE("frame 0: no rotation, root translated by (1, 2, 3); Arm's position channels equal its offset") {
    check_point(m, 0, "Hips", {1, 2, 3});
    check_point(m, 0, "Chest", {1, 12, 3});
    check_point(m, 0, "Head", {1, 17, 3});
    check_point(m, 0, "Head_end", {1, 20, 3});
    check_point(m, 0, "Arm", {5, 12, 3});
    check_point(m, 0, "Arm_end", {11, 12, 3});
    check_point(m, 0, "Leg", {3, 1, 3});
    check_point(m, 0, "Leg_end", {3, -7, 3});
  }
  SUBCASE("frame 1: Hips Rz(90), Chest Rx(90)") {
    // Chest = Rz(0,10,0) = (-10,0,0); R_chest = Rz Rx: (0,5,0) -> Rz(0,0,5) = (0,0,5).
    check_point(m, 1, "Hips", {0, 0, 0});
    check_point(m, 1, "Chest", {-10, 0, 0});
    check_point(m, 1, "Head", {-10, 0, 5});
    check_point(m, 1, "Head_end", {-10, 0, 8});
    check_point(m, 1, "Arm", {-10, 4, 0});  // Rz Rx (4,0,0) = (0,4,0)
    check_point(m, 1, "Arm_end", {-10, 10, 0});
    check_point(m, 1, "Leg", {1, 2, 0});      // Rz (2,-1,0) = (1,2,0)
    check_point(m, 1, "Leg_end", {9, 2, 0});  // Rz (0,-8,0) = (8,0,0)
  }
  SUBCASE("frame 2: orders Z X Y (Hips), X Y Z (Chest), X Z (Leg); position channels replace the offset") {
    // R_hips = Rz Rx: v -> (z, x, y). R_chest = R_hips Ry Rz: v -> (y, z, x). R_head = R_chest Ry: v -> (y, -x, z).
    // R_arm = R_chest Rz: v -> (x, z, -y). R_leg = R_hips Rx Rz: v -> (x, -y, -z).
    check_point(m, 2, "Hips", {0, 0, 0});
    check_point(m, 2, "Chest", {0, 0, 10});
    check_point(m, 2, "Head", {5, 0, 10});
    check_point(m, 2, "Head_end", {8, 0, 10});
    check_point(m, 2, "Arm", {2, 0, 10});  // translation (0,2,0) from the channels, not the offset (4,0,0)
    check_point(m, 2, "Arm_end", {8, 0, 10});
    check_point(m, 2, "Leg", {0, 2, -1});
    check_point(m, 2, "Leg_end", {0, 10, -1});  // extrinsic order would give (-8, 0, 0) + Leg instead
  }
}

TEST_CASE("joint subsets by name, in the requested order, and without End Sites") {
  const Bvh b = read_bvh(fixtures / "tiny.bvh");
  BvhOptions o;
  o.joints = {"Leg_end", "Chest"};
  const auto m = bvh_positions<double>(b, o);
  REQUIRE(m.points() == 2);
  CHECK(m.skeleton.joints == std::vector<std::string>{"Leg_end", "Chest"});
  CHECK(m.skeleton.parents == std::vector<int>{-1, -1});
  check_point(m, 2, "Leg_end", {0, 10, -1});
  o.joints = {"Nope"};
  CHECK_THROWS_AS(bvh_positions<double>(b, o), value_error);
  BvhOptions no_ends;
  no_ends.end_sites = false;
  const auto j = bvh_positions<double>(b, no_ends);
  CHECK(j.skeleton.joints == std::vector<std::string>{"Hips", "Chest", "Head", "Arm", "Leg"});
  CHECK(j.skeleton.parents == std::vector<int>{-1, 0, 1, 1, 0});
}

TEST_CASE("malformed files: clear format errors with file and line") {
  auto err = [](const char* file) {
    try {
      read_bvh(fixtures / file);
    } catch (const format_error& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  CHECK(err("bad_channel_count.bvh").find("tiny") == std::string::npos);
  CHECK(err("bad_channel_count.bvh").find("bad_channel_count.bvh:9: 'Chest' declares 4 channels but lists 3") !=
        std::string::npos);
  CHECK(
      err("bad_non_numeric.bvh").find("bad_non_numeric.bvh:42: value 7 of frame 1 is not a finite number: 'ninety'") !=
      std::string::npos);
  CHECK(err("bad_frame_count.bvh").find("truncated: 'Frames: 4' but the file has 3 frame lines") != std::string::npos);
  CHECK(err("bad_values_per_frame.bvh").find(":41: frame 0 has 15 values, the hierarchy has 16 channels") !=
        std::string::npos);

  CHECK(format_error_of("").find("t.bvh:1: empty file") == 0);
  CHECK(format_error_of("   \n\n").find("empty file") != std::string::npos);
  CHECK(format_error_of("HIERARCHY\nROOT A\n{\nOFFSET 0 0 0\nCHANNELS 1 Xwobble\n}\nMOTION\nFrames: 0\nFrame Time: 1\n")
            .find("t.bvh:5: unknown channel 'Xwobble'") == 0);
  CHECK(
      format_error_of("HIERARCHY\nROOT A\n{\nOFFSET 0 0 0\nCHANNELS 7 Xposition\n}\n").find("t.bvh:5: channel count") ==
      0);
  CHECK(format_error_of("HIERARCHY\nROOT A\n{\nOFFSET 0 x 0\n").find("t.bvh:4: expected an OFFSET value, found 'x'") ==
        0);
  CHECK(
      format_error_of("HIERARCHY\nROOT A\n{\nOFFSET 0 0 0\nCHANNELS 2 Xrotation Xrotation\n}\n").find("listed twice") !=
      std::string::npos);
  CHECK(format_error_of(
            "HIERARCHY\nROOT A\n{\nOFFSET 0 0 0\nCHANNELS 1 Xrotation\n}\nMOTION\nFrames: 1\nFrame Time: 0\n0\n")
            .find("frame time must be positive") != std::string::npos);
  CHECK(format_error_of(
            "HIERARCHY\nROOT A\n{\nOFFSET 0 0 0\nCHANNELS 1 Xrotation\n}\nMOTION\nFrames: 1\nFrame Time: 1\n0\n5\n")
            .find("t.bvh:11: more frame lines than 'Frames: 1'") == 0);
  CHECK(format_error_of(
            "HIERARCHY\nROOT A\n{\nOFFSET 0 0 0\nCHANNELS 1 Xrotation\n}\nMOTION\nFrames: 1\nFrame Time: 1\nnan\n")
            .find("not a finite number: 'nan'") != std::string::npos);
  CHECK(
      format_error_of("HIERARCHY\nROOT A\n{\nOFFSET 0 0 0\nCHANNELS 1 Xrotation\n}\n}\n").find("'}' without an open") !=
      std::string::npos);
  CHECK(format_error_of("HIERARCHY\nROOT A\n{\nOFFSET 0 0 0\nCHANNELS 0\n}\nMOTION\nFrames: 0\nFrame Time: 1\n")
            .find("no channels") != std::string::npos);
}

TEST_CASE("every prefix of the tiny BVH is an error or a valid parse, never a crash") {
  const std::string text = io::read_file(fixtures / "tiny.bvh");
  std::size_t errors = 0, parsed = 0;
  for (std::size_t n = 0; n < text.size(); ++n) {
    try {
      const Bvh b = parse_bvh(std::string_view(text).substr(0, n), "prefix.bvh");
      ++parsed;  // a prefix ending inside the last number's digits is itself a valid file
      CHECK(b.frames == 3);
    } catch (const format_error& e) {
      ++errors;
      CHECK(std::string(e.what()).find("prefix.bvh:") == 0);
    }
  }
  CHECK(errors > text.size() - 3);
  CHECK(parsed <= 2);
}

TEST_CASE("a motion written as BVH (position channels) reads back to the same positions") {
  const fs::path dir = fs::temp_directory_path() / ("freemo-bvh-test-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  SUBCASE("the tiny file's forward kinematics, double precision") {
    const Motion<double> m = load_bvh<double>(fixtures / "tiny.bvh");
    save_bvh(dir / "out.bvh", m);
    const Motion<double> back = load_bvh<double>(dir / "out.bvh");
    REQUIRE(back.skeleton.joints == m.skeleton.joints);  // file order = depth-first order for a BVH skeleton
    CHECK(back.skeleton.parents == m.skeleton.parents);
    CHECK(back.fps == m.fps);
    REQUIRE(back.frames() == m.frames());
    for (std::size_t k = 0; k < m.positions.size(); ++k)
      CHECK(std::abs(back.positions.data()[k] - m.positions.data()[k]) <= 1e-12);
  }
  SUBCASE("a skeleton whose indices are not depth-first, several roots, float") {
    const Skeleton s{"odd", 3, {"tip", "root", "mid", "lone"}, {2, -1, 1, -1}};
    auto m = Motion<float>::zeros(s, 4, 30);
    for (std::size_t k = 0; k < m.positions.size(); ++k) m.positions.data()[k] = 0.37f * float(k) - 3.1f * float(k % 5);
    save_bvh(dir / "odd.bvh", m);
    const Motion<float> back = load_bvh<float>(dir / "odd.bvh");
    CHECK(back.skeleton.joints == std::vector<std::string>{"root", "mid", "tip", "lone"});
    CHECK(back.fps == 30);
    for (const auto& name : s.joints)
      for (std::size_t f = 0; f < 4; ++f)
        for (std::size_t a = 0; a < 3; ++a)
          // float: parent + (child - parent) rounds to within a few ulp of values up to ~15
          CHECK(std::abs(back.at(f, back.skeleton.index(name), a) - m.at(f, s.index(name), a)) <= 1e-5f);
  }
  SUBCASE("2D motions are refused") { CHECK_THROWS_AS(bvh_text(Motion<float>::zeros(freemo54(), 2)), value_error); }
  fs::remove_all(dir);
}

}  // namespace test_bvh
