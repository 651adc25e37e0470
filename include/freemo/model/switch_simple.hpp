// Switch detectors that need no speech: given codes, a constant, or random codes.
//
//   ManualSwitch("0110")   codes given by hand, one character per chunk (the official code's switch string
//                          `code`, src/nets/freeMo_dev.py `infer_on_audio`); asking for another number of chunks is a
//                          value_error, since the codes then would not say which chunk they belong to.
//   ConstantSwitch(c)      every chunk c: all 0 (one pose mode throughout) or all 1 (a transition in every chunk),
//                          the codes the official author allows without a TextGrid (official issue #5).
//   BernoulliSwitch(p, s)  each chunk 1 with probability p, independently, from freemo::Rng(seed): the same seed
//                          gives the same codes on every platform, and codes(n) is a prefix of codes(n + k).
// All are immutable after construction and safe to use from several threads (codes() draws from a local Rng).
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "freemo/core/error.hpp"
#include "freemo/core/random.hpp"
#include "freemo/model/switch_codes.hpp"

namespace freemo::model {

class ManualSwitch {
 public:
  /// A string of '0' and '1'; any other character is a value_error naming it and its position.
  explicit ManualSwitch(std::string_view code) : codes_(parse_codes(code)) {}
  explicit ManualSwitch(std::vector<int> codes) : codes_(std::move(codes)) {
    for (std::size_t i = 0; i < codes_.size(); ++i)
      if (codes_[i] != 0 && codes_[i] != 1)
        throw value_error("ManualSwitch: code " + std::to_string(i) + " is " + std::to_string(codes_[i]) +
                          "; codes are 0 or 1");
  }

  std::size_t n_chunks() const { return codes_.size(); }
  std::vector<int> codes() const { return codes_; }
  /// The codes; value_error unless n is their number.
  std::vector<int> codes(std::size_t n) const {
    if (n != codes_.size())
      throw value_error("ManualSwitch: " + std::to_string(codes_.size()) + " codes were given, but " +
                        std::to_string(n) + " chunks are asked for");
    return codes_;
  }

 private:
  std::vector<int> codes_;
};

class ConstantSwitch {
 public:
  /// value 0 or 1 (value_error otherwise).
  explicit ConstantSwitch(int value) : value_(value) {
    if (value != 0 && value != 1)
      throw value_error("ConstantSwitch: the code must be 0 or 1, got " + std::to_string(value));
  }
  int value() const { return value_; }
  std::vector<int> codes(std::size_t n) const { return std::vector<int>(n, value_); }

 private:
  int value_;
};

class BernoulliSwitch {
 public:
  /// p in [0, 1] (value_error otherwise): code i = 1 when the i-th uniform01() of Rng(seed) is < p.
  explicit BernoulliSwitch(double p, std::uint64_t seed = 0) : p_(p), seed_(seed) {
    if (!(std::isfinite(p) && p >= 0 && p <= 1))
      throw value_error("BernoulliSwitch: the probability must be in [0, 1], got " + std::to_string(p));
  }
  double probability() const { return p_; }
  std::uint64_t seed() const { return seed_; }
  std::vector<int> codes(std::size_t n) const {
    Rng rng(seed_);
    std::vector<int> c(n);
    for (auto& v : c) v = rng.uniform01() < p_ ? 1 : 0;
    return c;
  }

 private:
  double p_;
  std::uint64_t seed_;
};

}  // namespace freemo::model
