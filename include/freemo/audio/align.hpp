// Audio features belonging to motion frames: rows [r a, r b) of a (frames, coefficients) feature matrix for motion
// frames [a, b), r = feature frames per motion frame (4 for psf_paper at 25 fps: 100 Hz / 25 Hz; 1 for psf_dev),
// padded at the end of the signal by the official code's rules (TheTempAccount/Co-Speech-Motion-Generation: b721f97
// and the Oct-2021 release 5641b54):
//
//   ChunkPadding::zeros    inference, both models: the paper model's generate_on_audio.py zero-pads each 1 s chunk
//                          to 100 MFCC frames; the dev model's infer_on_audio takes mfcc[:, 25s : 25s+25] zero-padded.
//   ChunkPadding::reflect  the dev model's training loader (src/data_utils/dataloader_torch.py __getitem__):
//                          np.pad(feat[index+25 : index+50], [[0, 25 - len], [0, 0]], mode='reflect'), i.e. the
//                          available rows of the slice mirrored without repeating the edge (period 2 (n - 1); a
//                          single row is repeated), as numpy does.
//
// The result is (r (b - a), coefficients), time-major like the features; the networks take (coefficients, time), so
// transpose it for them.
#pragma once

#include <cmath>
#include <cstddef>
#include <sstream>
#include <string>

#include "freemo/audio/mfcc_options.hpp"
#include "freemo/core/error.hpp"
#include "freemo/core/tensor.hpp"

namespace freemo::audio {

enum class ChunkPadding { zeros, reflect };

/// Feature rows per motion frame: rows_per_second / motion_fps, which must be a positive whole number (value_error
/// otherwise, naming the features as `what`).
inline std::size_t feature_rows_per_motion_frame(double rows_per_second, double motion_fps,
                                                 const std::string& what = "the features") {
  const double r = rows_per_second / motion_fps;
  const double rr = std::round(r);
  if (!(std::isfinite(r) && rr >= 1 && std::abs(r - rr) < 1e-9)) {
    std::ostringstream s;
    s << "freemo::audio: " << what << " run at " << rows_per_second
      << " frames per second, which is not a whole multiple of " << motion_fps << " motion frames per second";
    throw value_error(s.str());
  }
  return static_cast<std::size_t>(rr);
}

/// options.frame_rate() / motion_fps, which must be a positive whole number (value_error otherwise): 4 for
/// psf_paper and 1 for psf_dev at 25 fps.
inline std::size_t feature_frames_per_motion_frame(const MfccOptions& options, double motion_fps) {
  return feature_rows_per_motion_frame(options.frame_rate(), motion_fps, options.name + " features");
}

/// Visits rows [per_motion_frame * a, per_motion_frame * b) of features (frames, C), padded past its end as
/// `padding` says: row(i, src) for i = 0 .. rows - 1, `src` the C values of that row, or nullptr for a zero row.
/// shape_error when features is not 2-D; value_error when b < a, or when reflect-padding finds no row of the slice.
template <class T, class RowSink>
void visit_features_for_motion_frames(const Tensor<T>& features, std::size_t a, std::size_t b,
                                      std::size_t per_motion_frame, ChunkPadding padding, RowSink&& row) {
  if (features.dimension() != 2)
    throw shape_error("freemo::audio::features_for_motion_frames: features must be (frames, coefficients), got " +
                      shape_string(features.shape()));
  if (b < a || per_motion_frame == 0)
    throw value_error("freemo::audio::features_for_motion_frames: need a <= b and per_motion_frame >= 1 (a " +
                      std::to_string(a) + ", b " + std::to_string(b) + ", per_motion_frame " +
                      std::to_string(per_motion_frame) + ")");
  const std::size_t frames = features.shape()[0], C = features.shape()[1];
  const std::size_t r0 = a * per_motion_frame, rows = (b - a) * per_motion_frame;
  const std::size_t avail = r0 < frames ? std::min(rows, frames - r0) : 0;
  if (padding == ChunkPadding::reflect && avail == 0 && rows > 0)
    throw value_error("freemo::audio::features_for_motion_frames: motion frames [" + std::to_string(a) + ", " +
                      std::to_string(b) + ") start past the " + std::to_string(frames) +
                      " feature frames; there is nothing to reflect");
  const T* src = avail ? features.data() + r0 * C : features.data();
  for (std::size_t i = 0; i < rows; ++i) {
    std::size_t k = i;
    if (i >= avail) {
      if (padding == ChunkPadding::zeros) {
        row(i, static_cast<const T*>(nullptr));
        continue;
      }
      if (avail == 1) {
        k = 0;
      } else {
        const std::size_t period = 2 * (avail - 1), m = i % period;
        k = m < avail ? m : period - m;
      }
    }
    row(i, src + k * C);
  }
}

/// Rows [per_motion_frame * a, per_motion_frame * b) of features (frames, C), padded past its end as `padding` says.
/// shape_error when features is not 2-D; value_error when b < a, or when reflect-padding finds no row of the slice.
template <class T>
Tensor<T> features_for_motion_frames(const Tensor<T>& features, std::size_t a, std::size_t b,
                                     std::size_t per_motion_frame, ChunkPadding padding = ChunkPadding::zeros) {
  Tensor<T> out;
  const std::size_t C = features.dimension() == 2 ? features.shape()[1] : 0;
  if (features.dimension() == 2 && b >= a) out = Tensor<T>::from_shape({(b - a) * per_motion_frame, C});
  visit_features_for_motion_frames(features, a, b, per_motion_frame, padding, [&](std::size_t i, const T* src) {
    T* dst = out.data() + i * C;
    for (std::size_t c = 0; c < C; ++c) dst[c] = src ? src[c] : T(0);
  });
  return out;
}

}  // namespace freemo::audio
