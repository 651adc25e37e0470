// The paper policies at tiny sizes, for the compile-fail cases of the model roles: each case replaces one of them
// with a policy that lacks one member, and the composition must stop with that role's sentence.
#pragma once

#include "freemo/model/presets.hpp"

namespace cf {
namespace fm = freemo::model;
using T = float;
using Encoder = fm::LstmMotionEncoder<4, 6, 3, 4, T>;
using Posterior = fm::ResPosteriorEncoder<4, 6, 3, T>;
using LatentDecoder = fm::AddLatentDecoder<3, 3, 4, 6, 6, T>;
using Decoder = fm::LstmMotionDecoder<4, 6, 4, T>;
using Prior = fm::StandardNormalPrior<3, T>;
using Rhythm = fm::RhythmicBranch<fm::Audio2Pose<3, 4, 4, 4, 4, 4, 4, 5, T>>;

/// A policy of no role: the base of the broken ones.
struct Nothing {
  using scalar_type = T;
  using workspace_type = freemo::nn::NoWorkspace;
};
}  // namespace cf
