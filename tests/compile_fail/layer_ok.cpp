// Positive control of the compile-fail tests: a user-written layer with every member compiles and composes.
#include "freemo/nn/linear.hpp"
#include "freemo/nn/model.hpp"
#include "freemo/nn/sequential.hpp"

struct Doubler {
  using scalar_type = float;
  using workspace_type = freemo::nn::NoWorkspace;
  void forward(const freemo::nn::Context&, freemo::nn::Weights<float>, const freemo::Tensor<float>& x,
               freemo::Tensor<float>& y, workspace_type&) const {
    y = 2.0f * x;
  }
  void backward(freemo::nn::Weights<float>, float*, const freemo::Tensor<float>&, const freemo::Tensor<float>&,
                const freemo::Tensor<float>& gy, freemo::Tensor<float>* gx, workspace_type&) const {
    if (gx) *gx = 2.0f * gy;
  }
};

int main() {
  freemo::nn::Model<freemo::nn::Sequential<freemo::nn::Linear<4, 4>, Doubler>> model;
  return model.parameters().size() == 20 ? 0 : 1;
}
