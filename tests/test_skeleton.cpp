// Skeletons and the motion type: the FreeMo 54-point and BODY_25+hands presets (order, bones), validation, subsets.
#include <doctest/doctest.h>

#include <algorithm>
#include <set>

#include "freemo/motion/motion.hpp"
#include "freemo/motion/skeleton.hpp"

// Everything below is in its own namespace: tests/CMakeLists.txt compiles this file together with others as
// one translation unit, where file-local names of different files must not meet.
namespace test_skeleton {

using namespace freemo;
using namespace freemo::motion;

TEST_CASE("freemo54 has the official order: 12 upper-body points, then the left and the right hand") {
  const Skeleton s = freemo54();
  s.validate();
  REQUIRE(s.size() == 54);
  CHECK(s.dims == 2);
  // Official b721f97 src/data_utils/dataloader_torch.py L77-115: 0 Nose, 1 Neck, 2 RSho, 3 RElb, 4 RWr, 5 LSho,
  // 6 LElb, 7 LWr, 8 REye, 9 LEye, 10 REar, 11 LEar, 12-32 left hand, 33-53 right hand.
  const std::vector<std::string> body{"Nose",   "Neck",   "RShoulder", "RElbow", "RWrist", "LShoulder",
                                      "LElbow", "LWrist", "REye",      "LEye",   "REar",   "LEar"};
  CHECK(std::vector<std::string>(s.joints.begin(), s.joints.begin() + 12) == body);
  CHECK(s.joints[12] == "LHandWrist");
  CHECK(s.joints[13] == "LThumb1");
  CHECK(s.joints[16] == "LThumb4");
  CHECK(s.joints[17] == "LIndex1");
  CHECK(s.joints[32] == "LPinky4");
  CHECK(s.joints[33] == "RHandWrist");
  CHECK(s.joints[53] == "RPinky4");
  CHECK(s.index("RWrist") == freemo54_index::r_wrist);
  CHECK(s.index("LEar") == freemo54_index::l_ear);
  CHECK_THROWS_AS(s.index("Hips"), value_error);
}

TEST_CASE("freemo54 bones: the body chain plus 20 bones per hand, hands rooted at their wrists") {
  const Skeleton s = freemo54();
  const auto bones = s.bones();
  CHECK(bones.size() == 11 + 20 + 20);
  const std::set<std::pair<std::size_t, std::size_t>> b(bones.begin(), bones.end());
  // Body chain (OpenPose BODY_25 render pairs restricted to the kept points).
  for (auto pc : {std::pair<std::size_t, std::size_t>{1, 0},
                  {1, 2},
                  {2, 3},
                  {3, 4},
                  {1, 5},
                  {5, 6},
                  {6, 7},
                  {0, 8},
                  {8, 10},
                  {0, 9},
                  {9, 11}})
    CHECK(b.count(pc) == 1);
  // OpenPose hand: 0-1-2-3-4, 0-5-6-7-8, 0-9-..-12, 0-13-..-16, 0-17-..-20 (left hand at 12, right at 33).
  for (std::size_t h : {std::size_t(12), std::size_t(33)}) {
    CHECK(s.parents[h] == -1);
    for (std::size_t f = 0; f < 5; ++f)
      for (std::size_t k = 0; k < 4; ++k) {
        const std::size_t child = h + 1 + 4 * f + k, parent = k == 0 ? h : child - 1;
        CHECK(b.count({parent, child}) == 1);
      }
  }
}

TEST_CASE("body25_hands: the 25 BODY_25 points, then 21 + 21 hand points") {
  const Skeleton s = body25_hands();
  s.validate();
  REQUIRE(s.size() == 67);
  CHECK(s.joints[8] == "MidHip");
  CHECK(s.joints[15] == "REye");
  CHECK(s.joints[18] == "LEar");
  CHECK(s.joints[24] == "RHeel");
  CHECK(s.joints[25] == "LHandWrist");
  CHECK(s.joints[46] == "RHandWrist");
  CHECK(s.bones().size() == 24 + 40);
  // The FreeMo selection picks the same names out of BODY_25.
  const Skeleton f = freemo54();
  for (std::size_t k = 0; k < 12; ++k) CHECK(s.joints[freemo_upper_body_points[k]] == f.joints[k]);
  CHECK(skeleton_preset("body25_hands").size() == 67);
  CHECK_THROWS_AS(skeleton_preset("coco"), value_error);
}

TEST_CASE("validation rejects bad dims, duplicate names, bad parents and cycles") {
  Skeleton s{"t", 3, {"a", "b", "c"}, {-1, 0, 1}};
  CHECK_NOTHROW(s.validate());
  auto bad = s;
  bad.dims = 4;
  CHECK_THROWS_AS(bad.validate(), value_error);
  bad = s;
  bad.joints[2] = "a";
  CHECK_THROWS_AS(bad.validate(), value_error);
  bad = s;
  bad.parents[1] = 7;
  CHECK_THROWS_AS(bad.validate(), value_error);
  bad = s;
  bad.parents = {2, 0, 1};
  CHECK_THROWS_AS(bad.validate(), value_error);
  bad = s;
  bad.parents.pop_back();
  CHECK_THROWS_AS(bad.validate(), value_error);
}

TEST_CASE("subsets keep the nearest kept ancestor as parent; Motion::select keeps the data") {
  const Skeleton s{"t", 2, {"root", "mid", "tip", "other"}, {-1, 0, 1, 0}};
  const Skeleton sub = s.subset({2, 0});
  CHECK(sub.joints == std::vector<std::string>{"tip", "root"});
  CHECK(sub.parents == std::vector<int>{1, -1});
  CHECK_THROWS_AS(s.subset({0, 0}), value_error);

  auto m = Motion<double>::zeros(s, 2, 30);
  m.at(1, 2, 0) = 5;
  m.at(1, 2, 1) = 6;
  m.conf(1, 2) = 0.25;
  const auto sel = m.select(s.indices({"tip"}));
  CHECK(sel.points() == 1);
  CHECK(sel.at(1, 0, 0) == 5);
  CHECK(sel.at(1, 0, 1) == 6);
  CHECK(sel.conf(1, 0) == 0.25);
  CHECK(sel.fps == 30);
}

TEST_CASE("Motion::validate checks shapes, fps and confidence range") {
  auto m = Motion<float>::zeros(freemo54(), 3);
  CHECK_NOTHROW(m.validate());
  CHECK(m.frames() == 3);
  CHECK(m.duration() == doctest::Approx(2.0 / 25));
  auto bad = m;
  bad.positions = Tensor<float>::from_shape({3, 54, 3});
  CHECK_THROWS_AS(bad.validate(), shape_error);
  bad = m;
  bad.conf(0, 0) = 1.5f;
  CHECK_THROWS_AS(bad.validate(), value_error);
  bad = m;
  bad.fps = 0;
  CHECK_THROWS_AS(bad.validate(), value_error);
}

}  // namespace test_skeleton
