// Must not compile: a layer with forward but no backward, used in a Model.
#include "freemo/nn/layer.hpp"
#include "freemo/nn/model.hpp"

struct ForwardOnly {
  using scalar_type = float;
  using workspace_type = freemo::nn::NoWorkspace;
  void forward(const freemo::nn::Context&, freemo::nn::Weights<float>, const freemo::Tensor<float>& x,
               freemo::Tensor<float>& y, workspace_type&) const {
    y = x;
  }
};

int main() {
  freemo::nn::Model<ForwardOnly> model;
  (void)model;
}
