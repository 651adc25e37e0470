// Must not compile: a rhythm generator that is a layer but does not state audio_dim and pose_dim.
#include "model_roles.hpp"

struct SizelessRhythm : cf::Nothing {
  void forward(const freemo::nn::Context&, freemo::nn::Weights<float>, const freemo::Tensor<float>& x,
               freemo::Tensor<float>& y, workspace_type&) const {
    y = x;
  }
  void backward(freemo::nn::Weights<float>, float*, const freemo::Tensor<float>&, const freemo::Tensor<float>&,
                const freemo::Tensor<float>&, freemo::Tensor<float>*, workspace_type&) const {}
};

int main() { return static_cast<int>(sizeof(cf::fm::RhythmicBranch<SizelessRhythm>)); }
