// The Python module `freemo` (docs/python.md): the kit's features, trained models, switch codes and metrics on numpy
// arrays. One translation unit; built by examples/python/CMakeLists.txt into <build>/python.
//
// Arrays in: float32 (float64 for the metrics), C-contiguous; an array of another dtype or layout is converted once.
// Audio samples are read in place (a span over the array's buffer) when no resampling is needed; what the kit takes
// as a tensor of its own (an initial pose, a history chunk, MFCC, z, motions for the metrics) is copied into one
// aligned tensor, with the official layouts' transposes folded into that copy. Arrays out: each owns the kit's
// buffer through a capsule (no copy); its `base` is that capsule.
//
// Threads: every call that computes releases the GIL (py::gil_scoped_release) once its inputs are converted; a loaded
// model is const and each call has its own workspace, so one Model may be used from several Python threads at once.
// Errors: the kit's exceptions become Python's with the kit's message (shape_error: freemo.ShapeError, format_error:
// freemo.FormatError, both ValueError; value_error: ValueError; io_error: OSError; any other freemo::error:
// RuntimeError).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <utility>
#include <variant>
#include <vector>

#include "cli/model_presets.hpp"
#include "freemo/audio/align.hpp"
#include "freemo/audio/audio_file.hpp"
#include "freemo/audio/mfcc.hpp"
#include "freemo/audio/mfcc_options.hpp"
#include "freemo/audio/resample.hpp"
#include "freemo/core/error.hpp"
#include "freemo/core/random.hpp"
#include "freemo/core/tensor.hpp"
#include "freemo/eval/diversity.hpp"
#include "freemo/eval/fgd.hpp"
#include "freemo/eval/lvd.hpp"
#include "freemo/eval/motion_input.hpp"
#include "freemo/io/checkpoint.hpp"
#include "freemo/model/checkpoint.hpp"
#include "freemo/model/generate.hpp"
#include "freemo/model/official_checkpoint.hpp"
#include "freemo/model/seam_smoothing.hpp"
#include "freemo/model/switch_spec.hpp"
#include "freemo/model/trained.hpp"
#include "freemo/motion/skeleton.hpp"
#include "freemo/nn/precision.hpp"
#include "freemo/text/textgrid.hpp"
#include "freemo/version.hpp"

namespace py = pybind11;
namespace fs = std::filesystem;

namespace freemo::python {

using FloatArray = py::array_t<float, py::array::c_style | py::array::forcecast>;
using DoubleArray = py::array_t<double, py::array::c_style | py::array::forcecast>;

// ---- arrays ---------------------------------------------------------------------------------------------------------

/// A tensor of the kit as a numpy array that owns its buffer (moved, not copied).
template <class T>
py::array_t<T> to_numpy(Tensor<T>&& t) {
  auto* owner = new Tensor<T>(std::move(t));
  py::capsule base(owner, [](void* p) { delete static_cast<Tensor<T>*>(p); });
  std::vector<py::ssize_t> shape(owner->shape().begin(), owner->shape().end());
  return py::array_t<T>(shape, owner->data(), base);
}

/// A vector as a 1-D numpy array that owns it.
template <class T>
py::array_t<T> to_numpy(std::vector<T>&& v) {
  auto* owner = new std::vector<T>(std::move(v));
  py::capsule base(owner, [](void* p) { delete static_cast<std::vector<T>*>(p); });
  return py::array_t<T>({static_cast<py::ssize_t>(owner->size())}, owner->data(), base);
}

/// `o` as a C-contiguous array of T (converted once when it is not one); TypeError naming `what` otherwise.
template <class T>
py::array_t<T, py::array::c_style | py::array::forcecast> as_array(const py::handle& o, const std::string& what) {
  auto a = py::array_t<T, py::array::c_style | py::array::forcecast>::ensure(o);
  if (!a) throw py::type_error(what + " must be a numpy array (or a sequence of numbers), not " +
                               std::string(py::str(py::type::handle_of(o).attr("__name__"))));
  return a;
}

/// A copy of the array as a tensor of the kit (which owns aligned memory).
template <class T>
Tensor<T> to_tensor(const py::array_t<T, py::array::c_style | py::array::forcecast>& a) {
  Shape shape(a.shape(), a.shape() + a.ndim());
  Tensor<T> t = Tensor<T>::from_shape(shape);
  std::copy_n(a.data(), static_cast<std::size_t>(a.size()), t.data());
  return t;
}

template <class T>
Tensor<T> to_tensor(const py::handle& o, const std::string& what) {
  return to_tensor<T>(as_array<T>(o, what));
}

/// A str, bytes or os.PathLike as a path; nullopt for anything else (an array).
inline std::optional<fs::path> as_path(const py::handle& o) {
  if (py::isinstance<py::str>(o) || py::isinstance<py::bytes>(o) || py::hasattr(o, "__fspath__"))
    return fs::path(py::module_::import("os").attr("fsdecode")(o).cast<std::string>());
  return std::nullopt;
}

inline fs::path path_arg(const py::handle& o, const std::string& what) {
  if (auto p = as_path(o)) return *p;
  throw py::type_error(what + " must be a path (str or os.PathLike)");
}

// ---- speech ---------------------------------------------------------------------------------------------------------

/// Speech as the kit reads it: mono samples in [-1, 1] at `rate` Hz, either decoded from a file (owned) or the
/// caller's array, used in place when it already has the rate wanted.
struct Speech {
  std::string name;                 ///< the file, or "the audio array"
  std::optional<fs::path> path;     ///< when read from a file
  std::vector<float> owned;         ///< decoded or resampled samples
  py::object keep;                  ///< the caller's array while `samples` points into it
  std::span<const float> samples;
  double rate = 0;

  Speech() = default;
  Speech(Speech&&) = default;  // a vector's move keeps its buffer, so `samples` stays valid
  Speech& operator=(Speech&&) = default;
  Speech(const Speech&) = delete;
  Speech& operator=(const Speech&) = delete;

  [[nodiscard]] double duration() const { return rate > 0 ? double(samples.size()) / rate : 0.0; }
  /// As audio::Audio (a copy), for the detectors that read one.
  [[nodiscard]] audio::Audio audio() const {
    audio::Audio a;
    a.samples.assign(samples.begin(), samples.end());
    a.sample_rate = rate;
    a.source.path = name;
    return a;
  }
};

/// Reads `speech` (a path, or a 1-D array of samples at `rate` Hz, default `target`) at `target` Hz. Called with the
/// GIL held (it looks at Python objects); decoding and resampling release it.
inline Speech read_speech(const py::handle& speech, std::optional<double> rate, double target,
                          const std::string& who) {
  Speech s;
  s.rate = target;
  if (auto p = as_path(speech)) {
    if (rate) throw value_error(who + ": rate is the sample rate of an audio array; a file says its own");
    s.path = *p;
    s.name = p->string();
    audio::ReadOptions ro;
    ro.sample_rate = target;
    {
      py::gil_scoped_release nogil;
      s.owned = audio::read_audio(*p, ro).samples;
    }
    s.samples = s.owned;
    return s;
  }
  s.name = "the audio array";
  const FloatArray a = as_array<float>(speech, who + ": audio");
  if (a.ndim() != 1)
    throw shape_error(who + ": the audio array has shape " + shape_string(std::vector<py::ssize_t>(
                                                                 a.shape(), a.shape() + a.ndim())) +
                      ", expected (samples,): mono samples in [-1, 1]");
  const std::span<const float> in(a.data(), static_cast<std::size_t>(a.size()));
  if (in.empty()) throw value_error(who + ": the audio array is empty");
  for (std::size_t i = 0; i < in.size(); ++i)
    if (!std::isfinite(in[i]))
      throw value_error(who + ": the audio array holds a non-finite sample (" + std::to_string(in[i]) +
                        ") at index " + std::to_string(i));
  const double r = rate.value_or(target);
  if (!(std::isfinite(r) && r > 0)) throw value_error(who + ": rate must be a positive number of Hz, not " +
                                                       std::to_string(r));
  if (r == target) {
    s.keep = a;
    s.samples = in;
  } else {
    py::gil_scoped_release nogil;
    s.owned = audio::resample(in, r, target);
    s.samples = s.owned;
  }
  return s;
}

/// The named MFCC preset (the command line's `freemo features --preset`).
inline audio::MfccOptions mfcc_preset(const std::string& name) {
  if (name == "psf_paper") return audio::MfccOptions::psf_paper();
  if (name == "psf_dev") return audio::MfccOptions::psf_dev();
  if (name == "kaldi") return audio::MfccOptions::kaldi();
  throw value_error("features: unknown preset '" + name + "' (choose psf_paper, psf_dev or kaldi)");
}

/// MFCC of the speech (frames, coefficients); value_error when it is shorter than one frame.
inline Tensor<float> mfcc_of(const Speech& s, const audio::MfccOptions& o, const std::string& who) {
  const audio::Mfcc<float, double> mfcc(o);
  if (mfcc.num_frames(s.samples.size()) == 0)
    throw value_error(who + ": " + (s.path ? "'" + s.name + "'" : s.name) + " is " + std::to_string(s.duration()) +
                      " s long, shorter than one " + o.name + " frame (" + std::to_string(o.frame_length) +
                      " samples)");
  return mfcc.compute(s.samples);
}

// ---- switch codes ---------------------------------------------------------------------------------------------------

/// What chooses the switch codes: a specification ("keyword", "prosody", "prosody:R", "manual:0101...",
/// "bernoulli:P"), the codes themselves, or nothing (keyword with a TextGrid, prosody without).
struct SwitchChoice {
  std::optional<std::string> spec;
  std::optional<std::vector<int>> codes;
  std::optional<fs::path> textgrid;
  std::string option;  ///< the argument's name in messages: "switch" (generate) or "detector" (switch_codes)
};

inline SwitchChoice switch_choice(const py::handle& sw, const py::handle& textgrid, const std::string& who,
                                  const std::string& option) {
  SwitchChoice c;
  c.option = option;
  if (!textgrid.is_none()) c.textgrid = path_arg(textgrid, who + ": textgrid");
  if (sw.is_none()) return c;
  if (py::isinstance<py::str>(sw)) {
    c.spec = sw.cast<std::string>();
    return c;
  }
  const auto a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(sw);
  if (!a || a.ndim() != 1)
    throw py::type_error(who + ": " + option +
                         " must be a specification (str) or a sequence of codes (0 or 1), one per chunk");
  std::vector<int> codes;
  for (py::ssize_t i = 0; i < a.size(); ++i) {
    const double v = a.data()[i];
    if (v != 0 && v != 1)
      throw value_error(who + ": " + option + " code " + std::to_string(i) + " is " + std::to_string(v) +
                        ", not 0 or 1");
    codes.push_back(static_cast<int>(v));
  }
  c.codes = std::move(codes);
  return c;
}

/// The `n` codes the choice gives for the speech (the command line's rules: `freemo generate --switch`).
inline std::vector<int> switch_codes_of(const SwitchChoice& c, const Speech& speech, std::size_t n,
                                        std::uint64_t seed, const std::string& who) {
  if (c.codes) {
    if (c.codes->size() < n)
      throw value_error(who + ": " + c.option + " gives " + std::to_string(c.codes->size()) +
                        " codes, the audio needs " + std::to_string(n) + " (one per started second)");
    return std::vector<int>(c.codes->begin(), c.codes->begin() + static_cast<std::ptrdiff_t>(n));
  }
  const model::SwitchSource source{.command = who, .option = c.option, .words = "textgrid=PATH"};
  const model::SwitchSpec spec =
      c.spec ? model::parse_switch_spec(*c.spec, source) : model::default_switch_spec(c.textgrid.has_value());
  if (spec.kind != model::SwitchKind::keyword && c.textgrid)
    throw value_error(who + ": textgrid is used by " + c.option + "='keyword' only");
  std::optional<text::TextGrid> words;
  if (c.textgrid) words = text::read_textgrid(*c.textgrid);
  std::optional<audio::Audio> sound;
  if (spec.kind == model::SwitchKind::prosody) sound = speech.audio();
  const model::SwitchInputs inputs{
      .chunks = n, .speech = sound ? &*sound : nullptr, .words = words ? &*words : nullptr, .seed = seed};
  return model::switch_codes(spec, inputs, source);
}

inline py::array_t<std::int32_t> codes_array(const std::vector<int>& codes) {
  std::vector<std::int32_t> v(codes.begin(), codes.end());
  return to_numpy(std::move(v));
}

// ---- models ---------------------------------------------------------------------------------------------------------

template <class Net>
struct Loaded {
  std::unique_ptr<model::Parameters<Net>> params;
  model::ModelCard<float> card;
};

/// A trained model of one of the presets the kit knows, with its card; const once loaded.
struct Model {
  std::string path;
  std::variant<Loaded<model::SmallFreeMo<float>>, Loaded<model::PaperFreeMo<float>>> loaded;

  template <class F>
  decltype(auto) visit(F&& f) const {
    return std::visit(std::forward<F>(f), loaded);
  }
  [[nodiscard]] const model::ModelCard<float>& card() const {
    return visit([](const auto& l) -> const model::ModelCard<float>& { return l.card; });
  }
};

inline std::shared_ptr<Model> load_model(const fs::path& path) {
  auto out = std::make_shared<Model>();
  out->path = path.string();
  const io::Checkpoint ckpt = io::load_checkpoint(path);
  model::ModelCard<float> card = model::model_card<float>(ckpt, out->path);
  cli::with_preset(card.preset, [&]<class Net>() {
    Loaded<Net> l{std::make_unique<model::Parameters<Net>>(Net{}, 0), std::move(card)};
    model::load_into(*l.params, ckpt, out->path);
    out->loaded = std::move(l);
  });
  return out;
}

template <class Net>
constexpr std::size_t latent_dim_of(const Loaded<Net>&) {
  return Net::latent_dim;
}

/// MFCC rows of one chunk's audio, (B, 13, rows) in forward_chunk: frames_per_chunk x rows per motion frame.
inline std::size_t chunk_audio_rows(const model::ModelCard<float>& card) {
  return card.frames_per_chunk * audio::feature_frames_per_motion_frame(card.feature_options(), card.fps);
}

/// Settings of Model.generate, converted from Python before the GIL is released.
struct GenerateSettings {
  SwitchChoice sw;
  std::size_t samples = 64;
  std::uint64_t seed = 0;
  std::optional<Tensor<float>> initial;
  nn::Precision precision = nn::Precision::fp32;
  bool smooth_seams = false;
};

/// Model.generate: as `freemo generate` (cmd_generate.hpp), returning (samples, frames, D) in localised units.
template <class Net>
Tensor<float> generate_with(const Loaded<Net>& m, const Speech& speech, const GenerateSettings& s) {
  const model::ModelCard<float>& card = m.card;
  model::check_sample_count(s.samples, "generate: samples");
  const std::size_t n = model::chunks_for_duration(speech.duration());
  if (n == 0) throw value_error("generate: " + speech.name + " holds no samples");
  const std::vector<int> codes = switch_codes_of(s.sw, speech, n, s.seed, "generate");
  const audio::MfccOptions fopt = card.feature_options();
  const Tensor<float> features = mfcc_of(speech, fopt, "generate");
  const Tensor<float> initial =
      s.initial ? model::initial_pose_frames(*s.initial, card.frames_per_chunk, Net::pose_dim, "the initial pose")
                : card.mean_pose_chunk();
  model::GenerateOptions gopt = model::generate_options(card, s.samples, s.seed);
  gopt.precision = s.precision;
  const std::size_t rows = audio::feature_frames_per_motion_frame(fopt, card.fps);
  Tensor<float> motion =
      model::generate(m.params->net(), m.params->weights(), card.stats, features, rows, codes, initial, gopt);
  if (s.smooth_seams) model::smooth_seams(motion, {.chunk = card.frames_per_chunk});
  return motion;
}

/// Model.forward_chunk: the official module's forward on one chunk. history (T, B, P) time-major and normalised,
/// mfcc (B, A, rows), z (B, latent); returns (T, B, P) normalised.
template <class Net>
Tensor<float> forward_chunk_with(const Loaded<Net>& m, const Tensor<float>& history,
                                 const std::optional<Tensor<float>>& mfcc, const std::optional<Tensor<float>>& z,
                                 model::Mode mode, std::uint64_t seed) {
  const char* who = "forward_chunk";
  const std::size_t T = m.card.frames_per_chunk, P = Net::pose_dim, A = Net::audio_dim;
  if (history.dimension() != 3 || history.shape()[0] != T || history.shape()[2] != P || history.shape()[1] == 0)
    throw shape_error(std::string(who) + ": history has shape " + shape_string(history.shape()) + ", expected (" +
                      std::to_string(T) + ", B, " + std::to_string(P) + "): frames x batch x pose, time-major");
  const std::size_t B = history.shape()[1];
  if (B > model::max_generate_samples)
    throw value_error(std::string(who) + ": a batch of " + std::to_string(B) + " rows is over the limit of " +
                      std::to_string(model::max_generate_samples));
  eval::require_finite(who, "history", history);
  const std::size_t rows = chunk_audio_rows(m.card);
  Tensor<float> audio;
  if (mfcc) {
    require_shape(who, "mfcc", *mfcc, {B, A, rows});
    eval::require_finite(who, "mfcc", *mfcc);
    audio = *mfcc;
  } else if (mode == model::Mode::zero) {
    throw value_error(std::string(who) + ": mode 'zero' needs mfcc (B, " + std::to_string(A) + ", " +
                      std::to_string(rows) + "): the rhythm branch's input");
  } else {
    audio = Tensor<float>::from_shape({B, A, rows});  // trans mode reads no audio
    audio.fill(0.0f);
  }
  if (z) require_shape(who, "z", *z, {B, Net::latent_dim});
  Tensor<float> previous = Tensor<float>::from_shape({B, P, T});
  for (std::size_t t = 0; t < T; ++t)
    for (std::size_t b = 0; b < B; ++b)
      for (std::size_t p = 0; p < P; ++p) previous.data()[(b * P + p) * T + t] = history.data()[(t * B + b) * P + p];
  Tensor<float> motion;
  typename Net::Workspace ws;
  if (z) {
    m.params->net().predict_with_latent(m.params->weights(), mode, previous, audio, *z, T, motion, ws);
  } else {
    Rng rng(seed);  // trans: z ~ N(0, I) from Rng(seed), as generate draws it; zero: z = 0
    m.params->net().predict(m.params->weights(), mode, previous, audio, T, rng, motion, ws, m.card.latent);
  }
  Tensor<float> out = Tensor<float>::from_shape({T, B, P});
  for (std::size_t b = 0; b < B; ++b)
    for (std::size_t p = 0; p < P; ++p)
      for (std::size_t t = 0; t < T; ++t) out.data()[(t * B + b) * P + p] = motion.data()[(b * P + p) * T + t];
  return out;
}

inline model::Mode parse_mode(const std::string& mode) {
  if (mode == "trans") return model::Mode::trans;
  if (mode == "zero") return model::Mode::zero;
  throw value_error("forward_chunk: unknown mode '" + mode + "' (choose trans or zero)");
}

// ---- metrics --------------------------------------------------------------------------------------------------------

/// The points a metric compares: "arms_hands" (the official LVD's 49), "all" (54) or a sequence of indices.
inline std::vector<std::size_t> points_arg(const py::handle& points, const std::string& who) {
  if (py::isinstance<py::str>(points)) {
    const std::string name = points.cast<std::string>();
    if (name == "arms_hands") return eval::arm_hand_points();
    if (name == "all") return eval::all_points(motion::freemo54().size());
    throw value_error(who + ": unknown points '" + name + "' (choose arms_hands, all or a list of point indices)");
  }
  std::vector<std::size_t> out;
  for (const py::handle& p : points) {
    const auto i = p.cast<std::int64_t>();
    if (i < 0 || static_cast<std::size_t>(i) >= motion::freemo54().size())
      throw value_error(who + ": point " + std::to_string(i) + " is not one of the 54 points (0 to 53)");
    out.push_back(static_cast<std::size_t>(i));
  }
  if (out.empty()) throw value_error(who + ": no points to compare");
  return out;
}

/// A motion as the metrics take it: (samples, frames, 108) or (frames, 108), named for messages.
inline Tensor<double> motion_arg(const py::handle& o, const std::string& who, const std::string& what) {
  Tensor<double> x = to_tensor<double>(o, who + ": " + what);
  if (x.dimension() < 2 || x.dimension() > 3 || x.shape().back() != 108)
    throw shape_error(who + ": " + what + " has shape " + shape_string(x.shape()) +
                      ", expected (samples, frames, 108) or (frames, 108): FreeMo's 54 points, x and y interleaved");
  if (x.size() == 0) throw value_error(who + ": " + what + " holds no frames (shape " + shape_string(x.shape()) + ")");
  return x;
}

/// The points missing throughout any input (NaN in every frame, as generate writes the points a model never saw)
/// set to 0 in all of them, as `freemo metrics` does; every value left must be finite.
inline void clear_missing(const std::string& who, std::initializer_list<std::pair<Tensor<double>*, std::string>> in) {
  std::vector<std::size_t> missing;
  for (const auto& [x, name] : in) {
    const std::vector<std::size_t> m = eval::missing_points(*x);
    if (m.size() == motion::freemo54().size())
      throw value_error(who + ": every point of the " + name + " is missing (NaN in every frame)");
    for (std::size_t p : m)
      if (std::find(missing.begin(), missing.end(), p) == missing.end()) missing.push_back(p);
  }
  for (const auto& [x, name] : in) {
    eval::clear_points(*x, missing);
    eval::require_finite(who, name, *x);
  }
}

inline Tensor<float> windows_of(const Tensor<double>& x) {
  const Tensor<float> f = xt::cast<float>(x);
  return eval::cut_windows(f, 25, 25);
}

// ---- errors ---------------------------------------------------------------------------------------------------------

inline void register_errors(py::module_& m) {
  // The classes live as long as the interpreter (the module holds them; these references are never dropped, so no
  // destructor runs after the interpreter has finalised).
  static PyObject* const shape = py::exception<shape_error>(m, "ShapeError", PyExc_ValueError).release().ptr();
  static PyObject* const format = py::exception<format_error>(m, "FormatError", PyExc_ValueError).release().ptr();
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const shape_error& e) {
      PyErr_SetString(shape, e.what());
    } catch (const format_error& e) {
      PyErr_SetString(format, e.what());
    } catch (const value_error& e) {
      PyErr_SetString(PyExc_ValueError, e.what());
    } catch (const io_error& e) {
      PyErr_SetString(PyExc_OSError, e.what());
    } catch (const error& e) {
      PyErr_SetString(PyExc_RuntimeError, e.what());
    }
  });
}

}  // namespace freemo::python

PYBIND11_MODULE(freemo, m) {
  using namespace freemo;
  using namespace freemo::python;
  m.doc() = "FreeMo co-speech body motion from speech: features, trained models, switch codes and metrics "
            "(docs/python.md)";
  m.attr("__version__") = std::to_string(FREEMO_VERSION_MAJOR) + "." + std::to_string(FREEMO_VERSION_MINOR) + "." +
                          std::to_string(FREEMO_VERSION_PATCH);
  register_errors(m);

  m.def(
      "read_audio",
      [](const py::handle& path, double rate) {
        const fs::path p = path_arg(path, "read_audio: path");
        std::vector<float> samples;
        {
          py::gil_scoped_release nogil;
          audio::ReadOptions ro;
          ro.sample_rate = rate;
          samples = audio::read_audio(p, ro).samples;
        }
        return to_numpy(std::move(samples));
      },
      py::arg("path"), py::arg("rate") = 16000.0,
      "Decodes an audio file (WAV, FLAC, OGG, ...), averages its channels and resamples it to `rate` Hz (0: the "
      "file's own rate): float32 (samples,) in [-1, 1].");

  m.def(
      "features",
      [](const py::handle& audio, std::optional<double> rate, const std::string& preset) {
        const audio::MfccOptions o = mfcc_preset(preset);
        const Speech s = read_speech(audio, rate, o.sample_rate, "features");
        Tensor<float> f;
        {
          py::gil_scoped_release nogil;
          f = mfcc_of(s, o, "features");
        }
        return to_numpy(std::move(f));
      },
      py::arg("audio"), py::arg("rate") = py::none(), py::arg("preset") = "psf_paper",
      "MFCC features (frames, coefficients) float32 of an audio file or of a 1-D array of samples in [-1, 1] at "
      "`rate` Hz (default: the preset's, 16000; other rates are resampled). preset: psf_paper (13 x 100 frames/s, "
      "the paper model's), psf_dev (64 x 25 frames/s) or kaldi (13 x 100 frames/s).");

  m.def(
      "switch_codes",
      [](const py::handle& audio, const py::handle& detector, const py::handle& textgrid, std::optional<double> rate,
         std::uint64_t seed) {
        const SwitchChoice c = switch_choice(detector, textgrid, "switch_codes", "detector");
        const Speech s = read_speech(audio, rate, 16000, "switch_codes");
        std::vector<int> codes;
        double grid_span = -1;
        {
          py::gil_scoped_release nogil;
          if (c.textgrid) grid_span = text::read_textgrid(*c.textgrid).xmax;
          codes = switch_codes_of(c, s, model::chunks_for_duration(s.duration()), seed, "switch_codes");
        }
        if (grid_span >= 0 && std::abs(grid_span - s.duration()) > 0.5) {
          const std::string w = "the TextGrid '" + c.textgrid->string() + "' spans " + std::to_string(grid_span) +
                                " s, the audio " + std::to_string(s.duration()) + " s";
          if (PyErr_WarnEx(PyExc_UserWarning, w.c_str(), 1) != 0) throw py::error_already_set();
        }
        return codes_array(codes);
      },
      py::arg("audio"), py::arg("detector") = py::none(), py::arg("textgrid") = py::none(),
      py::arg("rate") = py::none(), py::arg("seed") = 0,
      "The switch codes of a speech recording, int32 (chunks,), one per started second: detector 'keyword' (the "
      "official word rule on `textgrid`'s words; the default with a textgrid), 'prosody' (onset density; the default "
      "without), 'prosody:R', 'manual:0101...' or 'bernoulli:P' (drawn from `seed`).");

  py::class_<Model, std::shared_ptr<Model>> model_class(m, "Model",
      "A trained FreeMo (a `freemo train` file) with its card: const, usable from several threads at once.");
  model_class
      .def_property_readonly("path", [](const Model& x) { return x.path; })
      .def_property_readonly("preset", [](const Model& x) { return x.card().preset; })
      .def_property_readonly("features", [](const Model& x) { return x.card().features; },
                             "the MFCC preset the model was trained on (freemo.features' preset)")
      .def_property_readonly("fps", [](const Model& x) { return x.card().fps; })
      .def_property_readonly("frames_per_chunk", [](const Model& x) { return x.card().frames_per_chunk; })
      .def_property_readonly("latent", [](const Model& x) { return x.card().latent; },
                             "False for a model trained without its VAE (z = 0 always)")
      .def_property_readonly("absent_points", [](const Model& x) { return x.card().absent_points; })
      .def_property_readonly("pose_dim", [](const Model&) { return model::SmallFreeMo<float>::pose_dim; })
      .def_property_readonly("audio_dim", [](const Model&) { return model::SmallFreeMo<float>::audio_dim; })
      .def_property_readonly("latent_dim",
                             [](const Model& x) { return x.visit([](const auto& l) { return latent_dim_of(l); }); })
      .def_property_readonly("audio_rows", [](const Model& x) { return chunk_audio_rows(x.card()); },
                             "MFCC rows of one chunk (forward_chunk's mfcc is (B, audio_dim, audio_rows))")
      .def_property_readonly("parameter_count",
                             [](const Model& x) {
                               return x.visit([](const auto& l) {
                                 return std::remove_cvref_t<decltype(*l.params)>::parameter_count;
                               });
                             })
      .def_property_readonly("metadata", [](const Model& x) { return x.card().metadata; })
      .def_property_readonly("mean_pose", [](const Model& x) { return to_numpy(Tensor<float>(x.card().mean_pose)); },
                             "(D,) the training data's mean frame, localised units (generate's default initial pose)")
      .def_property_readonly("norm_mean", [](const Model& x) { return to_numpy(Tensor<float>(x.card().stats.mean)); })
      .def_property_readonly("norm_std", [](const Model& x) { return to_numpy(Tensor<float>(x.card().stats.stddev)); })
      .def(
          "normalize",
          [](const Model& x, const py::handle& motion) {
            Tensor<float> t = to_tensor<float>(motion, "normalize: motion");
            require_last_dim("normalize", "motion", t, x.card().stats.dims());
            x.card().stats.normalize_in_place(t);
            return to_numpy(std::move(t));
          },
          py::arg("motion"), "(..., D) localised units -> normalised (the model's units): (x - mean) / std")
      .def(
          "denormalize",
          [](const Model& x, const py::handle& motion) {
            Tensor<float> t = to_tensor<float>(motion, "denormalize: motion");
            require_last_dim("denormalize", "motion", t, x.card().stats.dims());
            x.card().stats.denormalize_in_place(t);
            return to_numpy(std::move(t));
          },
          py::arg("motion"), "(..., D) normalised -> localised units: x * std + mean")
      .def(
          "generate",
          [](const Model& x, const py::handle& audio, const py::handle& sw, std::size_t samples, std::uint64_t seed,
             const py::handle& initial, const py::handle& textgrid, std::optional<double> rate,
             const std::string& precision, bool smooth_seams) {
            GenerateSettings s;
            s.sw = switch_choice(sw, textgrid, "generate", "switch");
            s.samples = samples;
            s.seed = seed;
            if (!initial.is_none()) s.initial = to_tensor<float>(initial, "generate: initial");
            s.precision = nn::parse_precision(precision);
            s.smooth_seams = smooth_seams;
            const Speech speech = read_speech(audio, rate, x.card().feature_options().sample_rate, "generate");
            Tensor<float> motion;
            {
              py::gil_scoped_release nogil;
              motion = x.visit([&](const auto& l) { return generate_with(l, speech, s); });
            }
            return to_numpy(std::move(motion));
          },
          py::arg("audio"), py::arg("switch") = py::none(), py::arg("samples") = 64, py::arg("seed") = 0,
          py::arg("initial") = py::none(), py::arg("textgrid") = py::none(), py::arg("rate") = py::none(),
          py::arg("precision") = "fp32", py::arg("smooth_seams") = false,
          "Body motion for speech (a file, or a 1-D array at `rate` Hz), as `freemo generate`: float32 (samples, "
          "frames, 108) in localised units, frames = 25 x ceil(seconds). switch: the codes (one per chunk) or a "
          "detector ('keyword' with textgrid, 'prosody', 'prosody:R', 'manual:0101...', 'bernoulli:P'); initial: "
          "(25, 108), (1|samples, 25, 108) or (F >= 25, 108) localised units (default: the mean pose).")
      .def(
          "forward_chunk",
          [](const Model& x, const py::handle& history, const py::handle& mfcc, const py::handle& z,
             const std::string& mode, std::uint64_t seed) {
            const model::Mode md = parse_mode(mode);
            const Tensor<float> h = to_tensor<float>(history, "forward_chunk: history");
            std::optional<Tensor<float>> a, zz;
            if (!mfcc.is_none()) a = to_tensor<float>(mfcc, "forward_chunk: mfcc");
            if (!z.is_none()) zz = to_tensor<float>(z, "forward_chunk: z");
            Tensor<float> out;
            {
              py::gil_scoped_release nogil;
              out = x.visit([&](const auto& l) { return forward_chunk_with(l, h, a, zz, md, seed); });
            }
            return to_numpy(std::move(out));
          },
          py::arg("history"), py::arg("mfcc") = py::none(), py::arg("z") = py::none(), py::arg("mode") = "trans",
          py::arg("seed") = 0,
          "The official module's forward on one chunk, normalised units: history (25, B, 108) time-major, mfcc "
          "(B, 13, 100) (needed in mode 'zero'), z (B, latent_dim) (default: trans N(0, I) from `seed`, zero 0); "
          "returns (25, B, 108). mode 'trans' (c = 1) or 'zero' (c = 0: the rhythm branch's G_r(mfcc) added).")
      .def("__repr__", [](const Model& x) {
        return "<freemo.Model preset=" + x.card().preset + " path='" + x.path + "'>";
      });

  m.def(
      "load_model",
      [](const py::handle& path) {
        const fs::path p = path.is_none() ? cli::bundled_model() : path_arg(path, "load_model: path");
        py::gil_scoped_release nogil;
        return load_model(p);
      },
      py::arg("path") = py::none(),
      "Loads a trained model (a `freemo train` file); None: the bundled model ($FREEMO_MODEL when set).");

  m.def(
      "import_torch",
      [](const py::handle& checkpoint, const py::handle& out, const py::handle& norm_stats,
         std::optional<std::string> preset) {
        model::TorchImportOptions o;
        if (!norm_stats.is_none()) o.norm_stats = path_arg(norm_stats, "import_torch: norm_stats");
        o.preset = preset.value_or("");
        const fs::path in = path_arg(checkpoint, "import_torch: checkpoint"), to = path_arg(out, "import_torch: out");
        model::TorchImportReport r;
        {
          py::gil_scoped_release nogil;
          r = model::import_torch(in, to, o);
        }
        py::dict d;
        d["preset"] = r.preset;
        d["format"] = r.format;
        d["state_dict_key"] = r.state_dict_key;
        d["tensors"] = r.tensors;
        d["parameters"] = r.parameters;
        d["epoch"] = r.epoch ? py::object(py::int_(*r.epoch)) : py::object(py::none());
        d["global_steps"] = r.global_steps ? py::object(py::int_(*r.global_steps)) : py::object(py::none());
        d["norm_stats"] = r.norm_stats;
        return d;
      },
      py::arg("checkpoint"), py::arg("out"), py::arg("norm_stats") = py::none(), py::arg("preset") = py::none(),
      "Converts an official PyTorch FreeMo checkpoint (torch.save, ZIP or legacy format; the state dict under "
      "'generator' or bare) into a trained-model file `out` for load_model, as `freemo import-torch`: with the "
      "official norm_stats.npy (else identity statistics), at `preset` ('small' or 'paper'; default: the first whose "
      "shapes all match). Returns what it found.");
  m.def(
      "export_torch",
      [](const py::handle& model_path, const py::handle& out, const py::handle& norm_stats) {
        model::TorchExportOptions o;
        if (!norm_stats.is_none()) o.norm_stats = path_arg(norm_stats, "export_torch: norm_stats");
        const fs::path in = py::isinstance<Model>(model_path) ? fs::path(model_path.cast<const Model&>().path)
                                                              : path_arg(model_path, "export_torch: model");
        const fs::path to = path_arg(out, "export_torch: out");
        model::TorchExportReport r;
        {
          py::gil_scoped_release nogil;
          r = model::export_torch(in, to, o);
        }
        py::dict d;
        d["preset"] = r.preset;
        d["tensors"] = r.tensors;
        d["parameters"] = r.parameters;
        return d;
      },
      py::arg("model"), py::arg("out"), py::arg("norm_stats") = py::none(),
      "Converts a trained-model file (or a loaded Model's file) into an official PyTorch checkpoint `out` "
      "({'generator': state_dict, 'epoch', 'global_steps'}, ZIP format) that the official module loads with "
      "load_state_dict(strict=True), as `freemo export-torch`; with `norm_stats`, also writes the official "
      "norm_stats.npy there.");

  py::module_ metrics = m.def_submodule("metrics", "Evaluation metrics of generated motion (docs/evaluation.md)");
  metrics.def(
      "lvd",
      [](const py::handle& pred, const py::handle& gt, const py::handle& points, std::size_t begin,
         std::size_t end_trim, bool signed_velocity) {
        const char* who = "metrics.lvd";
        Tensor<double> p = motion_arg(pred, who, "prediction"), g = motion_arg(gt, who, "ground truth");
        if (g.dimension() != 2)
          throw shape_error(std::string(who) + ": the ground truth has shape " + shape_string(g.shape()) +
                            ", expected (frames, 108)");
        const std::vector<std::size_t> pts = points_arg(points, who);
        py::gil_scoped_release nogil;
        clear_missing(who, {{&p, "prediction"}, {&g, "ground truth"}});
        return eval::lvd(eval::select_points(p, pts), eval::select_points(g, pts),
                         {.begin = begin, .end_trim = end_trim, .signed_velocity = signed_velocity});
      },
      py::arg("pred"), py::arg("gt"), py::arg("points") = "arms_hands", py::arg("begin") = 25,
      py::arg("end_trim") = 10, py::arg("signed_velocity") = false,
      "LVD of pred (samples, frames, 108) or (frames, 108) against gt (frames, 108), frames [begin, L - end_trim), "
      "on the official 49 arm-and-hand points by default.");
  metrics.def(
      "diversity",
      [](const py::handle& samples, const py::handle& points) {
        const char* who = "metrics.diversity";
        Tensor<double> s = motion_arg(samples, who, "samples");
        const std::vector<std::size_t> pts = points_arg(points, who);
        py::gil_scoped_release nogil;
        clear_missing(who, {{&s, "samples"}});
        return eval::diversity(eval::select_points(eval::as_samples(who, "samples", s), pts));
      },
      py::arg("samples"), py::arg("points") = "arms_hands",
      "FreeMo's diversity: the mean L1 distance between every two samples of (samples, frames, 108), samples >= 2.");
  metrics.def(
      "l1div",
      [](const py::handle& motion, const py::handle& points) {
        const char* who = "metrics.l1div";
        Tensor<double> s = motion_arg(motion, who, "motion");
        const std::vector<std::size_t> pts = points_arg(points, who);
        py::gil_scoped_release nogil;
        clear_missing(who, {{&s, "motion"}});
        return eval::l1div(eval::select_points(s, pts));
      },
      py::arg("motion"), py::arg("points") = "arms_hands",
      "BEAT's L1div: the mean absolute deviation of each sample from its mean pose.");
  metrics.def(
      "fgd",
      [](const py::handle& generated, const py::handle& real, const py::handle& encoder, std::uint64_t seed) {
        const char* who = "metrics.fgd";
        Tensor<double> g = motion_arg(generated, who, "generated motion"), r = motion_arg(real, who, "real motion");
        const std::optional<fs::path> enc =
            encoder.is_none() ? std::nullopt : std::optional<fs::path>(path_arg(encoder, "metrics.fgd: encoder"));
        py::gil_scoped_release nogil;
        clear_missing(who, {{&g, "generated motion"}, {&r, "real motion"}});
        const Tensor<float> gw = windows_of(g), rw = windows_of(r);
        eval::FgdTrainOptions o;
        o.seed = seed;
        const eval::FgdAutoencoder<> ae =
            enc ? eval::FgdAutoencoder<>::load(*enc) : eval::FgdAutoencoder<>::train(rw, o);
        return ae.fgd(rw, gw);
      },
      py::arg("generated"), py::arg("real"), py::arg("encoder") = py::none(), py::arg("seed") = 1,
      "FGD between the 25-frame windows of generated and real motion ((samples, frames, 108) or (frames, 108)), in "
      "the features of an FGD autoencoder: `encoder` (a saved one's path) or, by default, one trained on the real "
      "windows by the fixed protocol freemo-fgd-v1 from `seed`.");
  metrics.def(
      "train_fgd_encoder",
      [](const py::handle& real, const py::handle& out, std::uint64_t seed) {
        const char* who = "metrics.train_fgd_encoder";
        Tensor<double> r = motion_arg(real, who, "real motion");
        const fs::path path = path_arg(out, "metrics.train_fgd_encoder: out");
        double loss = 0;
        std::size_t windows = 0;
        eval::FgdTrainOptions o;
        o.seed = seed;
        {
          py::gil_scoped_release nogil;
          clear_missing(who, {{&r, "real motion"}});
          const Tensor<float> rw = windows_of(r);
          windows = rw.shape()[0];
          const eval::FgdAutoencoder<> ae = eval::FgdAutoencoder<>::train(rw, o);
          ae.save(path);
          loss = ae.final_loss();
        }
        py::dict d;
        d["protocol"] = eval::fgd_protocol_name;
        d["windows"] = windows;
        d["seed"] = seed;
        d["steps"] = o.steps;
        d["final_loss"] = loss;
        d["path"] = path.string();
        return d;
      },
      py::arg("real"), py::arg("out"), py::arg("seed") = 1,
      "Trains the FGD autoencoder on the real motion's 25-frame windows (freemo-fgd-v1) and saves it to `out` (for "
      "fgd's encoder); returns what `freemo metrics` reports of it.");
}
