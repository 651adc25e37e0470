// Streaming MFCC: audio arrives in chunks of any size (down to one sample); each frame is produced as soon as its
// window is complete, and flush() produces the rest at the end of the signal (for psf framing, the zero-padded last
// frame(s) of python_speech_features' framesig). The frames are bitwise identical to Mfcc::compute on the whole
// signal, because both call the same Mfcc::compute_frame with the same sample values (tests/test_mfcc_streaming.cpp).
//
// A stream holds a pointer to its const extractor (which must outlive it), its own Workspace and the samples not yet
// consumed (at most one window plus one chunk), so one extractor serves any number of streams, one per thread.
// Memory stays bounded however long the stream runs; pushing allocates only when the sample buffer grows.
#pragma once

#include <algorithm>
#include <cstddef>
#include <span>
#include <string>
#include <vector>

#include "freemo/audio/mfcc.hpp"
#include "freemo/core/error.hpp"

namespace freemo::audio {

template <class T = float, class C = double>
class MfccStream {
 public:
  using extractor_type = Mfcc<T, C>;

  explicit MfccStream(const extractor_type& extractor) : m_(&extractor), ws_(extractor.make_workspace()) {}

  /// Appends the samples of `chunk` ([-1, 1] scale, as Mfcc::compute takes) and the row-major frames they complete
  /// to `out` (num_coefficients values per frame). Returns the number of frames appended.
  template <class S>
  std::size_t push(std::span<const S> chunk, std::vector<T>& out) {
    static_assert(std::is_floating_point_v<S>, "MfccStream::push: samples must be float or double in [-1, 1]");
    if (finished_) throw value_error("freemo::audio::MfccStream: push after flush (call reset() to start again)");
    for (const S v : chunk) buf_.push_back(static_cast<C>(v));
    total_ += chunk.size();
    const std::size_t L = m_->frame_length(), H = m_->frame_shift();
    std::size_t made = 0;
    while (next_ * H + L <= total_) {
      emit(next_ * H, L, out);
      ++next_;
      ++made;
    }
    discard_consumed();
    return made;
  }
  template <class S>
  std::size_t push(const std::vector<S>& chunk, std::vector<T>& out) {
    return push(std::span<const S>(chunk), out);
  }

  /// End of the signal: appends the frames not yet produced (the padded ones) and returns their number. Throws
  /// value_error when the whole signal is shorter than one frame (as Mfcc::compute does). No push after it until
  /// reset().
  std::size_t flush(std::vector<T>& out) {
    if (finished_) throw value_error("freemo::audio::MfccStream: flush called twice (call reset() to start again)");
    m_->check_length(total_);
    const std::size_t frames = m_->num_frames(total_), L = m_->frame_length(), H = m_->frame_shift();
    std::size_t made = 0;
    for (; next_ < frames; ++next_, ++made) {
      const std::size_t start = next_ * H;
      emit(start, start < total_ ? std::min(L, total_ - start) : 0, out);
    }
    finished_ = true;
    return made;
  }

  /// Forgets everything: the next push starts a new signal.
  void reset() {
    buf_.clear();
    base_ = total_ = next_ = 0;
    finished_ = false;
  }

  std::size_t samples_pushed() const { return total_; }
  std::size_t frames_emitted() const { return next_; }
  bool finished() const { return finished_; }

 private:
  void emit(std::size_t start, std::size_t valid, std::vector<T>& out) {
    const std::size_t nc = m_->num_coefficients();
    const std::size_t at = out.size();
    out.resize(at + nc);
    const C* x = valid ? buf_.data() + (start - base_) : buf_.data();
    const C* prev = (start > 0 && valid) ? x - 1 : nullptr;
    m_->compute_frame(x, valid, prev, out.data() + at, ws_);
  }

  /// Drops the samples no future frame needs (all before the next frame's start minus one, kept for psf's
  /// pre-emphasis), in amortised O(1) per sample.
  void discard_consumed() {
    const std::size_t start = next_ * m_->frame_shift();
    const std::size_t keep_from = std::min(start > 0 ? start - 1 : 0, total_);
    const std::size_t drop = keep_from - base_;
    if (drop == 0 || drop < buf_.size() / 2) return;
    buf_.erase(buf_.begin(), buf_.begin() + static_cast<std::ptrdiff_t>(drop));
    base_ = keep_from;
  }

  const extractor_type* m_;
  typename extractor_type::Workspace ws_;
  std::vector<C> buf_;      // samples [base_, total_)
  std::size_t base_ = 0;    // absolute index of buf_[0]
  std::size_t total_ = 0;   // samples pushed
  std::size_t next_ = 0;    // index of the next frame to produce
  bool finished_ = false;
};

}  // namespace freemo::audio
