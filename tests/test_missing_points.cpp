// Missing points (confidence 0) end to end, on a capture skeleton without face joints
// (tests/fixtures/motion/capture_noface.bvh: the dataset fixture clip_a lifted to a ZEGGS-named 3D skeleton, made by
// make_capture_bvh.py): retargeting and projection give back clip_a with the eyes and ears missing (and the nose
// too unless it is approximated) and the body wrists at the hand roots; .npy, JSON and CSV keep them missing and BVH
// export refuses them; localisation refuses a missing neck or nose with the file and frame named; the dataset's
// scale and labels are clip_a's (the numpy expectations of tests/fixtures/dataset), its statistics leave the missing
// values out, its batches hold them at 0 with confidence 0; the pose-mode L_rec leaves them out (official), every
// term does with LossOptions::mask_missing; a model trained on it records them and generates them as NaN, whatever
// the initial pose holds there; the renderer draws none of them.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include "freemo/io/npy.hpp"
#include "freemo/model/generate.hpp"
#include "freemo/model/train.hpp"
#include "freemo/model/trained.hpp"
#include "freemo/motion/bvh.hpp"
#include "freemo/motion/csv.hpp"
#include "freemo/motion/dataset.hpp"
#include "freemo/motion/json_motion.hpp"
#include "freemo/motion/motion_file.hpp"
#include "freemo/motion/npy_motion.hpp"
#include "freemo/motion/project.hpp"
#include "freemo/motion/retarget.hpp"
#include "freemo/render/scene.hpp"
#include "tiny_freemo.hpp"

namespace test_missing_points {

using namespace freemo;
using namespace freemo::motion;
namespace fs = std::filesystem;

const fs::path fixtures = freemo::test::source_dir() / "tests" / "fixtures";
const std::vector<std::size_t> face = {freemo54_index::nose, 8, 9, 10, 11};  // nose, eyes, ears
const std::vector<std::size_t> eyes_ears = {8, 9, 10, 11};

Motion<float> capture_2d(bool approximate_nose) {
  const MotionSet<float> set = load_motions<float>(fixtures / "motion" / "capture_noface.bvh");
  REQUIRE(set.size() == 1);
  return project_2d(retarget(set[0], bvh_to_freemo54(approximate_nose)));
}

fs::path temp_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("freemo_missing_points_" + name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

/// A manifest of the fixture's speech_a.wav and `motion` (written as .npy) as the training clip.
fs::path write_clip(const fs::path& dir, const Motion<float>& m) {
  save_motions(dir / "capture.npy", MotionSet<float>{m});
  const fs::path manifest = dir / "manifest.txt";
  std::ofstream(manifest) << '"' << (fixtures / "audio" / "speech_a.wav").string() << "\" capture.npy train\n";
  return manifest;
}

bool missing(const Motion<float>& m, std::size_t p) {
  for (std::size_t f = 0; f < m.frames(); ++f)
    if (m.conf(f, p) != 0) return false;
  return true;
}

TEST_CASE("a capture skeleton without face joints: retargeted, projected, written and read back") {
  const Motion<float> m = capture_2d(true);
  const Tensor<double> clip_a = io::load_npy<double>(fixtures / "dataset" / "clip_a.npy");
  REQUIRE(m.frames() == 80);
  REQUIRE(m.points() == 54);
  double err = 0;
  for (std::size_t f = 0; f < 80; ++f)
    for (std::size_t p = 0; p < 54; ++p) {
      if (std::find(eyes_ears.begin(), eyes_ears.end(), p) != eyes_ears.end()) {
        CHECK(m.conf(f, p) == 0);
        continue;
      }
      REQUIRE(m.conf(f, p) == 1);
      // One wrist joint for the body's wrist and the hand's root: both are clip_a's hand root.
      const std::size_t q = p == freemo54_index::r_wrist   ? freemo54_index::right_hand
                            : p == freemo54_index::l_wrist ? freemo54_index::left_hand
                                                           : p;
      for (std::size_t a = 0; a < 2; ++a) err = std::max(err, std::abs(m.at(f, p, a) - clip_a(f, 2 * q + a)));
    }
  CHECK(err < 1e-3);  // pixels; the BVH holds 6 decimals
  const Motion<float> no_nose = capture_2d(false);
  for (std::size_t p : face) CHECK(missing(no_nose, p));

  const fs::path dir = temp_dir("formats");
  SUBCASE(".npy writes NaN for a missing point and reads it back missing") {
    save_motions(dir / "m.npy", MotionSet<float>{m});
    const Tensor<float> raw = io::load_npy<float>(dir / "m.npy");
    REQUIRE(raw.shape() == Shape{80, 54, 2});
    CHECK(std::isnan(raw(0, 8, 0)));
    CHECK(std::isnan(raw(79, 11, 1)));
    CHECK(std::isfinite(raw(0, 0, 1)));
    const Motion<float> back = load_motions<float>(dir / "m.npy")[0];
    for (std::size_t p = 0; p < 54; ++p)
      CHECK(missing(back, p) == (std::find(eyes_ears.begin(), eyes_ears.end(), p) != eyes_ears.end()));
    CHECK(back.at(5, 4, 0) == m.at(5, 4, 0));
  }
  SUBCASE("official JSON writes null for a missing point and reads it back missing") {
    save_motions(dir / "m.json", MotionSet<float>{m});
    std::ifstream in(dir / "m.json");
    const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    CHECK(text.find("null") != std::string::npos);
    const Motion<float> back = load_motions<float>(dir / "m.json")[0];
    for (std::size_t p : eyes_ears) CHECK(missing(back, p));
    CHECK_FALSE(missing(back, freemo54_index::nose));
  }
  SUBCASE("CSV keeps the confidences") {
    save_motions(dir / "m.csv", MotionSet<float>{m});
    const Motion<float> back = load_motions<float>(dir / "m.csv")[0];
    for (std::size_t p : eyes_ears) CHECK(missing(back, p));
    CHECK(back.conf(3, freemo54_index::l_wrist) == 1);
  }
  SUBCASE("BVH export refuses a missing point") {
    Motion<float> m3 = retarget(load_motions<float>(fixtures / "motion" / "capture_noface.bvh")[0],
                                bvh_to_freemo54(true));
    CHECK_THROWS_WITH_AS(save_motions(dir / "m.bvh", MotionSet<float>{m3}),
                         doctest::Contains("point 'REye' is missing in frame 0"), value_error);
    CHECK_FALSE(fs::exists(dir / "m.bvh"));
  }
  fs::remove_all(dir);
}

TEST_CASE("localisation refuses a missing neck or nose, naming the source and the frame") {
  const Motion<float> no_nose = capture_2d(false);
  CHECK_THROWS_WITH_AS(localize(no_nose, "motion file 'x.npy'"),
                       doctest::Contains("motion file 'x.npy': the Nose is missing in every frame"), value_error);
  Motion<float> m = capture_2d(true);
  m.conf(3, freemo54_index::neck) = 0;
  m.conf(7, freemo54_index::neck) = 0;
  CHECK_THROWS_WITH_AS(localize(m, "clip"), doctest::Contains("clip: the Neck is missing in frame 3 (2 of 80 frames)"),
                       value_error);
  // A nose missing in some frames: the scale is the mean over the frames that have one.
  Motion<float> part = capture_2d(true);
  double sum = 0;
  for (std::size_t f = 0; f < 80; ++f) {
    if (f % 3 == 0) {
      part.conf(f, freemo54_index::nose) = 0;
      part.at(f, freemo54_index::nose, 1) = 1e6f;  // whatever a missing point holds is never read
      continue;
    }
    sum += std::abs(static_cast<double>(part.at(f, 1, 1)) - part.at(f, 0, 1));
  }
  const Localized<float> l = localize(part);
  CHECK(l.scale == doctest::Approx(sum / (80 - 27)).epsilon(1e-6));
  CHECK(l.frames(0, 0) == 0);  // the missing nose of frame 0 sits at the neck
  CHECK(l.frames(0, 1) == 0);
  CHECK(l.frames(1, 1) != 0);

  // Through the dataset: the manifest line and the file are named.
  const fs::path dir = temp_dir("refused");
  const fs::path manifest = write_clip(dir, no_nose);
  CHECK_THROWS_WITH_AS(Dataset<float>::load(load_manifest(manifest), freemo::test::tiny_dataset_options()),
                       doctest::Contains("manifest.txt:1: motion file '"), value_error);
  CHECK_THROWS_WITH_AS(Dataset<float>::load(load_manifest(manifest), freemo::test::tiny_dataset_options()),
                       doctest::Contains("capture.npy': the Nose is missing in every frame"), value_error);
  fs::remove_all(dir);
}

TEST_CASE("training windows: clip_a's scale and labels, statistics and batches without the missing points") {
  const fs::path dir = temp_dir("dataset");
  const Dataset<float> d =
      Dataset<float>::load(load_manifest(write_clip(dir, capture_2d(true))), freemo::test::tiny_dataset_options());
  const Clip<float>& c = d.clips()[0];
  const double scale = io::load_npy<double>(fixtures / "dataset" / "expected" / "clip_a_scale.npy")(0);
  CHECK(c.scale == doctest::Approx(scale).epsilon(1e-5));
  const Tensor<double> labels = io::load_npy<double>(fixtures / "dataset" / "expected" / "clip_a_labels.npy");
  const auto w = d.windows(Split::train);
  REQUIRE(w.size() == labels.size());
  for (std::size_t k = 0; k < w.size(); ++k) CHECK(w[k].label == static_cast<int>(labels(k)));
  CHECK(absent_points(d) == eyes_ears);

  // Statistics: the same as fitted, without confidences, on the present points' columns alone.
  std::vector<std::size_t> keep;
  for (std::size_t j = 0; j < 108; ++j)
    if (std::find(eyes_ears.begin(), eyes_ears.end(), j / 2) == eyes_ears.end()) keep.push_back(j);
  Tensor<float> present = Tensor<float>::from_shape({c.frames.shape()[0], keep.size()});
  for (std::size_t t = 0; t < c.frames.shape()[0]; ++t)
    for (std::size_t k = 0; k < keep.size(); ++k) present(t, k) = c.frames(t, keep[k]);
  const NormStats<float> ref = fit_norm_stats(present);
  CHECK(d.stats().mean(0) == doctest::Approx(ref.mean(0)).epsilon(1e-6));
  CHECK(d.stats().mean(1) == doctest::Approx(ref.mean(1)).epsilon(1e-6));
  CHECK(d.stats().stddev(0) == doctest::Approx(ref.stddev(0)).epsilon(1e-6));
  CHECK(d.stats().stddev(1) == doctest::Approx(ref.stddev(1)).epsilon(1e-6));

  Batch<float> b;
  d.fill(w.subspan(0, 3), b);
  for (std::size_t k = 0; k < 3; ++k)
    for (std::size_t t = 0; t < 25; ++t) {
      CHECK(b.poses(k, 16, t) == 0);  // REye x
      CHECK(b.pre_poses(k, 23, t) == 0);  // LEar y
      CHECK(b.conf(k, 16, t) == 0);
      CHECK(b.pre_conf(k, 23, t) == 0);
      CHECK(b.conf(k, 8, t) == 1);  // RWrist
    }
  const Tensor<float> mean = mean_frame(d);
  CHECK(mean(16) == 0);
  CHECK(mean(17) == 0);
  CHECK(mean(8) != 0);
  fs::remove_all(dir);
}

TEST_CASE("the losses: the official trans-mode mask by default; every term without missing points on request") {
  using Net = freemo::test::TinyFreeMo;
  model::Parameters<Net> params(Net{}, 11);
  const fs::path dir = temp_dir("losses");
  const Dataset<float> d =
      Dataset<float>::load(load_manifest(write_clip(dir, capture_2d(true))), freemo::test::tiny_dataset_options());
  Batch<float> b;
  d.fill(d.windows(Split::train, 0).subspan(0, 2), b);
  for (model::Mode mode : {model::Mode::zero, model::Mode::trans}) {
    CAPTURE(static_cast<int>(mode));
    model::Window<float> in;
    in.history = b.pre_poses;
    in.future = b.poses;
    in.confidence = b.conf;
    in.history_confidence = b.pre_conf;
    in.audio = b.audio;
    in.noise = Tensor<float>::from_shape({2, Net::latent_dim});
    in.noise.fill(0.5f);
    typename Net::Workspace ws;
    model::Outputs<float> out;
    params.net().forward_pass(model::Context{}, params.weights(), mode, in, out, ws);
    model::LossOptions opt = model::paper_loss_options();
    // Default (official): only the trans-mode L_rec masks them; moving them changes the other terms.
    const model::LossTerms official = Net::loss(mode, in, out, opt, 500, nullptr);
    model::Window<float> shifted = in;
    for (std::size_t k = 0; k < 2; ++k)
      for (std::size_t t = 0; t < 25; ++t) shifted.future(k, 16, t) = 7.0f;
    const model::LossTerms official_shifted = Net::loss(mode, shifted, out, opt, 500, nullptr);
    if (mode == model::Mode::trans) CHECK(official_shifted.rec == official.rec);
    else CHECK(official_shifted.rec != official.rec);
    CHECK(official_shifted.reg != official.reg);
    opt.mask_missing = true;
    model::LossGradients<float> g;
    const model::LossTerms a = Net::loss(mode, in, out, opt, 500, &g);
    if (mode == model::Mode::trans) CHECK(a.rec == official.rec);
    // Whatever the ground truth holds at a missing point changes no term.
    model::Window<float> moved = in;
    for (std::size_t k = 0; k < 2; ++k)
      for (std::size_t t = 0; t < 25; ++t) moved.future(k, 16, t) = moved.history(k, 23, t) = 7.0f;
    const model::LossTerms m = Net::loss(mode, moved, out, opt, 500, nullptr);
    CHECK(m.rec == a.rec);
    CHECK(m.rhythm == a.rhythm);
    CHECK(m.reg == a.reg);
    CHECK(m.velocity == a.velocity);
    CHECK(m.total == a.total);
    for (std::size_t t = 0; t < 25; ++t) CHECK(g.prediction(0, 16, t) == 0);
    // With every point present the masks are not used: the same terms as without confidences.
    model::Window<float> all = in;
    all.confidence.fill(1.0f);
    all.history_confidence.fill(1.0f);
    model::Window<float> none = in;
    none.confidence = Tensor<float>();
    none.history_confidence = Tensor<float>();
    const model::LossTerms x = Net::loss(mode, all, out, opt, 500, nullptr);
    const model::LossTerms y = Net::loss(mode, none, out, opt, 500, nullptr);
    CHECK(x.total == y.total);
    CHECK(x.total != a.total);
  }
  fs::remove_all(dir);
}

TEST_CASE("a model trained on it records the absent points and generates them missing; the renderer skips them") {
  using Net = freemo::test::TinyFreeMo;
  const fs::path dir = temp_dir("generate");
  const Dataset<float> d =
      Dataset<float>::load(load_manifest(write_clip(dir, capture_2d(true))), freemo::test::tiny_dataset_options());
  model::Parameters<Net> params(Net{}, 3);
  model::TrainOptions to;
  to.batch = 4;
  to.threads = 1;
  to.lr = 1e-3;
  model::Trainer<Net> trainer(params, d, to);
  const double first = trainer.step().total;
  for (int i = 0; i < 5; ++i) trainer.step();
  CHECK(std::isfinite(first));

  model::ModelCard<float> card;
  card.preset = "tiny";
  card.features = "psf_paper";
  card.stats = d.stats();
  card.mean_pose = mean_frame(d);
  card.absent_points = absent_points(d);
  model::save_trained(dir / "m.freemo", params, card);
  const model::ModelCard<float> back = model::model_card<float>(io::load_checkpoint(dir / "m.freemo"));
  CHECK(back.absent_points == eyes_ears);
  CHECK(back.metadata.at("freemo.absent_points") == "8,9,10,11");

  const Tensor<float> features = d.clips()[0].features;
  model::GenerateOptions go = model::generate_options(back, 2, 4);
  const Tensor<float> initial = back.mean_pose_chunk();
  const Tensor<float> out =
      model::generate(params.net(), params.weights(), back.stats, features, 4, {1, 0}, initial, go);
  REQUIRE(out.shape() == Shape{2, 50, 108});
  for (std::size_t r = 0; r < 100; ++r)
    for (std::size_t j = 0; j < 108; ++j) {
      const bool absent = std::find(eyes_ears.begin(), eyes_ears.end(), j / 2) != eyes_ears.end();
      CHECK(std::isnan(out.data()[r * 108 + j]) == absent);
    }
  // The absent points of the initial pose are never read: NaN there (as generation writes them) gives the same.
  Tensor<float> nan_initial = initial;
  for (std::size_t t = 0; t < 25; ++t)
    nan_initial(t, 16) = nan_initial(t, 23) = std::numeric_limits<float>::quiet_NaN();
  const Tensor<float> again =
      model::generate(params.net(), params.weights(), back.stats, features, 4, {1, 0}, nan_initial, go);
  bool same = true;
  for (std::size_t i = 0; i < out.size(); ++i)
    same = same && (out.data()[i] == again.data()[i] || (std::isnan(out.data()[i]) && std::isnan(again.data()[i])));
  CHECK(same);

  // Written as freemo generate writes it, read as freemo render reads it: the points are missing and not drawn.
  io::save_npy(dir / "gen.npy", out);
  const MotionSet<float> samples = load_motions<float>(dir / "gen.npy");
  REQUIRE(samples.size() == 2);
  for (std::size_t p = 0; p < 54; ++p)
    CHECK(missing(samples[0], p) == (std::find(eyes_ears.begin(), eyes_ears.end(), p) != eyes_ears.end()));
  Motion<double> shown = Motion<double>::zeros(samples[0].skeleton, samples[0].frames(), samples[0].fps);
  for (std::size_t k = 0; k < shown.positions.size(); ++k) shown.positions.data()[k] = samples[0].positions.data()[k];
  for (std::size_t k = 0; k < shown.confidence.size(); ++k)
    shown.confidence.data()[k] = samples[0].confidence.data()[k];
  const render::Layout scene({render::Panel{"sample", shown}});
  for (std::size_t f = 0; f < scene.frames(); ++f) {
    for (std::size_t p : eyes_ears) CHECK_FALSE(scene.present(0, f, p));
    for (const auto& line : scene.strokes(f).lines) CHECK(std::isfinite(line.x0 + line.y0 + line.x1 + line.y1));
  }
  fs::remove_all(dir);
}

}  // namespace test_missing_points
