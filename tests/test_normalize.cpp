// Pose normalisation (freemo/motion/normalize.hpp): localisation and z-score statistics against hand computations,
// exact round trips, and the checkpoint / norm_stats.npy conversions with their error cases.
#include <doctest/doctest.h>

#include <cmath>
#include <filesystem>
#include <limits>
#include <string>
#include <unistd.h>
#include <vector>

#include <xtensor/xview.hpp>

#include "freemo/io/checkpoint.hpp"
#include "freemo/io/npy.hpp"
#include "freemo/motion/normalize.hpp"

// Everything below is in its own namespace: tests/CMakeLists.txt compiles this file together with others as
// one translation unit, where file-local names of different files must not meet.
namespace test_normalize {

using namespace freemo;
using namespace freemo::motion;
namespace fs = std::filesystem;

namespace {
fs::path temp_dir() {
  fs::path d = fs::temp_directory_path() / ("freemo-normalize-test-" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d;
}

/// A small clip of 3 frames x 3 points (Nose, Neck, Other) in pixels, values picked by hand.
Tensor<double> pixel_clip() {
  // frame: nose (x, y), neck (x, y), other (x, y)
  return Tensor<double>{{100, 50, 100, 90, 160, 130},   // |neck_y - nose_y| = 40
                        {104, 62, 102, 92, 150, 140},   // 30
                        {98, 45, 99, 95, 120, 100}};    // 50  -> mean 40
}

/// Deterministic pseudo-random frames (N, D).
Tensor<double> wavy(std::size_t n, std::size_t d, double phase) {
  Tensor<double> t = Tensor<double>::from_shape({n, d});
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = 0; j < d; ++j)
      t(i, j) = std::sin(0.37 * static_cast<double>(i) + 1.3 * static_cast<double>(j) + phase) * (1.0 + 0.1 * j) +
                (j % 2 ? -1.0 : 0.5);
  return t;
}

double max_abs_diff(const Tensor<double>& a, const Tensor<double>& b) {
  REQUIRE(a.shape() == b.shape());
  double m = 0;
  for (std::size_t i = 0; i < a.size(); ++i) m = std::max(m, std::abs(a.data()[i] - b.data()[i]));
  return m;
}
}  // namespace

TEST_CASE("localisation: neck centring per frame and the clip's mean |neck_y - nose_y|, by hand") {
  const Tensor<double> clip = pixel_clip();
  CHECK(neck_nose_scale(clip) == doctest::Approx(40.0).epsilon(1e-15));
  const Localized<double> loc = localize(clip);
  REQUIRE(loc.scale == 40.0);
  // frame 1: nose (104 - 102, 62 - 92) / 40 = (0.05, -0.75); other (150 - 102, 140 - 92) / 40 = (1.2, 1.2)
  CHECK(loc.frames(1, 0) == doctest::Approx(0.05).epsilon(1e-14));
  CHECK(loc.frames(1, 1) == doctest::Approx(-0.75).epsilon(1e-14));
  CHECK(loc.frames(1, 4) == doctest::Approx(1.2).epsilon(1e-14));
  CHECK(loc.frames(1, 5) == doctest::Approx(1.2).epsilon(1e-14));
  for (std::size_t t = 0; t < 3; ++t) {  // the neck is exactly (0, 0) in every frame
    CHECK(loc.frames(t, 2) == 0.0);
    CHECK(loc.frames(t, 3) == 0.0);
  }
  // Other indices: the "nose" is point 2 and the neck point 0 (x offset ignored, only y).
  LocalizeOptions opt;
  opt.neck = 0;
  opt.nose = 2;
  CHECK(neck_nose_scale(clip, opt) == doctest::Approx((80.0 + 78.0 + 55.0) / 3.0).epsilon(1e-15));
  // float works too.
  const Tensor<float> clipf = xt::cast<float>(clip);
  CHECK(localize(clipf).scale == 40.0f);
}

TEST_CASE("localisation refuses what it cannot scale") {
  Tensor<double> flat = pixel_clip();
  for (std::size_t t = 0; t < 3; ++t) flat(t, 1) = flat(t, 3);  // nose at the neck's height: scale 0
  CHECK_THROWS_AS(neck_nose_scale(flat), value_error);
  CHECK_THROWS_AS(localize(pixel_clip(), 0.0), value_error);
  CHECK_THROWS_AS(localize(pixel_clip(), std::numeric_limits<double>::quiet_NaN()), value_error);
  Tensor<double> nan = pixel_clip();
  nan(2, 4) = std::numeric_limits<double>::quiet_NaN();
  CHECK_THROWS_AS(localize(nan), value_error);
  CHECK_THROWS_AS(neck_nose_scale(Tensor<double>::from_shape({0, 6})), shape_error);
  CHECK_THROWS_AS(neck_nose_scale(Tensor<double>::from_shape({3, 5})), shape_error);
  CHECK_THROWS_AS(neck_nose_scale(Tensor<double>::from_shape({3, 2, 3})), shape_error);
  LocalizeOptions far;
  far.neck = 3;
  CHECK_THROWS_AS(neck_nose_scale(pixel_clip(), far), value_error);
}

TEST_CASE("localising a Motion finds Neck and Nose by name") {
  Skeleton s;
  s.name = "three";
  s.joints = {"Other", "Nose", "Neck"};
  s.parents = {-1, -1, -1};
  Motion<double> m = Motion<double>::zeros(s, 2);
  // Nose y 10 / 20, neck y 30 / 30: scale (20 + 10) / 2 = 15
  m.at(0, 1, 1) = 10;
  m.at(1, 1, 1) = 20;
  m.at(0, 2, 1) = 30;
  m.at(1, 2, 1) = 30;
  m.at(0, 0, 0) = 45;
  const auto loc = localize(m);
  CHECK(loc.scale == 15.0);
  CHECK(loc.frames(0, 0) == 3.0);          // Other x: (45 - 0) / 15
  CHECK(loc.frames(0, 3) == doctest::Approx(-20.0 / 15.0));  // Nose y: (10 - 30) / 15
}

TEST_CASE("global_xy statistics (official \"new\"): one mean and population std for x and one for y, by hand") {
  // 2 frames x 2 points: x values {0, 2, 4, 6} -> mean 3, var (9+1+1+9)/4 = 5; y values {1, 1, 1, 1} -> std 0 -> 1e-9
  const Tensor<double> f{{0, 1, 2, 1}, {4, 1, 6, 1}};
  const NormStats<double> s = fit_norm_stats(f, NormMethod::global_xy);
  REQUIRE(s.dims() == 4);
  CHECK(s.method == NormMethod::global_xy);
  for (std::size_t p = 0; p < 2; ++p) {
    CHECK(s.mean(2 * p) == 3.0);
    CHECK(s.stddev(2 * p) == doctest::Approx(std::sqrt(5.0)).epsilon(1e-15));
    CHECK(s.mean(2 * p + 1) == 1.0);
    CHECK(s.stddev(2 * p + 1) == 1e-9);
  }
  // Several clips are pooled frame by frame: splitting the frames changes nothing.
  const std::vector<Tensor<double>> parts{Tensor<double>{{0, 1, 2, 1}}, Tensor<double>{{4, 1, 6, 1}}};
  const NormStats<double> s2 = fit_norm_stats(std::span<const Tensor<double>>(parts), NormMethod::global_xy);
  CHECK(max_abs_diff(s.mean, s2.mean) == 0.0);
  CHECK(max_abs_diff(s.stddev, s2.stddev) == 0.0);
}

TEST_CASE("per_dim statistics (official \"old\"), by hand") {
  const Tensor<double> f{{0, 1, 2, 5}, {4, 1, 6, 9}, {2, 1, 10, 7}};
  const NormStats<double> s = fit_norm_stats(f, NormMethod::per_dim);
  CHECK(s.method == NormMethod::per_dim);
  CHECK(s.mean(0) == 2.0);
  CHECK(s.stddev(0) == doctest::Approx(std::sqrt(8.0 / 3.0)).epsilon(1e-15));
  CHECK(s.mean(1) == 1.0);
  CHECK(s.stddev(1) == 1e-9);
  CHECK(s.mean(2) == 6.0);
  CHECK(s.stddev(2) == doctest::Approx(std::sqrt(32.0 / 3.0)).epsilon(1e-15));
  CHECK(s.mean(3) == 7.0);
  CHECK(s.stddev(3) == doctest::Approx(std::sqrt(8.0 / 3.0)).epsilon(1e-15));
  // normalize: (4 - 2) / sqrt(8/3)
  const Tensor<double> n = s.normalize(f);
  CHECK(n(1, 0) == doctest::Approx(2.0 / std::sqrt(8.0 / 3.0)).epsilon(1e-15));
  CHECK(n(1, 1) == 0.0);  // constant dimension: (1 - 1) / 1e-9
}

TEST_CASE("normalize and denormalize are exact inverses; the channel-first forms agree with the last-axis forms") {
  const Tensor<double> f = wavy(40, 108, 0.2);
  for (NormMethod m : {NormMethod::global_xy, NormMethod::per_dim}) {
    const NormStats<double> s = fit_norm_stats(f, m);
    const Tensor<double> n = s.normalize(f);
    CHECK(max_abs_diff(s.denormalize(n), f) < 1e-13);
    // z-scored data of the fitted method: per_dim -> every dimension has mean 0; global -> pooled x has mean 0.
    double mx = 0;
    for (std::size_t t = 0; t < 40; ++t)
      for (std::size_t j = 0; j < 108; j += 2) mx += n(t, j);
    CHECK(std::abs(mx / (40 * 54)) < 1e-13);
    // (B, D, T): two windows of 20 frames.
    Tensor<double> ch = Tensor<double>::from_shape({2, 108, 20});
    for (std::size_t b = 0; b < 2; ++b)
      for (std::size_t j = 0; j < 108; ++j)
        for (std::size_t t = 0; t < 20; ++t) ch(b, j, t) = f(b * 20 + t, j);
    const Tensor<double> nch = s.normalize_channels(ch);
    for (std::size_t b = 0; b < 2; ++b)
      for (std::size_t j = 0; j < 108; ++j)
        for (std::size_t t = 0; t < 20; ++t) REQUIRE(nch(b, j, t) == n(b * 20 + t, j));
    CHECK(max_abs_diff(s.denormalize_channels(nch), ch) < 1e-13);
    // (D, T) too.
    Tensor<double> one = xt::view(ch, 0);
    CHECK(max_abs_diff(s.normalize_channels(one), Tensor<double>(xt::view(nch, 0))) == 0.0);
  }
  // float.
  const Tensor<float> ff = xt::cast<float>(f);
  const NormStats<float> sf = fit_norm_stats(ff);
  const Tensor<float> back = sf.denormalize(sf.normalize(ff));
  for (std::size_t i = 0; i < ff.size(); ++i) REQUIRE(std::abs(back.data()[i] - ff.data()[i]) < 1e-5f);
}

TEST_CASE("statistics refuse wrong shapes and empty input") {
  const NormStats<double> s = fit_norm_stats(wavy(5, 8, 0.0));
  CHECK_THROWS_AS(s.normalize(Tensor<double>::from_shape({3, 6})), shape_error);
  CHECK_THROWS_AS(s.normalize_channels(Tensor<double>::from_shape({2, 6, 4})), shape_error);
  CHECK_THROWS_AS(s.normalize_channels(Tensor<double>::from_shape({8})), shape_error);
  CHECK_THROWS_AS(NormStats<double>{}.normalize(Tensor<double>::from_shape({3, 8})), value_error);
  CHECK_THROWS_AS(fit_norm_stats(std::span<const Tensor<double>>()), value_error);
  const std::vector<Tensor<double>> mixed{wavy(3, 8, 0), wavy(3, 6, 0)};
  CHECK_THROWS_AS(fit_norm_stats(std::span<const Tensor<double>>(mixed)), shape_error);
  Tensor<double> nan = wavy(3, 8, 0);
  nan(1, 1) = std::numeric_limits<double>::infinity();
  CHECK_THROWS_AS(fit_norm_stats(nan), value_error);
}

TEST_CASE("statistics travel in a checkpoint as named extra tensors and come back exactly") {
  const fs::path dir = temp_dir();
  for (NormMethod m : {NormMethod::global_xy, NormMethod::per_dim}) {
    const NormStats<double> s = fit_norm_stats(wavy(30, 108, 1.0), m);
    io::Checkpoint ckpt{"test", {}, s.to_stored_tensors()};
    io::save_checkpoint(dir / "norm.ckpt", ckpt);
    const io::Checkpoint back = io::load_checkpoint(dir / "norm.ckpt");
    REQUIRE(back.find("norm_stats.mean"));
    CHECK(back.find("norm_stats.mean")->shape == Shape{108});
    const NormStats<double> r = norm_stats_from_checkpoint<double>(back);
    CHECK(r.method == m);
    CHECK(max_abs_diff(r.mean, s.mean) == 0.0);
    CHECK(max_abs_diff(r.stddev, s.stddev) == 0.0);
    // float storage read as float, another prefix.
    const NormStats<float> sf = fit_norm_stats(Tensor<float>(xt::cast<float>(wavy(30, 108, 1.0))), m);
    const auto tf = sf.to_stored_tensors("model.norm.");
    const NormStats<float> rf = norm_stats_from_stored_tensors<float>(tf, "model.norm.");
    CHECK(rf.method == m);
    for (std::size_t i = 0; i < 108; ++i) REQUIRE(rf.stddev(i) == sf.stddev(i));
  }
  const NormStats<double> s = fit_norm_stats(wavy(30, 108, 1.0));
  auto t = s.to_stored_tensors();
  CHECK_THROWS_AS(norm_stats_from_stored_tensors<double>(t, "other."), format_error);
  auto no_std = t;
  no_std.erase(no_std.begin() + 1);
  CHECK_THROWS_WITH_AS(norm_stats_from_stored_tensors<double>(no_std), doctest::Contains("norm_stats.std"),
                       format_error);
  auto zero = t;
  std::vector<double> sd = zero[1].values<double>();
  sd[7] = 0;
  zero[1] = io::StoredTensor::from<double>("norm_stats.std", io::TensorKind::extra, Shape{108}, sd);
  CHECK_THROWS_WITH_AS(norm_stats_from_stored_tensors<double>(zero), doctest::Contains("std[7]"), format_error);
  auto bad_method = t;
  bad_method[2] = io::StoredTensor::scalar_value("norm_stats.method", 3.0);
  CHECK_THROWS_AS(norm_stats_from_stored_tensors<double>(bad_method), format_error);
  auto no_method = t;
  no_method.pop_back();
  CHECK(norm_stats_from_stored_tensors<double>(no_method).method == NormMethod::global_xy);  // inferred
  fs::remove_all(dir);
}

TEST_CASE("norm_stats.npy in the official layout (2, 1, 1, D), and the other accepted shapes") {
  const fs::path dir = temp_dir();
  const NormStats<double> s = fit_norm_stats(wavy(30, 108, 2.0), NormMethod::per_dim);
  save_norm_stats_npy(dir / "norm_stats.npy", s);
  const Tensor<double> raw = io::load_npy<double>(dir / "norm_stats.npy");
  REQUIRE(raw.shape() == std::vector<std::size_t>{2, 1, 1, 108});
  CHECK(raw(0, 0, 0, 5) == s.mean(5));
  CHECK(raw(1, 0, 0, 5) == s.stddev(5));
  const NormStats<double> r = load_norm_stats_npy<double>(dir / "norm_stats.npy");
  CHECK(r.method == NormMethod::per_dim);
  CHECK(max_abs_diff(r.mean, s.mean) == 0.0);
  CHECK(max_abs_diff(r.stddev, s.stddev) == 0.0);
  // The method of a global file is recognised.
  save_norm_stats_npy(dir / "global.npy", fit_norm_stats(wavy(30, 108, 2.0)));
  CHECK(load_norm_stats_npy<float>(dir / "global.npy").method == NormMethod::global_xy);
  // (2, D) and (2, 1, D) are read; anything else is a format_error naming the file.
  Tensor<double> two = Tensor<double>::from_shape({2, 4});
  two = Tensor<double>{{0, -1, 0.5, -2}, {1, 2, 3, 4}};
  io::save_npy(dir / "two.npy", two);
  const NormStats<double> t2 = load_norm_stats_npy<double>(dir / "two.npy");
  CHECK(t2.mean(3) == -2.0);
  CHECK(t2.stddev(2) == 3.0);
  Tensor<double> three = Tensor<double>::from_shape({2, 1, 4});
  std::copy(two.data(), two.data() + 8, three.data());
  io::save_npy(dir / "three.npy", three);
  CHECK(load_norm_stats_npy<double>(dir / "three.npy").stddev(1) == 2.0);
  io::save_npy(dir / "bad.npy", Tensor<double>::from_shape({3, 1, 1, 108}));
  CHECK_THROWS_WITH_AS(load_norm_stats_npy<double>(dir / "bad.npy"), doctest::Contains("bad.npy"), format_error);
  io::save_npy(dir / "odd.npy", Tensor<double>::from_shape({2, 3}));
  CHECK_THROWS_AS(load_norm_stats_npy<double>(dir / "odd.npy"), format_error);
  Tensor<double> neg = two;
  neg(1, 0) = -1;
  io::save_npy(dir / "neg.npy", neg);
  CHECK_THROWS_WITH_AS(load_norm_stats_npy<double>(dir / "neg.npy"), doctest::Contains("std[0]"), format_error);
  CHECK_THROWS_AS(load_norm_stats_npy<double>(dir / "missing.npy"), io_error);
  fs::remove_all(dir);
}

}  // namespace test_normalize
