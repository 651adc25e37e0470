// Uses the installed kit through its umbrella header: compose a network, check its gradients, save and load it.
#include <freemo/freemo.hpp>
#include <filesystem>
#include <iostream>

int main() {
  using namespace freemo::nn;
  using Net = Sequential<Conv1d<2, 4, 3, 1, 1, PadMode::reflect, double>, Tanh<double>, LayerNorm<6, double>>;
  const auto result = gradcheck(Net{}, {2, 2, 6});
  std::cout << "freemo " << freemo::version_string << ": " << result << "\n";

  Model<Net> model(Net{}, 1), copy(Net{}, 2);
  const auto path = std::filesystem::temp_directory_path() / "freemo-consumer.freemo";
  freemo::io::save(model, path);
  freemo::io::load(copy, path);
  std::filesystem::remove(path);
  const bool same = std::equal(model.parameters().begin(), model.parameters().end(), copy.parameters().begin());
  std::cout << "checkpoint round trip: " << (same ? "identical" : "DIFFERENT") << "\n";
  return result && same ? 0 : 1;
}
