// How much a motion moves: the mean absolute velocity and acceleration per coordinate.
//
//   velocity      mean over samples, frames t in [0, F-1) and dims of |x_{t+1,d} - x_{t,d}| (per coordinate, as the
//                 official LVD's velocity, src/evaluation/metrics.py `Batch_LVD`)
//   acceleration  mean over samples, t in [0, F-2) and dims of |x_{t+2,d} - 2 x_{t+1,d} + x_{t,d}|
//
// Units per frame (per frame squared). Generated motion that is smoother than the capture it imitates has a lower
// acceleration at a similar velocity; `freemo eval` reports both for every row (docs/evaluation.md).
#pragma once

#include <cmath>
#include <cstddef>

#include "freemo/core/error.hpp"
#include "freemo/core/tensor.hpp"
#include "freemo/eval/motion_input.hpp"

namespace freemo::eval {

struct MotionEnergy {
  double velocity = 0;      ///< mean |x_{t+1} - x_t|
  double acceleration = 0;  ///< mean |x_{t+2} - 2 x_{t+1} + x_t|
};

/// Of (frames, dims) or (samples, frames, dims), at least one sample of 3 frames; see the top of this file.
template <class T>
MotionEnergy motion_energy(const Tensor<T>& motion) {
  const char* who = "freemo::eval::motion_energy";
  const Tensor<T> s = as_samples(who, "motion", motion);  // also checks that every value is finite
  const std::size_t n = s.shape()[0], frames = s.shape()[1], d = s.shape()[2];
  if (n == 0) throw shape_error(std::string(who) + ": no motion (0 samples)");
  if (frames < 3)
    throw shape_error(std::string(who) + ": needs at least 3 frames for an acceleration, got " +
                      std::to_string(frames));
  double v = 0, a = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const T* x = s.data() + i * frames * d;
    for (std::size_t t = 0; t + 1 < frames; ++t)
      for (std::size_t k = 0; k < d; ++k) {
        const double x0 = x[t * d + k], x1 = x[(t + 1) * d + k];
        v += std::abs(x1 - x0);
        if (t + 2 < frames) a += std::abs(double(x[(t + 2) * d + k]) - 2 * x1 + x0);
      }
  }
  return {v / double(n * (frames - 1) * d), a / double(n * (frames - 2) * d)};
}

}  // namespace freemo::eval
