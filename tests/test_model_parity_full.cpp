// Parity at the paper's FULL sizes (21,790,424 parameters): the C++ model (float, seeded initialisation) writes its
// weights and a batch of inputs to a temporary folder, tests/reference/freemo_reference.py (`compute`, float64 PyTorch)
// runs the same objective in both modes and writes its outputs and gradients back, and the C++ compares them.
// The PyTorch side takes about two minutes at these sizes on a shared CPU, so the test runs only when asked, with
// FREEMO_FULL_PARITY=1 in the environment, and when /usr/bin/python3 has torch; otherwise it says why and passes.
// Tolerance (golden_util rule |a - g| <= rtol (|g| + max |g|)): outputs and losses rtol 1e-4; parameter gradients
// rtol 1e-3 (float sums over up to 4096-term products and 25 recurrent steps); the worst measured deviation is printed.
#include <doctest/doctest.h>

#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <nlohmann/json.hpp>
#include <string>
#include <unistd.h>

#include "freemo/io/atomic_file.hpp"
#include "freemo/io/npy.hpp"
#include "freemo/model/presets.hpp"
#include "golden_util.hpp"

// Everything below is in its own namespace: tests/CMakeLists.txt compiles this file together with others as
// one translation unit, where file-local names of different files must not meet.
namespace test_model_parity_full {

using namespace freemo;
using namespace freemo::model;
namespace fs = std::filesystem;

namespace {

fs::path repo_root() { return fs::path(__FILE__).parent_path().parent_path(); }

bool have_torch() { return std::system("/usr/bin/python3 -c 'import torch' > /dev/null 2>&1") == 0; }

double worst_ratio(const float* a, const Tensor<double>& g) {
  double scale = 0, worst = 0;
  for (auto v : g) scale = std::max(scale, std::abs(v));
  for (std::size_t i = 0; i < g.size(); ++i) {
    const double d = std::abs(static_cast<double>(a[i]) - g.data()[i]);
    const double den = std::abs(g.data()[i]) + scale;
    worst = std::max(worst, den > 0 ? d / den : (d > 0 ? 1e300 : 0.0));
  }
  return worst;
}

}  // namespace

TEST_CASE("parity: FreeMo paper model at full size matches the PyTorch reference (FREEMO_FULL_PARITY=1, torch)") {
  const char* want = std::getenv("FREEMO_FULL_PARITY");
  if (!want || std::string(want) != "1") {
    MESSAGE("skipped: the full-size PyTorch parity run takes minutes; set FREEMO_FULL_PARITY=1 to run it");
    return;
  }
  if (!have_torch()) {
    MESSAGE("skipped: /usr/bin/python3 with torch is not available, so the full-size PyTorch run cannot be made");
    return;
  }
  using Net = PaperFreeMo<float>;
  static_assert(Net::parameter_count == paper_parameter_count);
  auto model = std::make_unique<Parameters<Net>>(Net{}, 1);
  const std::size_t B = 2;
  Rng rng(5);
  auto randn = [&](const Shape& s, double scale) {
    Tensor<float> t = Tensor<float>::from_shape(s);
    for (auto& v : t) v = static_cast<float>(scale * rng.normal());
    return t;
  };
  Window<float> in;
  in.history = randn({B, 108, 25}, 1.0);
  in.future = randn({B, 108, 25}, 1.0);
  in.audio = randn({B, 13, 100}, 10.0);
  in.noise = randn({B, 512}, 1.0);
  in.confidence = Tensor<float>::from_shape({B, 108, 25});
  for (auto& v : in.confidence) v = rng.uniform01() < 0.1 ? 0.0f : 0.9f;

  const fs::path dir = fs::temp_directory_path() / ("freemo_parity_full_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  nlohmann::json cfg;
  cfg["config"] = {{"P", 108}, {"H", 1024}, {"C", 512}, {"S", 512}, {"L", 512}, {"F", 1024}, {"A", 13},
                   {"La", 100}, {"G_enc", {64, 128, 256}}, {"G_dec", {256, 128}}, {"T", 25}, {"B", B}};
  cfg["step"] = 1000;
  io::write_file_atomically(dir / "config.json", cfg.dump());
  for (const auto& info : model->table().parameters) {
    Tensor<float> t = Tensor<float>::from_shape(info.shape);
    const auto src = model->parameter(info.name);
    std::copy(src.begin(), src.end(), t.begin());
    io::save_npy(dir / ("param." + info.name + ".npy"), t);
  }
  io::save_npy(dir / "history.npy", in.history);
  io::save_npy(dir / "future.npy", in.future);
  io::save_npy(dir / "audio.npy", in.audio);
  io::save_npy(dir / "noise.npy", in.noise);
  io::save_npy(dir / "confidence.npy", in.confidence);
  const std::string cmd = "/usr/bin/python3 '" + (repo_root() / "tests/reference/freemo_reference.py").string() +
                          "' compute '" + dir.string() + "'";
  REQUIRE(std::system(cmd.c_str()) == 0);

  const fs::path ref = dir / "ref";
  auto load = [&](const std::string& name) { return io::load_npy<double>(ref / (name + ".npy")); };
  for (const Mode mode : {Mode::trans, Mode::zero}) {
    const std::string m = mode == Mode::trans ? "trans" : "zero";
    CAPTURE(m);
    model->zero_grad();
    Outputs<float> out;
    Net::Workspace ws;
    const LossTerms L = model->train_objective(nn::Context{}, mode, in, paper_loss_options(), 1000, out, ws);
    double worst_out = 0;
    auto cmp = [&](const std::string& name, const Tensor<float>& a) {
      const Tensor<double> g = load(m + "." + name);
      REQUIRE(shape_of(g) == shape_of(a));
      const double r = worst_ratio(a.data(), g);
      worst_out = std::max(worst_out, r);
      CHECK_MESSAGE(r <= 1e-4, m << "." << name << ": worst deviation " << r);
    };
    cmp("prediction", out.prediction);
    cmp("mu", out.mu);
    cmp("logvar", out.logvar);
    cmp("z", out.z);
    cmp("recon_history", out.recon_history);
    cmp("recon_future", out.recon_future);
    cmp("e_history", out.e_history);
    if (mode == Mode::zero) cmp("rhythm", out.rhythm);
    const double total = load(m + ".loss.total").data()[0];
    const double loss_rel = std::abs(L.total - total) / std::abs(total);
    CHECK_MESSAGE(loss_rel <= 1e-4, m << " total loss " << L.total << " vs " << total);
    double worst_grad = 0;
    std::string worst_name;
    for (const auto& info : model->table().parameters) {
      const Tensor<double> g = load("grad_" + m + "." + info.name);
      REQUIRE(g.size() == info.size());
      const double r = worst_ratio(model->gradient(info.name).data(), g);
      if (r > worst_grad) worst_grad = r, worst_name = info.name;
    }
    CHECK_MESSAGE(worst_grad <= 1e-3, m << " worst gradient deviation " << worst_grad << " in " << worst_name);
    std::cout << "full-size parity (" << m << "): total loss C++ " << L.total << " torch " << total
              << " (rel " << loss_rel << "), worst output deviation " << worst_out
              << ", worst gradient deviation " << worst_grad << " (" << worst_name << ")\n";
  }
  fs::remove_all(dir);
}

}  // namespace test_model_parity_full
