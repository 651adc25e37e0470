// Uses the installed kit: compose a network, run it, check a gradient.
#include <freemo/nn/activation.hpp>
#include <freemo/nn/gradcheck.hpp>
#include <freemo/nn/linear.hpp>
#include <freemo/nn/model.hpp>
#include <freemo/nn/sequential.hpp>
#include <freemo/version.hpp>
#include <iostream>

int main() {
  using Net = freemo::nn::Sequential<freemo::nn::Linear<4, 8, double>, freemo::nn::Tanh<double>,
                                     freemo::nn::Linear<8, 2, double>>;
  const auto result = freemo::nn::gradcheck(Net{}, {3, 4});
  std::cout << "freemo " << freemo::version_string << ": " << result << "\n";
  return result ? 0 : 1;
}
