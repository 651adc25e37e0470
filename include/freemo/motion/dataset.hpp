// Training data: a manifest of (audio, motion) clips, seeded splits by clip, and the 2T-frame windows FreeMo trains
// on, labelled by auto_label and cut into the batches its trainer draws (a batch of c = 1 and a batch of c = 0 windows
// per step).
//
// Manifest: a UTF-8 text file, one clip a line:
//     <audio file> <motion file> [train|val|test] [speaker=<name>]
// Paths are relative to the manifest's folder (or absolute); a path with spaces is written in double quotes. `#`
// starts a comment (at the start of a token, outside quotes); blank lines are skipped. The split word and the speaker
// (which picks auto_label's per-speaker vote thresholds) are optional, in any order after the two paths. A clip
// without a split word is assigned by a seeded draw (SplitOptions). Every error is a freemo::format_error
// "<manifest>:<line>: <reason>": a wrong column count, an unknown split word, a repeated motion file, a missing file.
// Instead of a file, a folder of pairs matched by stem can be given (`talk1.wav` + `talk1.npy`, or + a folder
// `talk1/` of OpenPose frames); an unpaired or ambiguous stem is a format_error naming the folder.
//
// Windows (official TheTempAccount/Co-Speech-Motion-Generation b721f97, src/data_utils/dataloader_torch.py
// PoseDataset): a clip of N
// frames (localised, 25 fps) gives windows at start s = 0, stride, 2·stride, ... with s < N - 2T - 1 (the official
// range, stride 1: index in [0, N - 2T - 1)); DatasetOptions::official_range = false allows s <= N - 2T. A window is
// (M_{i-1}, M_i) = frames [s, s+T) and [s+T, s+2T), T = 25; its label is auto_label on the 2T localised frames
// (1 pose mode, 0 rhythm mode, -1 not used for training). Its audio chunk S_i is the features of M_i's motion frames
// [s+T, s+2T) (official: mfcc[index+25 : index+50] of src/data_utils/utils.py `get_mfcc_psf`, padded by numpy
// 'reflect' when the features run out); a window with no feature row at all is dropped (counted in
// Dataset::dropped_windows()).
//
// Normalisation (normalize.hpp): each clip is localised with its own scale (DatasetOptions::localize; off for files
// that are already localised, like the official *_initial.npy); the z-score statistics are fitted on every frame of the
// training clips (the official complete_data of the training loader) or given (DatasetOptions::stats, e.g. from a
// checkpoint), and applied when a batch is filled.
//
// Missing points (confidence 0: an undetected OpenPose point, a face point a capture skeleton lacks) stay missing:
// localisation needs the neck in every frame and the nose in some (normalize.hpp localize, an error naming the file
// and frame otherwise) and places a missing point at the neck; the statistics leave missing values out; a batch
// holds them as 0 (the mean) with confidence 0, and the model's losses leave them out (model/losses.hpp
// present_mask). absent_points() lists the points missing in every training frame, which a trained model records.
//
// Batch layout (FreeMo, channel-first like PyTorch's Conv1d, as the official PoseDataset's (C=108, T=25) tensors),
// B windows:
//   pre_poses, poses      (B, D, T)  normalised M_{i-1}, M_i (D = 108)
//   pre_conf, conf        (B, D, T)  OpenPose confidences of M_{i-1}, M_i, each point's value for its x and y (1 for
//                                    sources without confidences); the pose-mode reconstruction loss masks conf < 0.01
//   audio                 (B, C, A)  the chunk's C features over A = T · (feature frames per motion frame) rows
//                                    (psf_dev: C 64, A 25; psf_paper: C 13, A 100)
//   rhythm_target         (B, D, T)  poses - mean over t of poses (per window and dimension; the rhythm loss L_r)
//   labels                (B,)       the windows' labels
// EpochPlan reproduces the official sampling: the c = 1 and c = 0 windows of a split are shuffled separately (seeded),
// each cut into batches of B with the remainder dropped, and zipped: min(#trans, #zero) / B steps, step k using the
// k-th batch of each (official: two DataLoaders over PoseDataset, batch 64, shuffle, drop_last, zipped).
//
// Threads: a loaded Dataset is const; fill() writes only into the caller's Batch, so several threads can fill
// batches at once.
#pragma once

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <limits>
#include <map>
#include <optional>
#include <set>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "freemo/audio/align.hpp"
#include "freemo/audio/audio_file.hpp"
#include "freemo/audio/feature_extractor.hpp"
#include "freemo/audio/mfcc.hpp"
#include "freemo/audio/mfcc_options.hpp"
#include "freemo/core/error.hpp"
#include "freemo/core/random.hpp"
#include "freemo/core/tensor.hpp"
#include "freemo/core/traits.hpp"
#include "freemo/io/atomic_file.hpp"
#include "freemo/motion/auto_label.hpp"
#include "freemo/motion/motion.hpp"
#include "freemo/motion/motion_file.hpp"
#include "freemo/motion/normalize.hpp"
#include "freemo/motion/resample.hpp"
#include "freemo/motion/skeleton.hpp"

namespace freemo::motion {

// ---- splits ---------------------------------------------------------------------------------------------------------

enum class Split : std::uint8_t { train = 0, val = 1, test = 2 };

inline const char* split_name(Split s) {
  switch (s) {
    case Split::train: return "train";
    case Split::val: return "val";
    case Split::test: return "test";
  }
  return "?";
}

/// "train", "val" or "test" (exactly, lower case); nullopt otherwise.
inline std::optional<Split> parse_split(std::string_view word) {
  if (word == "train") return Split::train;
  if (word == "val") return Split::val;
  if (word == "test") return Split::test;
  return std::nullopt;
}

/// Fractions and seed of the draw that assigns a split to a clip without one.
struct SplitOptions {
  double train = 0.8, val = 0.1, test = 0.1;
  std::uint64_t seed = 1;

  /// Throws value_error unless the fractions are finite, >= 0 and sum to 1 (within 1e-9).
  void validate() const {
    for (double f : {train, val, test})
      if (!std::isfinite(f) || f < 0) throw value_error("SplitOptions: fractions must be finite and >= 0");
    if (std::abs(train + val + test - 1.0) > 1e-9)
      throw value_error("SplitOptions: the fractions train " + std::to_string(train) + ", val " + std::to_string(val) +
                        ", test " + std::to_string(test) + " must sum to 1");
  }
};

namespace dataset_detail {
/// FNV-1a, 64 bit: a hash that is the same on every platform.
inline std::uint64_t fnv1a(std::string_view s) {
  std::uint64_t h = 0xcbf29ce484222325ULL;
  for (unsigned char c : s) {
    h ^= c;
    h *= 0x100000001b3ULL;
  }
  return h;
}
}  // namespace dataset_detail

/// The split a clip without one gets: one uniform draw u in [0, 1) from an Rng seeded by the seed and the clip's
/// key (its motion path as written in the manifest), so a clip keeps its split when others are added or removed;
/// u < train -> train, u < train + val -> val, else test.
inline Split draw_split(std::string_view key, const SplitOptions& opt) {
  opt.validate();
  Rng rng(mix_seed(opt.seed) ^ dataset_detail::fnv1a(key));
  const double u = rng.uniform01();
  if (u < opt.train) return Split::train;
  if (u < opt.train + opt.val) return Split::val;
  return Split::test;
}

// ---- manifest -------------------------------------------------------------------------------------------------------

/// One clip of a manifest.
struct ManifestEntry {
  std::filesystem::path audio;   ///< resolved path (manifest folder / as written)
  std::filesystem::path motion;  ///< resolved path: a file, or a folder of OpenPose frames
  std::string key;               ///< the motion path as written (folder scan: its file name); seeds the split draw
  std::optional<Split> split;    ///< as written; nullopt: drawn (assign_splits)
  std::string speaker;           ///< "speaker=<name>" or empty
  std::size_t line = 0;          ///< 1-based line in the manifest; 0 for a folder scan
};

struct Manifest {
  std::string source;  ///< the manifest file or folder, for messages
  std::vector<ManifestEntry> clips;

  /// "<source>:<line>" (or the source and the clip's key for a folder scan), for messages about a clip.
  [[nodiscard]] std::string where(const ManifestEntry& e) const {
    return e.line ? source + ":" + std::to_string(e.line) : source + " (" + e.key + ")";
  }
};

struct ManifestOptions {
  bool check_files = true;  ///< a missing audio or motion file is an error at parse time
  /// Folder scan: which extensions (lower case) are audio and which are motion.
  std::vector<std::string> audio_extensions{".wav", ".flac", ".ogg"};
  std::vector<std::string> motion_extensions{".npy", ".json", ".csv", ".bvh"};
};

namespace dataset_detail {
[[noreturn]] inline void fail_line(std::string_view source, std::size_t line, const std::string& why) {
  throw format_error(std::string(source) + ":" + std::to_string(line) + ": " + why);
}

/// Splits one line into tokens: whitespace-separated, "double quoted" tokens may hold spaces, `#` at the start of a
/// token ends the line.
inline std::vector<std::string> tokens(std::string_view line, std::string_view source, std::size_t number) {
  std::vector<std::string> out;
  std::size_t i = 0;
  auto space = [](char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; };
  while (i < line.size()) {
    while (i < line.size() && space(line[i])) ++i;
    if (i >= line.size() || line[i] == '#') break;
    if (line[i] == '"') {
      const std::size_t end = line.find('"', i + 1);
      if (end == std::string_view::npos) fail_line(source, number, "unterminated quoted path");
      if (end + 1 < line.size() && !space(line[end + 1]) && line[end + 1] != '#')
        fail_line(source, number, "a quoted path must be followed by a space");
      out.emplace_back(line.substr(i + 1, end - i - 1));
      if (out.back().empty()) fail_line(source, number, "empty quoted path");
      i = end + 1;
    } else {
      const std::size_t start = i;
      while (i < line.size() && !space(line[i])) {
        if (line[i] == '"') fail_line(source, number, "a quote inside a path (quote the whole path)");
        ++i;
      }
      out.emplace_back(line.substr(start, i - start));
    }
  }
  return out;
}

inline std::string shorten(std::string_view s) {
  return s.size() > 60 ? "'" + std::string(s.substr(0, 60)) + "...'" : "'" + std::string(s) + "'";
}

inline std::string lower(std::string s) {
  for (auto& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}
}  // namespace dataset_detail

/// Parses manifest text (named `source` in messages); relative paths are resolved against `base_dir`.
inline Manifest parse_manifest(std::string_view text, const std::filesystem::path& base_dir, std::string_view source,
                               const ManifestOptions& opt = {}) {
  namespace fs = std::filesystem;
  using dataset_detail::fail_line;
  Manifest m;
  m.source = std::string(source);
  if (text.find('\0') != std::string_view::npos)
    throw format_error(std::string(source) + ": not a text manifest (it holds NUL bytes)");
  std::map<std::string, std::size_t> seen;  // resolved motion path -> line
  std::size_t number = 0, pos = 0;
  if (text.substr(0, 3) == "\xEF\xBB\xBF") pos = 3;  // UTF-8 byte order mark
  while (pos <= text.size()) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string_view::npos) end = text.size();
    const std::string_view line = text.substr(pos, end - pos);
    ++number;
    pos = end + 1;
    const std::vector<std::string> t = dataset_detail::tokens(line, source, number);
    if (t.empty()) {
      if (end == text.size()) break;
      continue;
    }
    if (t.size() < 2)
      fail_line(source, number, "expected '<audio file> <motion file> [train|val|test] [speaker=<name>]', found " +
                                    std::to_string(t.size()) + " column");
    if (t.size() > 4)
      fail_line(source, number, "expected at most 4 columns ('<audio file> <motion file> [train|val|test] "
                                "[speaker=<name>]'), found " + std::to_string(t.size()));
    ManifestEntry e;
    e.line = number;
    e.key = t[1];
    e.audio = fs::path(t[0]).is_absolute() ? fs::path(t[0]) : base_dir / t[0];
    e.motion = fs::path(t[1]).is_absolute() ? fs::path(t[1]) : base_dir / t[1];
    bool have_speaker = false;
    for (std::size_t c = 2; c < t.size(); ++c) {
      if (t[c].rfind("speaker=", 0) == 0) {
        if (have_speaker) fail_line(source, number, "two speaker= columns");
        e.speaker = t[c].substr(8);
        if (e.speaker.empty()) fail_line(source, number, "empty speaker name in 'speaker='");
        have_speaker = true;
      } else if (auto s = parse_split(t[c])) {
        if (e.split) fail_line(source, number, "two split words");
        e.split = s;
      } else {
        fail_line(source, number, "unknown split " + dataset_detail::shorten(t[c]) +
                                      " in column " + std::to_string(c + 1) +
                                      " (use train, val or test, or speaker=<name>)");
      }
    }
    if (opt.check_files) {
      std::error_code ec;
      if (!fs::is_regular_file(e.audio, ec))
        fail_line(source, number, "audio file " + dataset_detail::shorten(t[0]) +
                                      (fs::exists(e.audio, ec) ? " is not a regular file" : " does not exist") +
                                      " (resolved: " + e.audio.string() + ")");
      if (!fs::exists(e.motion, ec))
        fail_line(source, number, "motion file " + dataset_detail::shorten(t[1]) + " does not exist (resolved: " +
                                      e.motion.string() + ")");
    }
    const std::string norm = e.motion.lexically_normal().string();
    if (auto it = seen.find(norm); it != seen.end())
      fail_line(source, number, "motion file " + dataset_detail::shorten(t[1]) + " is already the clip of line " +
                                    std::to_string(it->second));
    seen.emplace(norm, number);
    m.clips.push_back(std::move(e));
    if (end == text.size()) break;
  }
  if (m.clips.empty()) throw format_error(std::string(source) + ": the manifest lists no clips");
  return m;
}

/// The largest manifest load_manifest reads (io::read_file; FREEMO_MAX_INPUT_MB overrides it).
inline constexpr std::size_t manifest_max_bytes = std::size_t{64} << 20;

/// Reads a manifest file, or scans a folder of pairs matched by stem (see the top of this header).
inline Manifest load_manifest(const std::filesystem::path& path, const ManifestOptions& opt = {}) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::is_directory(path, ec)) {
    const std::string text = io::read_file(path, manifest_max_bytes);  // io_error when missing, unreadable, too large
    return parse_manifest(text, path.parent_path(), path.string(), opt);
  }
  auto has = [](const std::vector<std::string>& list, const std::string& e) {
    return std::find(list.begin(), list.end(), e) != list.end();
  };
  std::map<std::string, std::vector<fs::path>> audio, motion;  // stem -> candidates (sorted by stem)
  for (const auto& d : fs::directory_iterator(path, ec)) {
    const fs::path p = d.path();
    const std::string name = p.filename().string();
    if (name.empty() || name[0] == '.') continue;
    if (d.is_directory(ec)) {
      motion[name].push_back(p);  // an OpenPose frame folder
      continue;
    }
    const std::string e = dataset_detail::lower(p.extension().string());
    if (has(opt.audio_extensions, e)) audio[p.stem().string()].push_back(p);
    else if (has(opt.motion_extensions, e)) motion[p.stem().string()].push_back(p);
  }
  if (ec) throw io_error("cannot list folder '" + path.string() + "': " + ec.message());
  Manifest m;
  m.source = path.string();
  for (const auto& [stem, a] : audio) {
    auto it = motion.find(stem);
    if (it == motion.end())
      throw format_error(path.string() + ": audio file '" + a[0].filename().string() + "' has no motion file of the "
                         "same stem");
    if (a.size() > 1 || it->second.size() > 1)
      throw format_error(path.string() + ": stem '" + stem + "' has " + std::to_string(a.size()) + " audio and " +
                         std::to_string(it->second.size()) + " motion files; a pair needs exactly one of each");
    ManifestEntry e;
    e.audio = a[0];
    e.motion = it->second[0];
    e.key = it->second[0].filename().string();
    m.clips.push_back(std::move(e));
  }
  for (const auto& [stem, mo] : motion)
    if (!audio.count(stem) && mo[0].has_extension())  // sub-folders without audio are ignored
      throw format_error(path.string() + ": motion file '" + mo[0].filename().string() +
                         "' has no audio file of the same stem");
  if (m.clips.empty()) throw format_error(path.string() + ": the folder holds no (audio, motion) pairs");
  return m;
}

/// The split of every clip: as written, or drawn (draw_split).
inline std::vector<Split> assign_splits(const Manifest& m, const SplitOptions& opt = {}) {
  opt.validate();
  std::vector<Split> out;
  out.reserve(m.clips.size());
  for (const auto& e : m.clips) out.push_back(e.split ? *e.split : draw_split(e.key, opt));
  return out;
}

// ---- clips and windows ----------------------------------------------------------------------------------------------

/// A loaded clip: localised frames, confidences, audio features.
template <class T = float>
struct Clip {
  std::string name;        ///< for messages (manifest place or a caller's name)
  Split split = Split::train;
  std::string speaker;
  Tensor<T> frames;        ///< (N, D) localised
  Tensor<T> confidence;    ///< (N, D): each point's confidence for its x and its y
  Tensor<T> features;      ///< (F, C) audio features
  double scale = 1;        ///< the localisation scale (1 when the input was already localised)
};

/// The starts of a clip's windows (see the top of this header).
inline std::vector<std::size_t> window_starts(std::size_t frames, std::size_t half, std::size_t stride,
                                              bool official_range = true) {
  if (half == 0 || stride == 0) throw value_error("window_starts: window length and stride must be positive");
  std::vector<std::size_t> out;
  if (frames < 2 * half + (official_range ? 1 : 0)) return out;
  const std::size_t end = official_range ? frames - 2 * half - 1 : frames - 2 * half + 1;  // exclusive
  for (std::size_t s = 0; s < end; s += stride) out.push_back(s);
  return out;
}

/// A window: clip index, start frame and label.
struct WindowRef {
  std::uint32_t clip = 0;
  std::uint32_t start = 0;
  std::int8_t label = -1;
};

struct DatasetOptions {
  std::size_t window = 25;            ///< T: frames of M_{i-1} and of M_i
  std::size_t stride = 1;             ///< between window starts (official 1)
  bool official_range = true;         ///< starts < N - 2T - 1 (official); false: <= N - 2T
  double fps = 25;                    ///< motion frame rate; clips at another rate are resampled (resample.hpp)
  bool localize = true;               ///< localise each clip with its own neck-nose scale; false: already localised
  LoadOptions motion;                 ///< how motion files are read (layout of .npy/JSON, BVH options)
  /// The default extractor's MFCC preset (psf_dev: 1 row per frame); Dataset::load / from_clips given an extractor
  /// of their own use its rate and coefficients instead.
  audio::MfccOptions features = audio::MfccOptions::psf_dev();
  audio::ChunkPadding pad = audio::ChunkPadding::reflect;  ///< past the features' end (official training: reflect)
  SplitOptions split;                 ///< for clips without a split word
  NormMethod norm = NormMethod::global_xy;
  std::optional<NormStats<double>> stats;        ///< given statistics (else fitted on the training clips)
  std::optional<AutoLabelOptions> labels;        ///< thresholds for every clip (else per speaker)
  std::string default_speaker;                   ///< speaker of clips with none (auto_label_options_for)

  void validate() const {
    if (window == 0 || stride == 0) throw value_error("DatasetOptions: window and stride must be positive");
    if (!(fps > 0) || !std::isfinite(fps)) throw value_error("DatasetOptions: fps must be positive");
    features.validate();
    split.validate();
    if (labels) labels->validate();
    if (stats) stats->validate("DatasetOptions::stats");
  }
  /// Feature rows per motion frame (audio/align.hpp; psf_dev 1, psf_paper 4; value_error if not whole).
  [[nodiscard]] std::size_t feature_rows_per_frame() const {
    return audio::feature_frames_per_motion_frame(features, fps);
  }
};

/// The training labeller role: the switch label c of one window (its 2T localised frames (2T, D), in its clip):
/// 1 (a pose-mode transition), 0 (the same mode) or -1 (left out of training).
///   int label(const Tensor<T>& window, const Clip<T>& clip, const DatasetOptions& options) const;
/// AutoLabeller, the default, is the official rule (auto_label.hpp); one's own labeller (from annotations, another
/// detector) is given to Dataset::load / from_clips.
template <class L, class T>
concept TrainingLabeller = requires(const L& l, const Tensor<T>& window, const Clip<T>& clip,
                                    const DatasetOptions& options) {
  { l.label(window, clip, options) } -> std::convertible_to<int>;
};

/// The labeller's missing member in one sentence (a static_assert; nothing else follows it).
template <class L, class T>
consteval bool check_training_labeller() {
  if constexpr (!TrainingLabeller<L, T>) {
    static_assert(always_false<L>, "freemo TrainingLabeller: missing `int label(const Tensor<T>& window, const "
                                   "Clip<T>& clip, const DatasetOptions&) const`");
    return false;
  } else {
    return true;
  }
}

/// The official labels (auto_label with options.labels, else the clip's speaker's thresholds).
struct AutoLabeller {
  template <class T>
  int label(const Tensor<T>& window, const Clip<T>& clip, const DatasetOptions& options) const {
    const AutoLabelOptions lo =
        options.labels ? *options.labels
                       : auto_label_options_for(clip.speaker.empty() ? options.default_speaker : clip.speaker);
    return auto_label(window, lo);
  }
};

/// B windows in FreeMo's channel-first layout (see the top of this header). Reused across steps: fill() keeps the
/// memory when B does not change.
template <class T = float>
struct Batch {
  Tensor<T> pre_poses, poses, pre_conf, conf, audio, rhythm_target;
  std::vector<int> labels;
  std::vector<WindowRef> windows;
  [[nodiscard]] std::size_t size() const { return labels.size(); }
};

namespace dataset_detail {
template <class T>
Motion<T> to_freemo54(Motion<T> m, const std::string& where) {
  if (m.dims() != 2)
    throw value_error(where + ": the motion is " + std::to_string(m.dims()) + "D; windows need the 2D freemo54 layout "
                      "(retarget and project a BVH first)");
  if (same_layout(m.skeleton, freemo54())) return m;
  if (same_layout(m.skeleton, body25_hands())) {
    std::vector<std::size_t> keep(std::begin(freemo_upper_body_points), std::end(freemo_upper_body_points));
    for (std::size_t k = 25; k < 67; ++k) keep.push_back(k);
    Motion<T> r = m.select(keep);
    r.skeleton = freemo54();
    return r;
  }
  throw value_error(where + ": skeleton '" + m.skeleton.name + "' is neither freemo54 nor body25_hands");
}

/// Runs f, prefixing any kit error with `where` (keeping its type).
template <class F>
auto with_place(const std::string& where, F&& f) -> decltype(f()) {
  try {
    return f();
  } catch (const format_error& e) {
    throw format_error(where + ": " + e.what());
  } catch (const io_error& e) {
    throw io_error(where + ": " + e.what());
  } catch (const shape_error& e) {
    throw shape_error(where + ": " + e.what());
  } catch (const value_error& e) {
    throw value_error(where + ": " + e.what());
  }
}
}  // namespace dataset_detail

/// Loads one clip: the motion (one motion per file, converted to freemo54, resampled to options.fps, localised unless
/// options.localize is false) and the audio features from `features` (an audio::FeatureExtractor, audio::Mfcc by
/// default; the audio is read at its sample rate). Errors name `where`.
template <class T = float, class Extractor>
Clip<T> load_clip(const std::filesystem::path& audio_path, const std::filesystem::path& motion_path,
                  const DatasetOptions& options, const Extractor& features, const std::string& where) {
  if constexpr (!audio::check_feature_extractor<Extractor, T>()) {
    return Clip<T>{};  // not reached: the check stops the build with its message
  } else {
    return dataset_detail::with_place(where, [&] {
      Clip<T> c;
      c.name = where;
      MotionSet<T> set = load_motions<T>(motion_path, options.motion);
      if (set.size() != 1)
        throw format_error("motion file '" + motion_path.string() + "' holds " + std::to_string(set.size()) +
                           " motions; a clip needs exactly one");
      Motion<T> m = dataset_detail::to_freemo54(std::move(set[0]), "motion file '" + motion_path.string() + "'");
      if (std::abs(m.fps - options.fps) > 1e-9) m = resample(m, options.fps);
      const std::size_t n = m.frames(), p = m.points();
      if (options.localize) {
        Localized<T> l = localize(m, "motion file '" + motion_path.string() + "'");
        c.frames = std::move(l.frames);
        c.scale = static_cast<double>(l.scale);
      } else {
        Tensor<T> raw = pose_frames(m);
        for (std::size_t t = 0; t < n; ++t)  // a missing point at (0, 0), as localize places it
          for (std::size_t j = 0; j < p; ++j)
            if (!(m.conf(t, j) > T(0))) raw(t, 2 * j) = raw(t, 2 * j + 1) = T(0);
        norm_detail::require_finite("motion file '" + motion_path.string() + "'", raw);
        c.frames = std::move(raw);
      }
      c.confidence = Tensor<T>::from_shape({n, 2 * p});
      for (std::size_t t = 0; t < n; ++t)
        for (std::size_t j = 0; j < p; ++j) c.confidence(t, 2 * j) = c.confidence(t, 2 * j + 1) = m.conf(t, j);
      audio::ReadOptions ro;
      ro.sample_rate = features.sample_rate();
      const audio::Audio a = audio::read_audio(audio_path, ro);
      c.features = features.compute(std::span<const float>(a.samples));
      return c;
    });
  }
}

/// The clips of a manifest, their windows and labels, and the normalisation statistics (see the top of this header).
template <class T = float>
class Dataset {
 public:
  /// Loads every clip of the manifest (splits as written or drawn), fits or takes the statistics, labels the windows
  /// with `labeller` (a TrainingLabeller; the official auto_label by default). The features are MFCCs of
  /// options.features.
  template <class Labeller = AutoLabeller>
  static Dataset load(const Manifest& manifest, const DatasetOptions& options = {}, const Labeller& labeller = {}) {
    options.validate();
    return load(manifest, options, labeller, audio::Mfcc<T>(options.features, audio::FftRigor::estimate));
  }

  /// The same with the features of `features`, an audio::FeatureExtractor of one's own (its rows per second a whole
  /// multiple of options.fps; options.features is not used).
  template <class Labeller, class Extractor>
  static Dataset load(const Manifest& manifest, const DatasetOptions& options, const Labeller& labeller,
                      const Extractor& features) {
    if constexpr (!audio::check_feature_extractor<Extractor, T>() || !check_training_labeller<Labeller, T>()) {
      return Dataset{};  // not reached: the check stops the build with its message
    } else {
      options.validate();
      const std::vector<Split> splits = assign_splits(manifest, options.split);
      std::vector<Clip<T>> clips;
      clips.reserve(manifest.clips.size());
      for (std::size_t i = 0; i < manifest.clips.size(); ++i) {
        const ManifestEntry& e = manifest.clips[i];
        Clip<T> c = load_clip<T>(e.audio, e.motion, options, features, manifest.where(e));
        c.split = splits[i];
        c.speaker = e.speaker;
        clips.push_back(std::move(c));
      }
      return from_clips(std::move(clips), options, labeller, features);
    }
  }

  /// A dataset of clips already in memory (frames localised unless you localise them here: options.localize is not
  /// applied to them).
  /// Their features are options.features' MFCCs (that many rows per frame).
  template <class Labeller = AutoLabeller>
  static Dataset from_clips(std::vector<Clip<T>> clips, const DatasetOptions& options = {},
                            const Labeller& labeller = {}) {
    if constexpr (!check_training_labeller<Labeller, T>()) {
      return Dataset{};  // not reached: the check stops the build with its message
    } else {
      options.validate();
      return build(std::move(clips), options, labeller, options.feature_rows_per_frame(), 0);
    }
  }
  /// The same for clips whose features come from `features` (an audio::FeatureExtractor): its rows per second and
  /// coefficients.
  template <class Labeller, class Extractor>
  static Dataset from_clips(std::vector<Clip<T>> clips, const DatasetOptions& options, const Labeller& labeller,
                            const Extractor& features) {
    if constexpr (!audio::check_feature_extractor<Extractor, T>() || !check_training_labeller<Labeller, T>()) {
      return Dataset{};  // not reached: the check stops the build with its message
    } else {
      options.validate();
      return build(std::move(clips), options, labeller,
                   audio::feature_rows_per_motion_frame(features.rows_per_second(), options.fps),
                   static_cast<std::size_t>(features.coefficients()));
    }
  }

  [[nodiscard]] const DatasetOptions& options() const { return opt_; }

  [[nodiscard]] const std::vector<Clip<T>>& clips() const { return clips_; }
  [[nodiscard]] const NormStats<T>& stats() const { return stats_; }
  [[nodiscard]] std::size_t dims() const { return dims_; }                  ///< D (108)
  [[nodiscard]] std::size_t feature_coefficients() const { return coeffs_; }  ///< C
  [[nodiscard]] std::size_t audio_rows() const { return opt_.window * rows_per_frame_; }  ///< A
  [[nodiscard]] std::size_t feature_rows_per_frame() const { return rows_per_frame_; }   ///< A / T
  [[nodiscard]] std::size_t dropped_windows() const { return dropped_; }   ///< windows without audio

  /// Every window of a split (labels 1, 0 and -1).
  [[nodiscard]] std::span<const WindowRef> windows(Split s) const { return windows_[static_cast<std::size_t>(s)]; }
  /// The windows of a split with label 1 (pose mode) or 0 (rhythm mode).
  [[nodiscard]] std::span<const WindowRef> windows(Split s, int label) const {
    if (label != 0 && label != 1)
      throw value_error("Dataset::windows: label must be 0 or 1, not " + std::to_string(label));
    return by_label_[static_cast<std::size_t>(s)][static_cast<std::size_t>(label)];
  }

  /// Fills `batch` with the windows `refs` (see the top of this header for the layout).
  void fill(std::span<const WindowRef> refs, Batch<T>& batch) const {
    const std::size_t b = refs.size(), d = dims_, t = opt_.window, c = coeffs_, a = audio_rows();
    ensure_shape(batch.pre_poses, {b, d, t});
    ensure_shape(batch.poses, {b, d, t});
    ensure_shape(batch.pre_conf, {b, d, t});
    ensure_shape(batch.conf, {b, d, t});
    ensure_shape(batch.rhythm_target, {b, d, t});
    ensure_shape(batch.audio, {b, c, a});
    batch.labels.resize(b);
    batch.windows.assign(refs.begin(), refs.end());
    for (std::size_t k = 0; k < b; ++k) {
      const WindowRef& r = refs[k];
      if (r.clip >= clips_.size()) throw value_error("Dataset::fill: window of clip " + std::to_string(r.clip) +
                                                     ", the dataset has " + std::to_string(clips_.size()));
      const Clip<T>& clip = clips_[r.clip];
      const std::size_t s = r.start, n = clip.frames.shape()[0];
      if (s + 2 * t > n)
        throw value_error("Dataset::fill: window at frame " + std::to_string(s) + " runs past clip '" + clip.name +
                          "' (" + std::to_string(n) + " frames)");
      batch.labels[k] = r.label;
      for (std::size_t j = 0; j < d; ++j) {
        const T m = stats_.mean(j), sd = stats_.stddev(j);
        T* pre = batch.pre_poses.data() + (k * d + j) * t;
        T* cur = batch.poses.data() + (k * d + j) * t;
        T* pc = batch.pre_conf.data() + (k * d + j) * t;
        T* cc = batch.conf.data() + (k * d + j) * t;
        T* rt = batch.rhythm_target.data() + (k * d + j) * t;
        double sum = 0;
        for (std::size_t f = 0; f < t; ++f) {
          pc[f] = clip.confidence(s + f, j);
          cc[f] = clip.confidence(s + t + f, j);
          // A missing point enters the network at the mean (normalised 0); the losses leave it out.
          pre[f] = pc[f] > T(0) ? (clip.frames(s + f, j) - m) / sd : T(0);
          cur[f] = cc[f] > T(0) ? (clip.frames(s + t + f, j) - m) / sd : T(0);
          sum += static_cast<double>(cur[f]);
        }
        const T mean = static_cast<T>(sum / static_cast<double>(t));
        for (std::size_t f = 0; f < t; ++f) rt[f] = cur[f] - mean;
      }
      // Audio: the features of M_i's motion frames [s + T, s + 2T) (audio/align.hpp), padded past the end.
      // (Written in place, transposed to (C, rows): a step's batches allocate nothing once sized.)
      T* audio = batch.audio.data() + k * c * a;
      audio::visit_features_for_motion_frames(clip.features, s + t, s + 2 * t, rows_per_frame_, opt_.pad,
                                              [&](std::size_t row, const T* src) {
                                                if (row >= a) return;
                                                for (std::size_t q = 0; q < c; ++q)
                                                  audio[q * a + row] = src ? src[q] : T(0);
                                              });
    }
  }

 private:
  /// The dataset of `clips` at `rows_per_frame` feature rows per motion frame; `coefficients` per row (0: any, the
  /// same in every clip).
  template <class Labeller>
  static Dataset build(std::vector<Clip<T>> clips, const DatasetOptions& options, const Labeller& labeller,
                       std::size_t rows_per_frame, std::size_t coefficients) {
    Dataset d;
    d.opt_ = options;
    d.rows_per_frame_ = rows_per_frame;
    d.clips_ = std::move(clips);
    if (d.clips_.empty()) throw value_error("Dataset: no clips");
    const std::size_t dims = d.clips_[0].frames.dimension() == 2 ? d.clips_[0].frames.shape()[1] : 0;
    std::size_t coeffs = 0;
    for (std::size_t i = 0; i < d.clips_.size(); ++i) {
      const Clip<T>& c = d.clips_[i];
      const std::string who = "Dataset: clip '" + c.name + "'";
      norm_detail::require_frames(who, c.frames);
      if (c.frames.shape()[1] != dims)
        throw shape_error(who + " has " + std::to_string(c.frames.shape()[1]) + " dimensions, the first clip " +
                          std::to_string(dims));
      require_shape(who, "confidence", c.confidence, {c.frames.shape()[0], dims});
      if (c.features.dimension() != 2 || c.features.shape()[1] == 0)
        throw shape_error(who + ": features have shape " + shape_string(c.features.shape()) + ", expected (F, C)");
      if (i == 0) coeffs = coefficients ? coefficients : c.features.shape()[1];
      if (c.features.shape()[1] != coeffs)
        throw shape_error(who + " has " + std::to_string(c.features.shape()[1]) + " feature coefficients, " +
                          (coefficients ? "the feature extractor gives " : "the first clip ") + std::to_string(coeffs));
      if (d.clips_.size() > std::numeric_limits<std::uint32_t>::max() ||
          c.frames.shape()[0] > std::numeric_limits<std::uint32_t>::max())
        throw value_error(who + " is too long");
    }
    d.dims_ = dims;
    d.coeffs_ = coeffs;
    // Statistics: given, or fitted on every frame of the training clips.
    if (options.stats) {
      if (options.stats->dims() != dims)
        throw shape_error("Dataset: the given statistics have " + std::to_string(options.stats->dims()) +
                          " dimensions, the clips " + std::to_string(dims));
      d.stats_.method = options.stats->method;
      d.stats_.mean = xt::cast<T>(options.stats->mean);
      d.stats_.stddev = xt::cast<T>(options.stats->stddev);
    } else {
      std::vector<Tensor<T>> train, train_conf;
      for (const auto& c : d.clips_)
        if (c.split == Split::train) {
          train.push_back(c.frames);
          train_conf.push_back(c.confidence);
        }
      if (train.empty())
        throw value_error("Dataset: no training clip to fit the normalisation statistics on (give options.stats)");
      d.stats_ = fit_norm_stats(std::span<const Tensor<T>>(train), options.norm,
                                std::span<const Tensor<T>>(train_conf));
    }
    // Windows and labels.
    const std::size_t half = options.window;
    for (std::size_t i = 0; i < d.clips_.size(); ++i) {
      const Clip<T>& c = d.clips_[i];
      Tensor<T> w = Tensor<T>::from_shape({2 * half, dims});
      for (std::size_t s : window_starts(c.frames.shape()[0], half, options.stride, options.official_range)) {
        if ((s + half) * d.rows_per_frame_ >= c.features.shape()[0]) {  // no feature row for M_i at all
          ++d.dropped_;
          continue;
        }
        std::copy(c.frames.data() + s * dims, c.frames.data() + (s + 2 * half) * dims, w.data());
        const int label = labeller.label(w, c, options);
        if (label < -1 || label > 1)
          throw value_error("Dataset: the labeller gave " + std::to_string(label) + " for a window of clip '" +
                            c.name + "' (labels are 1, 0 or -1)");
        const WindowRef r{static_cast<std::uint32_t>(i), static_cast<std::uint32_t>(s),
                          static_cast<std::int8_t>(label)};
        d.windows_[static_cast<std::size_t>(c.split)].push_back(r);
        if (label >= 0) d.by_label_[static_cast<std::size_t>(c.split)][static_cast<std::size_t>(label)].push_back(r);
      }
    }
    return d;
  }

  DatasetOptions opt_;
  std::vector<Clip<T>> clips_;
  NormStats<T> stats_;
  std::size_t dims_ = 0, coeffs_ = 0, rows_per_frame_ = 1, dropped_ = 0;
  std::vector<WindowRef> windows_[3];
  std::vector<WindowRef> by_label_[3][2];
};

// ---- sampling -------------------------------------------------------------------------------------------------------

/// Uniform integer in [0, n) without modulo bias.
inline std::size_t uniform_index(Rng& rng, std::size_t n) {
  if (n == 0) throw value_error("uniform_index: empty range");
  const std::uint64_t un = n, limit = (0 - un) % un;  // 2^64 mod n
  for (;;) {
    const std::uint64_t r = rng.next_u64();
    if (r >= limit) return static_cast<std::size_t>(r % un);
  }
}

/// Fisher-Yates shuffle driven by the kit's Rng (the same order on every platform).
template <class V>
void shuffle(std::vector<V>& v, Rng& rng) {
  for (std::size_t i = v.size(); i > 1; --i) std::swap(v[i - 1], v[uniform_index(rng, i)]);
}

/// The mean frame (D,) over every frame of the clips of `split`, in their localised units (FreeMo's default initial
/// pose for generation: the training mean pose); each value is the mean over the frames where its point is present
/// (0 for a point missing in every frame). value_error when the split has no frame.
template <class T>
Tensor<T> mean_frame(const Dataset<T>& data, Split split = Split::train) {
  const std::size_t D = data.dims();
  std::vector<double> sum(D, 0.0), count(D, 0.0);
  double frames = 0;
  for (const auto& c : data.clips()) {
    if (c.split != split) continue;
    for (std::size_t f = 0; f < c.frames.shape()[0]; ++f)
      for (std::size_t d = 0; d < D; ++d)
        if (c.confidence(f, d) > T(0)) {
          sum[d] += c.frames(f, d);
          count[d] += 1;
        }
    frames += static_cast<double>(c.frames.shape()[0]);
  }
  if (frames == 0) throw value_error(std::string("mean_frame: the ") + split_name(split) + " split has no frame");
  Tensor<T> m = Tensor<T>::from_shape({D});
  for (std::size_t d = 0; d < D; ++d) m(d) = count[d] > 0 ? static_cast<T>(sum[d] / count[d]) : T(0);
  return m;
}

/// The points (indices into the layout, ascending) that are missing in every frame of every clip of `split`: what a
/// model trained on it never saw, so generation marks them missing too (ModelCard::absent_points). Empty when the
/// split has no clip.
template <class T>
std::vector<std::size_t> absent_points(const Dataset<T>& data, Split split = Split::train) {
  const std::size_t P = data.dims() / 2;
  std::vector<bool> seen(P, false);
  bool any = false;
  for (const auto& c : data.clips()) {
    if (c.split != split) continue;
    any = true;
    for (std::size_t f = 0; f < c.frames.shape()[0]; ++f)
      for (std::size_t p = 0; p < P; ++p) seen[p] = seen[p] || c.confidence(f, 2 * p) > T(0);
  }
  std::vector<std::size_t> out;
  if (!any) return out;
  for (std::size_t p = 0; p < P; ++p)
    if (!seen[p]) out.push_back(p);
  return out;
}

/// One epoch of the official balanced sampling (see the top of this header).
struct EpochPlan {
  std::size_t batch = 0;
  std::vector<WindowRef> trans;  ///< shuffled c = 1 windows
  std::vector<WindowRef> zero;   ///< shuffled c = 0 windows
  [[nodiscard]] std::size_t steps() const { return batch ? std::min(trans.size(), zero.size()) / batch : 0; }
  [[nodiscard]] std::span<const WindowRef> trans_batch(std::size_t k) const { return part(trans, k); }
  [[nodiscard]] std::span<const WindowRef> zero_batch(std::size_t k) const { return part(zero, k); }

 private:
  [[nodiscard]] std::span<const WindowRef> part(const std::vector<WindowRef>& v, std::size_t k) const {
    if (k >= steps()) throw value_error("EpochPlan: step " + std::to_string(k) + " of " + std::to_string(steps()));
    return std::span<const WindowRef>(v).subspan(k * batch, batch);
  }
};

/// Shuffles the c = 1 and c = 0 windows of `split` with `rng` (trans first, then zero) into an epoch of batches of
/// `batch` (official 64).
template <class T>
EpochPlan plan_epoch(const Dataset<T>& data, Split split, std::size_t batch, Rng& rng) {
  if (batch == 0) throw value_error("plan_epoch: batch size must be positive");
  EpochPlan p;
  p.batch = batch;
  const auto t = data.windows(split, 1), z = data.windows(split, 0);
  p.trans.assign(t.begin(), t.end());
  p.zero.assign(z.begin(), z.end());
  shuffle(p.trans, rng);
  shuffle(p.zero, rng);
  return p;
}

}  // namespace freemo::motion
