// Must not compile: float and double layers in one Sequential.
#include "freemo/nn/activation.hpp"
#include "freemo/nn/linear.hpp"
#include "freemo/nn/sequential.hpp"

int main() {
  freemo::nn::Sequential<freemo::nn::Linear<4, 4, float>, freemo::nn::ReLU<double>> net;
  (void)net;
}
