// Parity of the FreeMo paper model with the PyTorch reference (tests/reference/freemo_reference.py, float64) at small
// widths with the identical structure (golden case tests/golden/freemo_small): weights loaded by name, then the
// outputs of both modes (prediction, rhythm, mu, logvar, z, reconstructions, embeddings), every loss term and the
// parameter gradients of the total loss of each mode. Eval mode (Dropout identity), step 1000, paper-era options.
// Tolerance: the rule of tests/golden_util.hpp, |a - g| <= rtol (|g| + max |g|), rtol 1e-4 in float, 1e-9 in double.
#include <doctest/doctest.h>

#include <string>
#include <vector>

#include "freemo/model/presets.hpp"
#include "golden_util.hpp"

// Everything below is in its own namespace: tests/CMakeLists.txt compiles this file together with others as
// one translation unit, where file-local names of different files must not meet.
namespace test_model_parity {

using namespace freemo;
using namespace freemo::model;

namespace {

constexpr const char* kCase = "freemo_small";

// tests/reference/freemo_reference.py SMALL: P 6, H 8, C 4, S 4, L 3, F 8, audio 3 x 100, G_r 4/4/4 -> 4/4, T 6.
template <class T>
using Small = PaperLikeFreeMo<6, 8, 4, 4, 3, 8, 3, 4, 4, 4, 4, 4, 6, T>;

template <class T>
double tol() {
  return std::is_same_v<T, double> ? 1e-9 : 1e-4;
}

template <class T>
void expect(const std::string& name, const Tensor<T>& actual) {
  const auto c = golden::compare(std::string(kCase) + "/" + name, actual, golden::load_double(kCase, name), tol<T>());
  CHECK_MESSAGE(c.ok, c.message);
}

template <class T>
void expect_scalar(const std::string& name, double actual) {
  const double g = golden::load_scalar(kCase, name);
  CHECK_MESSAGE(std::abs(actual - g) <= tol<T>() * (2 * std::abs(g) + 1e-12),
                name << ": " << actual << " vs reference " << g);
}

}  // namespace

TEST_CASE_TEMPLATE("parity: FreeMo paper model (small widths) matches the PyTorch reference in both modes", T, float,
                   double) {
  using Net = Small<T>;
  Parameters<Net> model(Net{}, 0);
  for (const auto& info : model.table().parameters) {
    const Tensor<double> g = golden::load_double(kCase, "param." + info.name);
    REQUIRE_MESSAGE(shape_of(g) == info.shape, info.name);
    auto dst = model.parameter(info.name);
    for (std::size_t i = 0; i < dst.size(); ++i) dst[i] = static_cast<T>(g.data()[i]);
  }
  CHECK(golden::names_with_prefix(kCase, "param.").size() == model.table().parameters.size());

  Window<T> in;
  in.history = golden::load<T>(kCase, "history");
  in.future = golden::load<T>(kCase, "future");
  in.audio = golden::load<T>(kCase, "audio");
  in.noise = golden::load<T>(kCase, "noise");
  in.confidence = golden::load<T>(kCase, "confidence");

  for (const Mode mode : {Mode::trans, Mode::zero}) {
    const std::string m = mode == Mode::trans ? "trans" : "zero";
    CAPTURE(m);
    model.zero_grad();
    Outputs<T> out;
    typename Net::Workspace ws;
    const LossTerms L = model.train_objective(nn::Context{}, mode, in, paper_loss_options(), 1000, out, ws);
    expect(m + ".prediction", out.prediction);
    expect(m + ".pose_prediction", out.pose_prediction);
    expect(m + ".mu", out.mu);
    expect(m + ".logvar", out.logvar);
    expect(m + ".z", out.z);
    expect(m + ".recon_history", out.recon_history);
    expect(m + ".recon_future", out.recon_future);
    expect(m + ".e_history", out.e_history);
    expect(m + ".e_future", out.e_future);
    if (mode == Mode::zero) expect(m + ".rhythm", out.rhythm);
    expect_scalar<T>(m + ".loss.rec", L.rec);
    expect_scalar<T>(m + ".loss.vae", L.vae);
    expect_scalar<T>(m + ".loss.rhythm", L.rhythm);
    expect_scalar<T>(m + ".loss.reg", L.reg);
    expect_scalar<T>(m + ".loss.velocity", L.velocity);
    expect_scalar<T>(m + ".loss.total", L.total);
    for (const auto& info : model.table().parameters) {
      const Tensor<double> g = golden::load_double(kCase, "grad_" + m + "." + info.name);
      const auto c = golden::compare(std::string(kCase) + "/grad_" + m + "." + info.name,
                                     model.gradient(info.name).data(), info.shape, g, tol<T>());
      CHECK_MESSAGE(c.ok, c.message);
    }
  }
}

}  // namespace test_model_parity
