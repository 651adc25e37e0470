// Motion import and export: OpenPose selection into the 54-point layout (official dataloader), missing people and
// hands, malformed JSON (every prefix), .npy shapes, every export format round-tripping through its importer,
// resampling, frontal projection and retargeting.
#include <doctest/doctest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <string>

#include "freemo/io/atomic_file.hpp"
#include "freemo/io/npy.hpp"
#include "freemo/motion/motion_file.hpp"
#include "freemo/motion/project.hpp"
#include "freemo/motion/resample.hpp"
#include "freemo/motion/retarget.hpp"

// Everything below is in its own namespace: tests/CMakeLists.txt compiles this file together with others as
// one translation unit, where file-local names of different files must not meet.
namespace test_motion_io {

using namespace freemo;
using namespace freemo::motion;
namespace fs = std::filesystem;

namespace {
const fs::path fixtures = fs::path(__FILE__).parent_path() / "fixtures" / "motion";

struct TempDir {
  fs::path path;
  TempDir() {
    static int n = 0;
    path = fs::temp_directory_path() / ("freemo-motion-io-" + std::to_string(::getpid()) + "-" + std::to_string(n++));
    fs::create_directories(path);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
};

std::string error_of(auto&& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

/// A motion with distinct values everywhere and some missing points.
template <class T>
Motion<T> sample_motion(const Skeleton& s, std::size_t frames, double fps) {
  auto m = Motion<T>::zeros(s, frames, fps);
  for (std::size_t k = 0; k < m.positions.size(); ++k)
    m.positions.data()[k] = static_cast<T>(std::sin(0.37 * static_cast<double>(k)) * 100.0 + 0.125);
  for (std::size_t f = 0; f < frames; ++f)
    for (std::size_t p = 0; p < s.size(); ++p) m.conf(f, p) = static_cast<T>((f * 7 + p) % 5) / T(4);
  return m;
}

/// `back` (read from a format that keeps only whether a point is present) against `m`: the missing points are
/// missing, with position 0; the present ones keep their positions within `tol`.
template <class T>
void check_same_present(const Motion<T>& back, const Motion<T>& m, double tol) {
  REQUIRE(back.positions.shape() == m.positions.shape());
  std::size_t missing = 0;
  for (std::size_t k = 0; k < m.positions.size(); ++k) {
    const std::size_t point = k / m.dims();
    if (m.confidence.data()[point] == T(0)) {
      ++missing;
      CHECK(back.confidence.data()[point] == T(0));
      CHECK(back.positions.data()[k] == T(0));
    } else {
      CHECK(back.confidence.data()[point] == T(1));
      CHECK(std::abs(static_cast<double>(back.positions.data()[k]) - static_cast<double>(m.positions.data()[k])) <=
            tol);
    }
  }
  CHECK(missing > 0);  // sample_motion has missing points
}

template <class T>
void check_same_positions(const Motion<T>& a, const Motion<T>& b, double tol) {
  REQUIRE(a.positions.shape() == b.positions.shape());
  for (std::size_t k = 0; k < a.positions.size(); ++k)
    CHECK(std::abs(static_cast<double>(a.positions.data()[k]) - static_cast<double>(b.positions.data()[k])) <= tol);
}
}  // namespace

TEST_CASE("OpenPose frames into freemo54: upper_body_points [0,1,2,3,4,5,6,7,15,16,17,18], left, right hand") {
  const auto m = load_openpose_folder<double>(fixtures / "openpose");
  REQUIRE(m.frames() == 3);
  REQUIRE(m.points() == 54);
  CHECK(m.fps == 25.0);
  // The fixture's BODY_25 point k in frame f is (100 + 10k + f, 200 + 5k - f), c = 0.5 + k/100;
  // hand point k: left (300 + k + f/4, 400 - 2k), right (500 + k + f/4, 400 - 2k), c = 0.9 - k/100.
  const std::size_t body[12] = {0, 1, 2, 3, 4, 5, 6, 7, 15, 16, 17, 18};
  for (std::size_t i = 0; i < 12; ++i) {
    const double k = static_cast<double>(body[i]);
    CHECK(m.at(0, i, 0) == 100 + 10 * k);
    CHECK(m.at(0, i, 1) == 200 + 5 * k);
    CHECK(m.conf(0, i) == doctest::Approx(0.5 + k / 100));
    CHECK(m.at(1, i, 0) == 101 + 10 * k);  // frame 1 takes people[0] of two people
    CHECK(m.at(1, i, 1) == 199 + 5 * k);
  }
  for (std::size_t k = 0; k < 21; ++k) {
    const double kd = static_cast<double>(k);
    CHECK(m.at(0, 12 + k, 0) == 300 + kd);
    CHECK(m.at(0, 33 + k, 0) == 500 + kd);
    CHECK(m.at(0, 33 + k, 1) == 400 - 2 * kd);
    CHECK(m.conf(0, 12 + k) == doctest::Approx(0.9 - kd / 100));
    CHECK(m.conf(1, 12 + k) == 0);  // frame 1: empty hand arrays -> hands missing
    CHECK(m.conf(1, 33 + k) == 0);
  }
  for (std::size_t p = 0; p < 54; ++p) {  // frame 2: "people": [] -> everything missing
    CHECK(m.conf(2, p) == 0);
    CHECK(m.at(2, p, 0) == 0);
  }
  SUBCASE("body25_hands copies all 67 points") {
    const auto b = load_openpose_folder<float>(fixtures / "openpose", body25_hands(), 30);
    REQUIRE(b.points() == 67);
    CHECK(b.fps == 30);
    CHECK(b.at(0, 24, 0) == 340);
    CHECK(b.at(0, 25, 0) == 300);
  }
}

TEST_CASE("OpenPose: malformed files are format errors naming the file; every prefix of a frame is safe") {
  auto one = [](const fs::path& p) {
    auto m = Motion<float>::zeros(freemo54(), 1);
    parse_openpose_frame(io::read_file(p), p.string(), m, 0);
  };
  CHECK(error_of([&] {
          one(fixtures / "bad_body_length_keypoints.json");
        }).find("\"pose_keypoints_2d\" has 54 values, expected 75") != std::string::npos);
  CHECK(error_of([&] {
          one(fixtures / "bad_value_keypoints.json");
        }).find("\"hand_left_keypoints_2d\"[4] is not a number") != std::string::npos);
  CHECK(error_of([&] { one(fixtures / "no_people_array.json"); }).find("no \"people\" array") != std::string::npos);
  CHECK_THROWS_AS(one(fixtures / "bad_value_keypoints.json"), format_error);
  CHECK_THROWS_AS(load_openpose_folder<float>(fixtures), format_error);  // no *_keypoints.json directly inside
  CHECK_THROWS_AS(
      read_openpose<float>({fixtures / "openpose" / "clip_000000000000_keypoints.json"}, Skeleton{"x", 2, {"a"}, {-1}}),
      value_error);

  const std::string text = io::read_file(fixtures / "openpose" / "clip_000000000000_keypoints.json");
  std::size_t errors = 0;
  for (std::size_t n = 0; n < text.size(); ++n) {
    auto m = Motion<float>::zeros(freemo54(), 1);
    try {
      parse_openpose_frame(std::string_view(text).substr(0, n), "prefix.json", m, 0);
    } catch (const format_error& e) {
      ++errors;
      CHECK(std::string(e.what()).find("prefix.json: ") == 0);
    }
  }
  CHECK(errors >= text.size() - 1);  // only the full text (and the one without its final newline) parse
}

TEST_CASE("natural order of frame file names") {
  CHECK(detail::natural_less("f_2_keypoints.json", "f_10_keypoints.json"));
  CHECK_FALSE(detail::natural_less("f_10_keypoints.json", "f_2_keypoints.json"));
  CHECK(detail::natural_less("a_000000000009", "a_000000000010"));
  CHECK(detail::natural_less("a1", "b0"));
}

TEST_CASE(".npy shapes: (F, P*D), (F, P, D), (W, F, P*D), (W, F, P, D)") {
  const Skeleton s = freemo54();
  Tensor<float> flat = Tensor<float>::from_shape({4, 108});
  for (std::size_t k = 0; k < flat.size(); ++k) flat.data()[k] = static_cast<float>(k);
  auto one = motions_from_array<float>(flat, s);
  REQUIRE(one.size() == 1);
  CHECK(one[0].frames() == 4);
  CHECK(one[0].dims() == 2);
  CHECK(one[0].at(1, 2, 1) == 108 + 2 * 2 + 1);  // interleaved x0,y0,x1,y1,...
  Tensor<float> win = Tensor<float>::from_shape({3, 5, 162});
  win.fill(1.0f);
  win.data()[7] = std::nanf("");
  auto w = motions_from_array<float>(win, s);
  REQUIRE(w.size() == 3);
  CHECK(w[0].dims() == 3);
  CHECK(w[0].conf(0, 2) == 0);  // value 7 = point 2, axis 1 -> missing
  CHECK(w[0].conf(0, 1) == 1);
  Tensor<float> fpd = Tensor<float>::from_shape({6, 54, 2});
  CHECK(motions_from_array<float>(fpd, s).at(0).frames() == 6);
  Tensor<float> wfpd = Tensor<float>::from_shape({2, 6, 54, 3});
  CHECK(motions_from_array<float>(wfpd, s).size() == 2);
  Tensor<float> bad = Tensor<float>::from_shape({4, 100});
  CHECK_THROWS_AS(motions_from_array<float>(bad, s), shape_error);
  Tensor<float> bad1 = Tensor<float>::from_shape({100});
  CHECK_THROWS_AS(motions_from_array<float>(bad1, s), shape_error);
}

TEST_CASE("every export format reads back through its importer") {
  TempDir dir;
  SUBCASE("npy (float32, F x P x D), one motion and windows") {
    const auto m = sample_motion<double>(freemo54(), 6, 25);
    save_motions(dir.path / "a.npy", MotionSet<double>{m});
    const Tensor<double> raw = io::load_npy<double>(dir.path / "a.npy");
    CHECK(raw.shape() == std::vector<std::size_t>{6, 54, 2});
    const auto back = load_motions<double>(dir.path / "a.npy");
    REQUIRE(back.size() == 1);
    check_same_present(back[0], m, 1e-4);  // float32 storage: relative 6e-8 of values up to 100
    CHECK(std::isnan(raw(0, 0, 0)));        // sample_motion: point 0 of frame 0 is missing, written as NaN
    save_motions(dir.path / "w.npy", MotionSet<double>{m, m});
    CHECK(io::load_npy<double>(dir.path / "w.npy").shape() == std::vector<std::size_t>{2, 6, 54, 2});
    CHECK(load_motions<double>(dir.path / "w.npy").size() == 2);
  }
  SUBCASE("official JSON [samples][frames][108]") {
    const auto m = sample_motion<float>(freemo54(), 5, 25);
    save_motions(dir.path / "a.json", MotionSet<float>{m, m});
    const auto back = load_motions<float>(dir.path / "a.json");
    REQUIRE(back.size() == 2);
    check_same_present(back[1], m, 0.0);  // doubles printed shortest-exact; missing points as null
    const std::string text = io::read_file(dir.path / "a.json");
    CHECK(text.substr(0, 3) == "[[[");
    // [frames][values] is one sample; null marks a missing point
    const auto two = parse_official_json<float>("[[1,2,3,4],[5,null,7,8]]", Skeleton{"t", 2, {"a", "b"}, {-1, -1}});
    REQUIRE(two.size() == 1);
    CHECK(two[0].conf(1, 0) == 0);
    CHECK(two[0].at(1, 0, 0) == 0);
    CHECK(two[0].at(1, 1, 1) == 8);
    CHECK_THROWS_AS(parse_official_json<float>("[[[1,2,3]]]", freemo54()), format_error);
    CHECK_THROWS_AS(parse_official_json<float>("[[[1,2],[1]]]", Skeleton{"t", 2, {"a"}, {-1}}), format_error);
    CHECK_THROWS_AS(parse_official_json<float>("[[[1,\"x\"]]]", Skeleton{"t", 2, {"a"}, {-1}}), format_error);
    CHECK_THROWS_AS(parse_official_json<float>("{\"a\": 1}", freemo54()), format_error);
  }
  SUBCASE("OpenPose folder, confidences included, a frame without anyone") {
    auto m = load_openpose_folder<float>(fixtures / "openpose");
    save_motions(dir.path / "op", MotionSet<float>{m});
    CHECK(fs::exists(dir.path / "op" / "op_000000000002_keypoints.json"));
    const auto back = load_openpose_folder<float>(dir.path / "op");
    check_same_positions(back, m, 0.0);
    CHECK(back.confidence == m.confidence);
    auto b25 = sample_motion<float>(body25_hands(), 3, 25);
    save_openpose_folder(dir.path / "b25", b25);
    const auto back25 = load_openpose_folder<float>(dir.path / "b25", body25_hands());
    CHECK(back25.confidence == b25.confidence);
    // frames where everything is missing lose their positions (written as "people": [])
    for (std::size_t f = 0; f < 3; ++f)
      for (std::size_t p = 0; p < 67; ++p)
        if (back25.conf(f, p) > 0) CHECK(back25.at(f, p, 0) == b25.at(f, p, 0));
    CHECK_THROWS_AS(save_openpose_folder(dir.path / "x", sample_motion<float>(Skeleton{"t", 2, {"a"}, {-1}}, 1, 25)),
                    value_error);
  }
  SUBCASE("CSV: header of point_axis names, time column, confidences") {
    const auto m = sample_motion<double>(freemo54(), 4, 30);
    save_motions(dir.path / "a.csv", MotionSet<double>{m});
    const std::string text = io::read_file(dir.path / "a.csv");
    CHECK(text.substr(0, 27) == "time,Nose_x,Nose_y,Neck_x,N");
    CHECK(text.find(",RPinky4_y,Nose_conf,") != std::string::npos);
    const auto back = load_motions<double>(dir.path / "a.csv");
    REQUIRE(back.size() == 1);
    CHECK(back[0].fps == 30);
    CHECK(same_layout(back[0].skeleton, freemo54()));  // the preset is recognised from the names
    check_same_positions(back[0], m, 0.0);
    CHECK(back[0].confidence == m.confidence);
    const Skeleton s3{"t3", 3, {"a", "b_end"}, {-1, 0}};
    const auto m3 = sample_motion<float>(s3, 3, 12.5);
    save_csv(dir.path / "b.csv", m3);
    const auto b3 = load_csv<float>(dir.path / "b.csv");
    CHECK(b3.skeleton.joints == s3.joints);
    CHECK(b3.dims() == 3);
    CHECK(b3.fps == doctest::Approx(12.5));
    check_same_positions(b3, m3, 0.0);
    CHECK_THROWS_AS(parse_csv<float>("time,a_x\n0,1\n"), format_error);
    CHECK_THROWS_AS(parse_csv<float>("time,a_x,a_y\n0,1\n"), format_error);
    CHECK_THROWS_AS(parse_csv<float>("time,a_x,a_y\n0,1,zz\n"), format_error);
    CHECK_THROWS_AS(parse_csv<float>("time,a_x,a_y\n1,1,2\n0,1,2\n"), format_error);
    CHECK_THROWS_AS(parse_csv<float>(""), format_error);
    const std::string ok = csv_text(m3);
    for (std::size_t n = 0; n < ok.size(); ++n) {  // prefixes: an error or a shorter table, never a crash
      try {
        parse_csv<float>(std::string_view(ok).substr(0, n), "prefix.csv");
      } catch (const format_error& e) {
        CHECK(std::string(e.what()).find("prefix.csv:") == 0);
      }
    }
  }
  SUBCASE("BVH of a 3D motion") {
    const auto m = load_bvh<float>(fixtures / "tiny.bvh");
    save_motions(dir.path / "a.bvh", MotionSet<float>{m});
    const auto back = load_motions<float>(dir.path / "a.bvh");
    REQUIRE(back.size() == 1);
    check_same_positions(back[0], m, 1e-5);
  }
  SUBCASE("formats holding one motion refuse several; unknown extensions are value errors") {
    const auto m = sample_motion<float>(freemo54(), 2, 25);
    CHECK(error_of([&] {
            save_motions(dir.path / "a.csv", MotionSet<float>{m, m});
          }).find("CSV output holds one motion, the input has 2") != std::string::npos);
    CHECK_THROWS_AS(save_motions(dir.path / "a.txt", MotionSet<float>{m}), value_error);
    CHECK_THROWS_AS(load_motions<float>(dir.path / "missing.xyz"), io_error);
  }
}

TEST_CASE("resampling 30 -> 25 fps: frame k at k / fps, linear interpolation, missing points stay missing") {
  const Skeleton s{"t", 2, {"a", "b"}, {-1, 0}};
  auto m = Motion<double>::zeros(s, 31, 30);  // 1 s at 30 fps
  for (std::size_t f = 0; f < 31; ++f) {
    m.at(f, 0, 0) = 3.0 * static_cast<double>(f) / 30.0;  // linear in time: x = 3 t
    m.at(f, 0, 1) = static_cast<double>(f * f);
    m.at(f, 1, 0) = 1;
  }
  m.conf(6, 1) = 0;   // t = 0.2 s: output frame 5 lands exactly on it
  m.conf(13, 1) = 0;  // t = 0.4333 s: between output frames 10 (t 0.4) and 11 (t 0.44)
  const auto r = resample(m, 25.0);
  REQUIRE(r.frames() == 26);
  CHECK(r.fps == 25);
  for (std::size_t j = 0; j < 26; ++j) CHECK(r.at(j, 0, 0) == doctest::Approx(3.0 * static_cast<double>(j) / 25.0));
  // j = 1: s = 1.2 -> 0.8 * 1 + 0.2 * 4 = 1.6 (not 1.44 = s^2: linear, not cubic)
  CHECK(r.at(1, 0, 1) == doctest::Approx(1.6));
  CHECK(r.conf(5, 1) == 0);
  CHECK(r.conf(4, 1) == 1);
  CHECK(r.conf(10, 1) == 1);  // s = 12: exactly input frame 12
  CHECK(r.conf(11, 1) == 0);  // s = 13.2: uses frame 13
  CHECK(resampled_frames(1500, 30, 25) == 1250);
  CHECK(resampled_frames(1, 30, 25) == 1);
  CHECK(resampled_frames(0, 30, 25) == 0);
  CHECK(resample(m, 30).positions == m.positions);
  CHECK_THROWS_AS(resample(m, 0), value_error);
}

TEST_CASE("frontal projection: image x = X, image y = -Y; other axes on request") {
  const auto m = load_bvh<double>(fixtures / "tiny.bvh");
  const auto p = project_2d(m);
  CHECK(p.dims() == 2);
  CHECK(p.skeleton.parents == m.skeleton.parents);
  const std::size_t head = m.skeleton.index("Head_end");
  CHECK(p.at(0, head, 0) == 1);
  CHECK(p.at(0, head, 1) == -20);
  Projection side;
  side.x_axis = 2;
  side.x_sign = -1;
  const auto q = project_2d(m, side);
  CHECK(q.at(0, head, 0) == -3);
  CHECK_THROWS_AS(project_2d(p), value_error);
  side.y_axis = 2;
  CHECK_THROWS_AS(project_2d(m, side), value_error);
}

TEST_CASE("retargeting a BVH-named skeleton to freemo54") {
  // Joints named as in ZEGGS (and Mixamo with its "mixamorig:" prefix); only some exist.
  const Skeleton src{"cap",
                     3,
                     {"mixamorig:Neck", "RightArm", "RightForeArm", "RightHand", "RightHandIndex1", "Head", "HeadEnd"},
                     {-1, 0, 1, 2, 3, 0, 5}};
  auto m = Motion<float>::zeros(src, 2, 30);
  for (std::size_t p = 0; p < src.size(); ++p)
    for (std::size_t a = 0; a < 3; ++a) m.at(1, p, a) = static_cast<float>(10 * p + a);
  m.conf(1, 3) = 0.5f;
  const auto r = retarget(m, bvh_to_freemo54());
  REQUIRE(r.points() == 54);
  CHECK(r.dims() == 3);
  CHECK(r.fps == 30);
  CHECK(r.at(1, freemo54_index::neck, 0) == 0);
  CHECK(r.at(1, freemo54_index::r_elbow, 1) == 21);
  CHECK(r.conf(1, freemo54_index::r_wrist) == 0.5f);
  CHECK(r.at(1, freemo54_index::right_hand, 0) == 30);  // hand wrist = RightHand
  CHECK(r.conf(1, freemo54_index::right_hand) == 0.5f);
  CHECK(r.at(1, freemo54_index::right_hand + 5, 2) == 42);  // index 1
  CHECK(r.conf(1, freemo54_index::nose) == 0);
  CHECK(r.conf(1, freemo54_index::l_wrist) == 0);         // no LeftHand in the source
  CHECK(r.conf(1, freemo54_index::right_hand + 1) == 0);  // no thumb
  const auto missing = missing_points(bvh_to_freemo54(), src);
  CHECK(missing.size() == 54 - 6);
  const auto nose = retarget(m, bvh_to_freemo54(true));
  CHECK(nose.conf(1, freemo54_index::nose) == 1);
  CHECK(nose.at(1, freemo54_index::nose, 0) == doctest::Approx(0.6 * 50 + 0.4 * 60));
}

}  // namespace test_motion_io
