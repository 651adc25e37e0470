// Must not compile: a type without the layer members inside Sequential.
#include "freemo/nn/linear.hpp"
#include "freemo/nn/sequential.hpp"

struct NotALayer {};

int main() {
  freemo::nn::Sequential<freemo::nn::Linear<4, 4>, NotALayer> net;
  (void)net;
}
