// Training (model/train.hpp) on the fixture dataset with a tiny FreeMo: the sharded, threaded step gives the gradient
// of the whole batch's objective; runs are bitwise deterministic for a seed and do not depend on the thread count
// (the shard count fixed); a resumed run ends at the uninterrupted run's model; a NaN stops training with the model
// and the optimiser untouched; the loss falls; validation and the checkpointing loop; trained checkpoints round trip.
#include <doctest/doctest.h>

#include <algorithm>
#include <barrier>
#include <cmath>
#include <filesystem>
#include <limits>
#include <memory>
#include <thread>
#include <vector>

#include <xtensor/xmath.hpp>

#include "freemo/model/train.hpp"
#include "freemo/model/trained.hpp"
#include "tiny_freemo.hpp"

// Everything below is in its own namespace: tests/CMakeLists.txt compiles this file together with others as
// one translation unit, where file-local names of different files must not meet.
namespace test_train {

using namespace freemo;
using namespace freemo::model;
using freemo::test::TinyFreeMo;

namespace {

const motion::Dataset<float>& data() {
  static const motion::Dataset<float> d = freemo::test::fixture_dataset();
  return d;
}

TrainOptions tiny_options(std::size_t threads, std::size_t shards = 0) {
  TrainOptions o;
  o.batch = 4;
  o.seed = 5;
  o.threads = threads;
  o.shards = shards;
  o.lr = 1e-3;
  return o;
}

std::vector<float> params_of(const Parameters<TinyFreeMo>& m) {
  return std::vector<float>(m.parameters().begin(), m.parameters().end());
}

std::vector<float> train_steps(std::size_t threads, std::size_t shards, int steps, bool dropout = true) {
  Parameters<TinyFreeMo> model(TinyFreeMo{}, 3);
  TrainOptions o = tiny_options(threads, shards);
  o.dropout = dropout;
  Trainer<TinyFreeMo> t(model, data(), o);
  for (int i = 0; i < steps; ++i) t.step();
  return params_of(model);
}

double max_rel_diff(std::span<const float> a, std::span<const float> b) {
  double scale = 0, worst = 0;
  for (float v : b) scale = std::max(scale, std::abs(static_cast<double>(v)));
  for (std::size_t i = 0; i < a.size(); ++i)
    worst = std::max(worst, std::abs(static_cast<double>(a[i]) - b[i]) / (std::abs(static_cast<double>(b[i])) + scale));
  return worst;
}

}  // namespace

TEST_CASE("the fixture gives both labels in its training split") {
  CHECK(data().windows(motion::Split::train, 1).size() >= 8);
  CHECK(data().windows(motion::Split::train, 0).size() >= 8);
}

TEST_CASE("the training mean pose (the default initial pose) is the mean over the training clips' frames") {
  const Tensor<float> m = motion::mean_frame(data());
  REQUIRE(m.shape() == Shape{108});
  // Independently: xtensor's mean over the frames of the one training clip (clip_a).
  for (const auto& c : data().clips())
    if (c.split == motion::Split::train) {
      const Tensor<double> ref = xt::mean(xt::cast<double>(c.frames), {0});
      for (std::size_t d = 0; d < 108; ++d) CHECK(m(d) == doctest::Approx(ref(d)).epsilon(1e-6));
    }
  CHECK_THROWS_AS(motion::mean_frame(data(), motion::Split{7}), value_error);
}

TEST_CASE("sharded step = gradient of the whole batch's objective") {
  // Reference: the objective of each whole batch in one call, with the noise the trainer draws for step 0.
  Parameters<TinyFreeMo> ref(TinyFreeMo{}, 3);
  TrainOptions o = tiny_options(2, 3);  // 3 shards of a 4-window batch: uneven row ranges
  o.clip_norm = 0;
  o.dropout = false;  // Dropout masks depend on the shard layout
  Rng prng(1);
  motion::EpochPlan plan = motion::plan_epoch(data(), motion::Split::train, o.batch, prng);
  motion::Batch<float> bt, bz;
  data().fill(plan.trans_batch(0), bt);
  data().fill(plan.zero_batch(0), bz);

  ref.zero_grad();
  TinyFreeMo::Workspace ws;
  Outputs<float> out;
  Window<float> wt{bt.pre_poses, bt.poses, bt.conf, bt.audio, {}};
  Rng nrng(train_detail::derive(o.seed, 0, 0x4e4f4953ULL));
  wt.noise = nn::standard_normal<float>({o.batch, TinyFreeMo::latent_dim}, nrng);
  const LossTerms lt = ref.train_objective(nn::Context{}, Mode::trans, wt, o.loss, 1, out, ws);
  Window<float> wz{bz.pre_poses, bz.poses, bz.conf, bz.audio, {}};
  const LossTerms lz = ref.train_objective(nn::Context{}, Mode::zero, wz, o.loss, 1, out, ws);

  Parameters<TinyFreeMo> model(TinyFreeMo{}, 3);
  Trainer<TinyFreeMo> t(model, data(), o);
  const StepReport r = t.step(bt, bz);
  CHECK(r.trans.total == doctest::Approx(lt.total).epsilon(1e-6));
  CHECK(r.zero.total == doctest::Approx(lz.total).epsilon(1e-6));
  CHECK(r.trans.rec == doctest::Approx(lt.rec).epsilon(1e-6));
  CHECK(r.zero.rhythm == doctest::Approx(lz.rhythm).epsilon(1e-6));
  // The shard gradients add up to the whole-batch gradient (float rounding of different summation orders).
  const double d = max_rel_diff(model.gradients(), ref.gradients());
  MESSAGE("sharded vs whole-batch gradient: worst relative difference " << d);
  CHECK(d < 1e-5);
  double norm = 0;
  for (float g : ref.gradients()) norm += static_cast<double>(g) * g;
  CHECK(r.grad_norm == doctest::Approx(std::sqrt(norm)).epsilon(1e-5));
}

TEST_CASE("training is bitwise deterministic and independent of the thread count") {
  const auto a = train_steps(1, 1, 3);
  const auto b = train_steps(1, 1, 3);
  const auto c = train_steps(2, 1, 3);  // two threads over the same shards (one per mode)
  CHECK(a == b);
  CHECK(a == c);
  const auto d = train_steps(2, 2, 3);
  const auto e = train_steps(3, 2, 3);
  CHECK(d == e);  // shards fixed: thread count does not matter
  CHECK(d != a);  // other shards: other Dropout masks and other rounding
  // Without Dropout, other shards train the same model up to float rounding.
  const double r = max_rel_diff(train_steps(2, 2, 3, false), train_steps(1, 1, 3, false));
  MESSAGE("2 shards vs 1 shard, 3 steps without Dropout: worst relative parameter difference " << r);
  CHECK(r < 1e-4);
  // The same seed but another data order is another model.
  Parameters<TinyFreeMo> model(TinyFreeMo{}, 3);
  TrainOptions o = tiny_options(1);
  o.seed = 6;
  Trainer<TinyFreeMo> t(model, data(), o);
  for (int i = 0; i < 3; ++i) t.step();
  CHECK(params_of(model) != a);
}

namespace {

/// A gradient reducer of the test's own (model/gradient_reducer.hpp's contract): N "ranks" as threads of this
/// process, exchanging through shared pointers between barriers. It checks the trainer's side of data-parallel
/// training (which shards each rank runs, the gathered outputs, the ordered sum) without MPI.
struct ThreadRanks {
  struct World {
    explicit World(std::size_t n) : ranks(n), sync(static_cast<std::ptrdiff_t>(n)), data(n), terms(n) {}
    std::size_t ranks;
    std::barrier<> sync;
    std::vector<const void*> data;
    std::vector<std::vector<const void*>> terms;
  };
  std::shared_ptr<World> world;
  std::size_t me = 0;

  [[nodiscard]] std::size_t rank() const { return me; }
  [[nodiscard]] std::size_t ranks() const { return world->ranks; }

  template <class T>
  void all_gather(std::span<T> data, std::span<const std::size_t> offsets) {
    REQUIRE(offsets.size() == world->ranks + 1);
    world->data[me] = data.data();
    world->sync.arrive_and_wait();
    for (std::size_t q = 0; q < world->ranks; ++q)
      if (q != me) {
        const T* src = static_cast<const T*>(world->data[q]);
        std::copy(src + offsets[q], src + offsets[q + 1], data.data() + offsets[q]);
      }
    world->sync.arrive_and_wait();
  }

  template <class T>
  void ordered_sum(std::span<const T* const> local, std::span<const std::size_t> owner, std::span<T> out,
                   std::size_t) {
    world->terms[me].assign(local.begin(), local.end());
    world->sync.arrive_and_wait();
    std::vector<std::size_t> next(world->ranks, 0);
    std::fill(out.begin(), out.end(), T(0));
    for (std::size_t t = 0; t < owner.size(); ++t) {
      const T* src = static_cast<const T*>(world->terms[owner[t]].at(next[owner[t]]++));
      for (std::size_t i = 0; i < out.size(); ++i) out[i] += src[i];
    }
    world->sync.arrive_and_wait();
  }

  template <class T>
  void broadcast(std::span<T> data, std::size_t root) {
    world->data[me] = data.data();
    world->sync.arrive_and_wait();
    if (me != root) std::copy_n(static_cast<const T*>(world->data[root]), data.size(), data.data());
    world->sync.arrive_and_wait();
  }
};
static_assert(check_gradient_reducer<ThreadRanks, float>());

/// `steps` steps by `ranks` ranks (threads), each with its own model copy; every rank's parameters at the end.
std::vector<std::vector<float>> train_on_ranks(std::size_t ranks, std::size_t shards, int steps) {
  auto world = std::make_shared<ThreadRanks::World>(ranks);
  std::vector<std::vector<float>> out(ranks);
  std::vector<std::thread> pool;
  for (std::size_t r = 0; r < ranks; ++r)
    pool.emplace_back([&, r] {
      Parameters<TinyFreeMo> model(TinyFreeMo{}, 3);
      const TrainOptions o = tiny_options(1, shards);
      Trainer<TinyFreeMo, optim::AdamStepLR<float>, ThreadRanks> t(model, data(), o, paper_optimizer<float>(o),
                                                                   ThreadRanks{world, r});
      for (int i = 0; i < steps; ++i) {
        t.step();
        if (r == 0 && i == 0) (void)t.validate();  // rank 0 alone validates, with every shard, between steps
      }
      out[r] = params_of(model);
    });
  for (auto& th : pool) th.join();
  return out;
}

}  // namespace

TEST_CASE("N ranks of a gradient reducer train the model one process trains with the same shards, bit for bit") {
  for (const auto& [ranks, shards] : {std::pair<std::size_t, std::size_t>{2, 2}, {2, 3}, {3, 3}, {2, 4}}) {
    CAPTURE(ranks);
    CAPTURE(shards);
    const std::vector<float> one = train_steps(1, shards, 3);
    const auto all = train_on_ranks(ranks, shards, 3);
    for (std::size_t r = 0; r < ranks; ++r) CHECK(all[r] == one);  // every rank holds the same model
  }
  // The reducer's contract is the shard count's: more ranks than shards is refused.
  Parameters<TinyFreeMo> model(TinyFreeMo{}, 3);
  const TrainOptions o = tiny_options(1, 2);
  auto world = std::make_shared<ThreadRanks::World>(3);
  CHECK_THROWS_WITH_AS((Trainer<TinyFreeMo, optim::AdamStepLR<float>, ThreadRanks>(
                           model, data(), o, paper_optimizer<float>(o), ThreadRanks{world, 0})),
                       doctest::Contains("3 ranks need at least as many shards"), value_error);
}

TEST_CASE("shards_of_rank and rank_of_shard cut the shards into contiguous ranges, one per rank") {
  for (std::size_t shards = 1; shards <= 9; ++shards)
    for (std::size_t ranks = 1; ranks <= shards; ++ranks) {
      std::size_t next = 0;
      for (std::size_t r = 0; r < ranks; ++r) {
        const ShardRange s = shards_of_rank(shards, r, ranks);
        CHECK(s.first == next);
        CHECK(s.last > s.first);  // every rank has a shard
        for (std::size_t k = s.first; k < s.last; ++k) CHECK(rank_of_shard(k, shards, ranks) == r);
        next = s.last;
      }
      CHECK(next == shards);
    }
}

TEST_CASE("without the VAE (latent = false) the posterior stays as initialised and the rest trains") {
  Parameters<TinyFreeMo> model(TinyFreeMo{}, 3);
  const std::vector<float> before = params_of(model);
  TrainOptions o = tiny_options(2);
  o.latent = false;
  Trainer<TinyFreeMo> t(model, data(), o);
  StepReport r;
  for (int i = 0; i < 3; ++i) r = t.step();
  CHECK(r.trans.w_vae == 0);
  CHECK(r.zero.w_vae == 0);
  std::size_t posterior = 0, changed_elsewhere = 0;
  for (const auto& info : model.table().parameters)
    for (std::size_t i = info.offset; i < info.offset + info.size(); ++i) {
      if (info.name.find("posterior.") != std::string::npos) {
        ++posterior;
        REQUIRE(model.parameters()[i] == before[i]);  // zero gradient: Adam leaves it exactly
      } else if (model.parameters()[i] != before[i]) {
        ++changed_elsewhere;
      }
    }
  CHECK(posterior > 0);
  CHECK(changed_elsewhere > 1000);
}

TEST_CASE("bf16 training: TrainOptions::fp32_forward reaches the forward of every shard") {
  if (!nn::bf16_supported()) {
    CHECK_THROWS_AS(nn::require_precision(nn::Precision::bf16), value_error);
    return;
  }
  // A step's loss terms come from its forward alone (the update follows them), so with every forward kept in fp32
  // the first step of a bf16 run reports the fp32 run's terms exactly; with the default selection it does not.
  const Fp32Parts all{ModelPart::encoder, ModelPart::posterior, ModelPart::latent_decoder, ModelPart::decoder,
                      ModelPart::rhythm};
  for (const std::size_t shards : {std::size_t{1}, std::size_t{2}}) {
    CAPTURE(shards);
    auto first_step = [&](nn::Precision p, Fp32Parts keep) {
      Parameters<TinyFreeMo> model(TinyFreeMo{}, 3);
      TrainOptions o = tiny_options(2, shards);
      o.precision = p;
      o.fp32_forward = keep;
      Trainer<TinyFreeMo> t(model, data(), o);
      return t.step();
    };
    const StepReport fp32 = first_step(nn::Precision::fp32, {});
    const StepReport kept = first_step(nn::Precision::bf16, all);
    CHECK(kept.trans.total == fp32.trans.total);
    CHECK(kept.zero.total == fp32.zero.total);
    CHECK(kept.zero.vae == fp32.zero.vae);
    const StepReport partly = first_step(nn::Precision::bf16, default_fp32_forward);
    CHECK(partly.zero.vae == fp32.zero.vae);  // L0 reads only the encoder's and the posterior's outputs
    CHECK(partly.zero.rec != fp32.zero.rec);  // the decoder ran in bf16
  }
}

TEST_CASE("bf16 training: the step's weight cache gives the uncached run bit for bit, at 1 and 2 threads") {
  if (!nn::bf16_supported()) {
    CHECK_THROWS_AS(nn::require_precision(nn::Precision::bf16), value_error);
    return;
  }
  // Each step changes every weight, so a copy kept from the step before would give other products: four steps and
  // a validation pass between them see the converted weights made again each time.
  struct Run {
    std::vector<float> params;
    std::vector<double> totals;
    std::size_t converted = 0;
  };
  auto run = [&](std::size_t threads, std::size_t shards, bool cache) {
    Parameters<TinyFreeMo> model(TinyFreeMo{}, 3);
    TrainOptions o = tiny_options(threads, shards);
    o.precision = nn::Precision::bf16;
    o.bf16_weight_cache = cache;
    Trainer<TinyFreeMo> t(model, data(), o);
    Run r;
    for (int i = 0; i < 4; ++i) {
      r.totals.push_back(t.step().total);
      if (i == 1)
        if (const auto v = t.validate()) r.totals.push_back(v->total);
    }
    r.params = params_of(model);
    r.converted = t.converted_weights();
    return r;
  };
  const std::vector<float> fp32 = train_steps(1, 1, 4);
  const std::size_t one_thread = run(1, 1, true).converted;
  for (const auto& [threads, shards] : {std::pair<std::size_t, std::size_t>{1, 1}, {2, 1}, {2, 2}}) {
    CAPTURE(threads);
    CAPTURE(shards);
    const Run cached = run(threads, shards, true), plain = run(threads, shards, false);
    CHECK(cached.converted > 0);
    CHECK(cached.converted == one_thread);  // the worker threads fill the one cache too
    CHECK(plain.converted == 0);
    CHECK(cached.totals == plain.totals);
    CHECK(cached.params == plain.params);
    CHECK(cached.params != fp32);  // the products ran in bf16
  }
}

TEST_CASE("a resumed run ends at the uninterrupted run's model") {
  const int total = 5;  // crosses an epoch boundary (2 steps an epoch at batch 4)
  const auto straight = train_steps(2, 0, total);
  const auto dir = std::filesystem::temp_directory_path() / "freemo_test_train_resume";
  std::filesystem::create_directories(dir);
  const auto path = dir / "half.freemo";
  ModelCard<float> card;
  card.preset = "tiny";
  card.stats = data().stats();
  card.mean_pose = Tensor<float>::from_shape({108});
  card.mean_pose.fill(0.5f);
  {
    Parameters<TinyFreeMo> model(TinyFreeMo{}, 3);
    Trainer<TinyFreeMo> t(model, data(), tiny_options(2));
    for (int i = 0; i < 2; ++i) t.step();
    save_trained(path, model, card, t.state_tensors());
  }
  Parameters<TinyFreeMo> model(TinyFreeMo{}, 99);  // other initial weights: all must come from the file
  const io::Checkpoint ckpt = load(model, path);
  Trainer<TinyFreeMo> t(model, data(), tiny_options(2));
  t.restore(ckpt);
  CHECK(t.steps_done() == 2);
  while (t.steps_done() < static_cast<std::uint64_t>(total)) t.step();
  CHECK(params_of(model) == straight);
  const ModelCard<float> back = model_card<float>(ckpt, path.string());
  CHECK(back.preset == "tiny");
  CHECK(back.features == "psf_paper");
  CHECK(back.mean_pose(7) == 0.5f);
  CHECK(back.stats.mean(3) == data().stats().mean(3));
  std::filesystem::remove_all(dir);
}

TEST_CASE("a NaN stops training with the model and the optimiser unchanged") {
  Parameters<TinyFreeMo> model(TinyFreeMo{}, 3);
  Trainer<TinyFreeMo> t(model, data(), tiny_options(2));
  t.step();
  model.parameter("pose.encoder.rnn.weight_hh_l0")[0] = std::numeric_limits<float>::quiet_NaN();
  const auto before = params_of(model);
  const std::vector<float> moments(t.optimizer().adam().exp_avg().begin(), t.optimizer().adam().exp_avg().end());
  CHECK_THROWS_AS(t.step(), non_finite_error);
  try {
    t.step();
  } catch (const non_finite_error& e) {
    CHECK(std::string(e.what()).find("not finite") != std::string::npos);
    CHECK(std::string(e.what()).find("step 2") != std::string::npos);
  }
  CHECK(t.steps_done() == 1);
  const auto after = params_of(model);
  CHECK(std::equal(before.begin(), before.end(), after.begin(), [](float x, float y) {
    return (std::isnan(x) && std::isnan(y)) || x == y;
  }));
  CHECK(std::vector<float>(t.optimizer().adam().exp_avg().begin(), t.optimizer().adam().exp_avg().end()) == moments);
}

TEST_CASE("the training loss falls; validation; the checkpointing loop") {
  // A dataset whose validation split is the training clip again (the fixture's own val clip has no c = 1 window).
  std::vector<motion::Clip<float>> clips = data().clips();
  motion::Clip<float> val = clips[0];
  val.split = motion::Split::val;
  clips.resize(1);
  clips.push_back(val);
  motion::DatasetOptions dopt = freemo::test::tiny_dataset_options();
  dopt.stats = motion::NormStats<double>{data().stats().method, xt::cast<double>(data().stats().mean),
                                         xt::cast<double>(data().stats().stddev)};
  const auto d2 = motion::Dataset<float>::from_clips(clips, dopt);
  Parameters<TinyFreeMo> model(TinyFreeMo{}, 3);
  Trainer<TinyFreeMo> t(model, d2, tiny_options(2));
  const auto v0 = t.validate();
  REQUIRE(v0.has_value());
  CHECK(v0->batches == 2);
  const auto v0b = t.validate();
  CHECK(v0b->total == v0->total);  // the same batches and noise every call
  std::vector<double> totals;
  std::vector<std::uint64_t> saved;
  std::size_t validations = 0;
  RunOptions ro;
  ro.steps = 60;
  ro.validate_every = 20;
  ro.checkpoint_every = 25;
  ro.progress = false;
  RunHooks hooks;
  hooks.on_step = [&](const StepReport& r) { totals.push_back(r.total); };
  hooks.on_validation = [&](const ValidationReport&) { ++validations; };
  hooks.save = [&](std::uint64_t s) { saved.push_back(s); };
  run_training(t, ro, hooks);
  REQUIRE(totals.size() == 60);
  CHECK(validations == 3);
  CHECK(saved == std::vector<std::uint64_t>{25, 50, 60});
  double first = 0, last = 0;
  for (int i = 0; i < 5; ++i) first += totals[static_cast<std::size_t>(i)], last += totals[totals.size() - 1 - static_cast<std::size_t>(i)];
  MESSAGE("mean total loss of the first 5 steps " << first / 5 << ", of the last 5 " << last / 5);
  CHECK(last < 0.8 * first);
  const auto v1 = t.validate();
  CHECK(v1->total < v0->total);
}

TEST_CASE("bad configurations are refused with a reason") {
  Parameters<TinyFreeMo> model(TinyFreeMo{}, 3);
  TrainOptions o = tiny_options(1);
  o.batch = 64;  // more than the fixture's 11 windows of each label
  Trainer<TinyFreeMo> big(model, data(), o);  // explicit batches of any size still work; planned steps do not
  CHECK_THROWS_WITH_AS(big.step(), doctest::Contains("a step needs 64 of each"), value_error);
  o = tiny_options(0);
  CHECK_THROWS_AS(Trainer<TinyFreeMo>(model, data(), o), value_error);
  io::Checkpoint empty;
  Trainer<TinyFreeMo> t(model, data(), tiny_options(1));
  CHECK_THROWS_AS(t.restore(empty), format_error);
}

}  // namespace test_train
