// A FreeMo of the paper's structure at tiny widths over the real 108-dimensional pose and 13 x 100 MFCC chunk, and
// the dataset of tests/fixtures/dataset with the paper's audio features, for the training and generation tests.
#pragma once

#include <filesystem>

#include "freemo/model/presets.hpp"
#include "freemo/motion/dataset.hpp"
#include "test_support.hpp"

namespace freemo::test {

/// pose 108, hidden 16, content 8 + style 8, latent 8, fc 16, G_r channels 4 (25 frames a chunk).
using TinyFreeMo = model::PaperLikeFreeMo<108, 16, 8, 8, 8, 16, 13, 4, 4, 4, 4, 4, 25, float>;

inline motion::DatasetOptions tiny_dataset_options() {
  motion::DatasetOptions o;
  o.features = audio::MfccOptions::psf_paper();
  return o;
}

/// tests/fixtures/dataset/manifest.txt: clip_a (train: 11 c=1 and 11 c=0 windows), clip_b (val), clip_c (test).
inline motion::Dataset<float> fixture_dataset() {
  const auto m = motion::load_manifest(source_dir() / "tests" / "fixtures" / "dataset" / "manifest.txt");
  return motion::Dataset<float>::load(m, tiny_dataset_options());
}

}  // namespace freemo::test
