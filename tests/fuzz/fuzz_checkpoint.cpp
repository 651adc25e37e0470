// Checkpoint files: the binary reader (io::parse_checkpoint: lengths, counts, ranks, dims, both checksums), then
// what the kit reads out of a parsed checkpoint: a strict load into a small model (load_into), the Adam, SGD and
// StepLR state, and a trained model's card (model_card: metadata, normalisation statistics, mean pose).
#include "freemo/io/checkpoint.hpp"
#include "freemo/model/trained.hpp"
#include "freemo/nn/activation.hpp"
#include "freemo/nn/linear.hpp"
#include "freemo/nn/model.hpp"
#include "freemo/nn/sequential.hpp"
#include "fuzz_harness.hpp"

namespace {
/// The model the seeds were saved from (tests/fuzz/corpus/checkpoint/seed-linear-*.ckpt).
using SmallNet = freemo::nn::Sequential<freemo::nn::Linear<3, 2, float>, freemo::nn::Tanh<float>>;
}  // namespace

extern "C" int FREEMO_FUZZ_ENTRY(const std::uint8_t* data, std::size_t size) {
  using namespace freemo;
  freemo::fuzz::expect_kit_errors([&] {
    const io::Checkpoint ckpt = io::parse_checkpoint(freemo::fuzz::bytes_of(data, size), "<fuzz>");
    fuzz::expect_kit_errors([&] {
      static nn::Model<SmallNet> model;
      io::load_into(model, ckpt, "<fuzz>");
    });
    fuzz::expect_kit_errors([&] {
      optim::Adam<float> adam;
      io::restore_optimizer_state(adam, ckpt);
    });
    fuzz::expect_kit_errors([&] {
      optim::SGD<float> sgd;
      io::restore_optimizer_state(sgd, ckpt);
    });
    fuzz::expect_kit_errors([&] {
      optim::StepLR sched(1e-3, 10, 0.5);
      io::restore_scheduler_state(sched, ckpt);
    });
    fuzz::expect_kit_errors([&] { (void)model::model_card<float>(ckpt, "<fuzz>"); });
  });
  return 0;
}
