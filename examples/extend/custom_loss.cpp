// Extension: a loss term of one's own, matching the acceleration of the ground truth,
//   L_acc = mean over (b, p, t) of (a(pred)_t - a(M_i)_t)^2,  a(x)_t = x_{t+1} - 2 x_t + x_{t-1}, 1 <= t <= T - 2,
// added to the paper's objective in both modes with a weight schedule of its own. It models
// freemo::model::LossTerm (name, weight_at, applies, value with its gradient); the model takes it as
// FreeMo<Pose, Rhythm, PaperObjective<AccelerationLoss>>, and the trainer, the progress bar, the validation pass and
// `freemo train --log`-style reports see it through LossTerms::list without a change.
//   build/bin/extend_custom_loss tests/fixtures/dataset/manifest.txt
#include <cstdio>
#include <exception>
#include <string>

#include "extension_check.hpp"
#include "freemo/model/presets.hpp"

namespace fm = freemo::model;
using freemo::Tensor;

struct AccelerationLoss {
  fm::LossWeight weight{1.0};

  static std::string name() { return "acceleration"; }
  [[nodiscard]] double weight_at(std::uint64_t step) const { return weight.at(step); }
  [[nodiscard]] bool applies(fm::Mode) const { return true; }

  template <class T>
  double value(fm::Mode, const fm::Window<T>& in, const fm::Outputs<T>& out, fm::LossGradients<T>* g) const {
    const Tensor<T>& pred = out.prediction;
    const std::size_t rows = pred.shape()[0] * pred.shape()[1], L = pred.shape()[2];
    if (L < 3) return 0;
    const double n = static_cast<double>(rows * (L - 2));
    if (g) {
      freemo::ensure_shape_like(g->prediction, pred);
      g->prediction.fill(T(0));
    }
    double sum = 0;
    for (std::size_t r = 0; r < rows; ++r) {
      const T* p = pred.data() + r * L;
      const T* m = in.future.data() + r * L;
      for (std::size_t t = 1; t + 1 < L; ++t) {
        const double d = (p[t + 1] - 2 * p[t] + p[t - 1]) - (m[t + 1] - 2 * m[t] + m[t - 1]);
        sum += d * d;
        if (g) {
          const T gd = static_cast<T>(2 * d / n);
          T* gp = g->prediction.data() + r * L;
          gp[t + 1] += gd, gp[t] -= 2 * gd, gp[t - 1] += gd;
        }
      }
    }
    return sum / n;
  }
};

template <class T, class Objective>
using Net = fm::FreeMo<fm::PoseModeBranch<fm::LstmMotionEncoder<108, 16, 8, 8, T>, fm::ResPosteriorEncoder<8, 16, 8, T>,
                                          fm::AddLatentDecoder<8, 8, 8, 16, 16, T>,
                                          fm::LstmMotionDecoder<8, 16, 108, T>, fm::StandardNormalPrior<8, T>>,
                       fm::RhythmicBranch<fm::Audio2Pose<13, 4, 4, 4, 4, 4, 108, 25, T>>, Objective>;
template <class T>
using WithAcceleration = Net<T, fm::PaperObjective<AccelerationLoss>>;

int main(int argc, char** argv) try {
  extension::Checks checks{"custom_loss"};
  // The whole objective's gradient, the new term's included (weight 1 from the first step).
  extension::check_gradients<WithAcceleration<double>>(checks, 25, 100);

  const auto data = extension::load_dataset(argc, argv);
  fm::Parameters<WithAcceleration<float>> model(WithAcceleration<float>{}, 1);
  fm::Trainer<WithAcceleration<float>> trainer(model, data, extension::small_run());
  const fm::StepReport first = trainer.step();
  const auto terms = first.trans.list(fm::Mode::trans);
  checks.expect(terms.back().name == "acceleration" && terms.back().value > 0 &&
                    first.zero.list(fm::Mode::zero).back().name == "acceleration",
                "the step reports the term in both modes: acceleration " + std::to_string(terms.back().value));
  extension::check_training(checks, trainer, model, data, 60);
  checks.expect(WithAcceleration<float>::type_name().find(",+acceleration>") != std::string::npos,
                "the model's type name (in its checkpoints) names the term");

  // At weight 0 the term changes nothing: the paper model's training, bit for bit.
  WithAcceleration<float> silent;
  std::get<0>(silent.terms.extra).weight = fm::LossWeight{0.0};
  fm::Parameters<WithAcceleration<float>> a(silent, 1);
  fm::Parameters<Net<float, fm::PaperObjective<>>> b(Net<float, fm::PaperObjective<>>{}, 1);
  fm::Trainer<WithAcceleration<float>> ta(a, data, extension::small_run());
  fm::Trainer<Net<float, fm::PaperObjective<>>> tb(b, data, extension::small_run());
  for (int i = 0; i < 10; ++i) ta.step(), tb.step();
  bool same = true;
  for (std::size_t i = 0; i < b.parameters().size(); ++i) same = same && a.parameters()[i] == b.parameters()[i];
  checks.expect(same, "with weight 0, 10 steps give the paper objective's parameters bit for bit");
  extension::check_generation(checks, model, data);
  return checks.finish();
} catch (const std::exception& e) {
  std::fprintf(stderr, "extend_custom_loss: %s\n", e.what());
  return 1;
}
