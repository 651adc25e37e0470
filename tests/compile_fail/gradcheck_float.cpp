// Must not compile: gradient checks run in double precision only.
#include "freemo/nn/gradcheck.hpp"
#include "freemo/nn/linear.hpp"

int main() {
  auto r = freemo::nn::gradcheck(freemo::nn::Linear<3, 2, float>{}, {2, 3});
  (void)r;
}
