// A FreeMo model through a freemo::io checkpoint: save, load into a differently seeded model (bit-identical
// parameters and objective), and the refusals (other model type, altered shape, missing tensor).
#include <doctest/doctest.h>

#include <filesystem>
#include <unistd.h>

#include "freemo/model/checkpoint.hpp"
#include "freemo/model/presets.hpp"

// Everything below is in its own namespace: tests/CMakeLists.txt compiles this file together with others as
// one translation unit, where file-local names of different files must not meet.
namespace test_model_checkpoint {

using namespace freemo;
using namespace freemo::model;

namespace {
template <class T>
using Tiny = PaperLikeFreeMo<4, 6, 3, 4, 3, 6, 3, 4, 4, 4, 4, 4, 5, T>;
}

TEST_CASE("model checkpoint: save and load restore every parameter; mismatches are refused") {
  using Net = Tiny<float>;
  Parameters<Net> a(Net{}, 1), b(Net{}, 2);
  const auto path = std::filesystem::temp_directory_path() / ("freemo_model_ckpt_" + std::to_string(::getpid()));
  save(a, path, {{"note", "test"}});
  const io::Checkpoint ck = load(b, path);
  CHECK(ck.metadata.at("note") == "test");
  CHECK(std::equal(a.parameters().begin(), a.parameters().end(), b.parameters().begin()));
  std::filesystem::remove(path);

  Parameters<Tiny<double>> other(Tiny<double>{}, 1);
  CHECK_THROWS_AS(load_into(other, make_checkpoint(a)), format_error);
  io::Checkpoint broken = make_checkpoint(a);
  broken.tensors.pop_back();
  CHECK_THROWS_AS(load_into(b, broken), format_error);
  broken = make_checkpoint(a);
  broken.tensors.front().shape = {1};
  CHECK_THROWS_AS(load_into(b, broken), format_error);
}

}  // namespace test_model_checkpoint
