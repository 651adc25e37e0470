// Named configurations of FreeMo built from the default (paper model "(A)") policies.
//
//   PaperFreeMo<T>  the paper model at its sizes (official Oct-2021 release, README `--noise_size 512`): pose 108,
//                   hidden 1024, embedding 1024 = content 512 + style 512, latent 512, fc 1024, MFCC 13 x 100,
//                   25 frames per chunk; 21,790,424 parameters (the count of the official module).
//   SmallFreeMo<T>  the same structure at hidden/embedding 256 (content 128 + style 128), latent 128, fc 256 and
//                   G_r channels 32/64/128 -> 128/64, for quick CPU training.
//   PaperLikeFreeMo<P, H, C, S, L, F, A, C1, C2, C3, D1, D2, Steps, T>  any sizes of the same structure.
#pragma once

#include <cstddef>

#include "freemo/model/branches.hpp"
#include "freemo/model/freemo.hpp"
#include "freemo/model/paper_policies.hpp"

namespace freemo::model {

template <std::size_t P, std::size_t H, std::size_t C, std::size_t S, std::size_t L, std::size_t F, std::size_t A,
          std::size_t C1, std::size_t C2, std::size_t C3, std::size_t D1, std::size_t D2, std::size_t Steps,
          class T = float>
using PaperLikeFreeMo =
    FreeMo<PoseModeBranch<LstmMotionEncoder<P, H, C, S, T>, ResPosteriorEncoder<S, F, L, T>,
                          AddLatentDecoder<L, C, S, F, H, T>, LstmMotionDecoder<S, H, P, T>,
                          StandardNormalPrior<L, T>>,
           RhythmicBranch<Audio2Pose<A, C1, C2, C3, D1, D2, P, Steps, T>>>;

template <class T = float>
using PaperFreeMo = PaperLikeFreeMo<108, 1024, 512, 512, 512, 1024, 13, 64, 128, 256, 256, 128, 25, T>;

template <class T = float>
using SmallFreeMo = PaperLikeFreeMo<108, 256, 128, 128, 128, 256, 13, 32, 64, 128, 128, 64, 25, T>;

/// The parameter count of the official paper module (TheTempAccount/Co-Speech-Motion-Generation, Oct-2021 release
/// 5641b54: nets/Core.py with the arguments of its README, `--audio_decoding --normalization --noise_size 512`).
inline constexpr std::size_t paper_parameter_count = 21790424;

}  // namespace freemo::model
