// Reading speech audio: decode any file libsndfile reads (WAV int16/int24/int32/float/double, FLAC, OGG Vorbis, ...),
// downmix to mono (mean of the channels) and resample to the configured rate (16 kHz by default) with libsoxr
// SOXR_HQ (resample.hpp). probe_audio() reads the header only, for `freemo features --info`.
//
// Sample scale of every path:
//   - libsndfile's float reads of integer files are normalised: int16 / 32768, int24 / 2^23, int32 / 2^31, so they
//     lie in [-1, 1); float and double files give their stored values (nominally [-1, 1], may exceed it).
//   - Audio::samples hold those values (after the channel mean and the resampling): float in [-1, 1].
//   - Audio::int16_scale() is the same signal times 32768 (exact for int16 files: the int16 values themselves),
//     the scale python_speech_features' caller and Kaldi use. The MFCC presets take the [-1, 1] samples and scale
//     them themselves (mfcc_options.hpp).
//
// read_audio_memory decodes the bytes of a file held in memory (libsndfile's SF_VIRTUAL_IO callbacks) with the same checks.
//
// Errors (never a crash): a missing path or a directory -> io_error; an empty (0-byte) file, a file libsndfile does
// not recognise, a file with no audio frames, or a truncated file (fewer frames decodable than the header declares,
// or a decoder error part-way) -> format_error; every message names the file.
#pragma once

#include <sndfile.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

#include "freemo/audio/resample.hpp"
#include "freemo/core/error.hpp"

namespace freemo::audio {

/// What a file holds, as stored (before downmixing and resampling).
struct AudioInfo {
  std::string path;
  int sample_rate = 0;        ///< Hz
  int channels = 0;
  std::int64_t frames = 0;    ///< samples per channel (probe_audio: as the header says, -1 when it does not say)
  double duration = 0;        ///< seconds, frames / sample_rate (-1 when frames is unknown)
  std::string container;      ///< short name: "WAV", "FLAC", "OGG", ... (libsndfile major format)
  std::string sample_format;  ///< short name: "PCM_16", "PCM_24", "PCM_32", "FLOAT", "DOUBLE", "VORBIS", ...
  std::string container_description;      ///< libsndfile's name, e.g. "WAV (Microsoft)"
  std::string sample_format_description;  ///< libsndfile's name, e.g. "Signed 16 bit PCM"
};

/// A decoded mono signal.
struct Audio {
  std::vector<float> samples;  ///< mono, [-1, 1] scale (see the top of this file)
  double sample_rate = 0;      ///< Hz, of `samples`
  AudioInfo source;            ///< the file as stored

  double duration() const { return sample_rate > 0 ? static_cast<double>(samples.size()) / sample_rate : 0.0; }
  /// samples * 32768 (int16 scale; exact).
  std::vector<float> int16_scale() const {
    std::vector<float> v(samples.size());
    for (std::size_t i = 0; i < v.size(); ++i) v[i] = samples[i] * 32768.0f;
    return v;
  }
};

struct ReadOptions {
  double sample_rate = 16000;  ///< resample to this rate; 0 keeps the file's rate
  ResampleQuality quality = ResampleQuality::high;
  /// The most frames a file may hold (2^28: 4.6 hours at 16 kHz, 1 GiB of float samples); a longer file is refused
  /// before it is decoded past the limit.
  std::size_t max_frames = std::size_t{1} << 28;
};

namespace detail {

inline std::string major_name(int major) {
  switch (major) {
    case SF_FORMAT_WAV: return "WAV";
    case SF_FORMAT_WAVEX: return "WAVEX";
    case SF_FORMAT_RF64: return "RF64";
    case SF_FORMAT_AIFF: return "AIFF";
    case SF_FORMAT_AU: return "AU";
    case SF_FORMAT_FLAC: return "FLAC";
    case SF_FORMAT_OGG: return "OGG";
    case SF_FORMAT_CAF: return "CAF";
    case SF_FORMAT_W64: return "W64";
    case SF_FORMAT_RAW: return "RAW";
    default: return "OTHER";
  }
}

inline std::string subtype_name(int sub) {
  switch (sub) {
    case SF_FORMAT_PCM_S8: return "PCM_S8";
    case SF_FORMAT_PCM_U8: return "PCM_U8";
    case SF_FORMAT_PCM_16: return "PCM_16";
    case SF_FORMAT_PCM_24: return "PCM_24";
    case SF_FORMAT_PCM_32: return "PCM_32";
    case SF_FORMAT_FLOAT: return "FLOAT";
    case SF_FORMAT_DOUBLE: return "DOUBLE";
    case SF_FORMAT_ULAW: return "ULAW";
    case SF_FORMAT_ALAW: return "ALAW";
    case SF_FORMAT_VORBIS: return "VORBIS";
    case SF_FORMAT_OPUS: return "OPUS";
    default: return "OTHER";
  }
}

inline std::string format_description(int format) {
  SF_FORMAT_INFO fi{};
  fi.format = format;
  if (sf_command(nullptr, SFC_GET_FORMAT_INFO, &fi, sizeof(fi)) != 0 || !fi.name) return "";
  return fi.name;
}

struct SndfileCloser {
  void operator()(SNDFILE* f) const {
    if (f) sf_close(f);
  }
};
using SndfilePtr = std::unique_ptr<SNDFILE, SndfileCloser>;

/// The sample rate the "fmt " chunk of a RIFF WAVE header declares, when `head` (the file's first bytes) holds one.
inline std::optional<std::uint32_t> wav_sample_rate(std::string_view head) {
  const auto u32 = [&](std::size_t at) {
    std::uint32_t v = 0;
    for (int k = 3; k >= 0; --k) v = (v << 8) | static_cast<unsigned char>(head[at + static_cast<std::size_t>(k)]);
    return v;
  };
  if (head.size() < 12 || (head.substr(0, 4) != "RIFF" && head.substr(0, 4) != "RF64") || head.substr(8, 4) != "WAVE")
    return std::nullopt;
  for (std::size_t at = 12; at + 8 <= head.size();) {
    const std::uint32_t size = u32(at + 4);
    if (head.substr(at, 4) == "fmt ") {
      if (size < 16 || at + 16 > head.size()) return std::nullopt;
      return u32(at + 12);
    }
    if (size > head.size()) return std::nullopt;
    at += 8 + size + (size & 1);
  }
  return std::nullopt;
}

/// The first bytes of the file at `path` (fewer when it is shorter or unreadable), for messages about its header.
inline std::string file_head(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::string head(4096, '\0');
  in.read(head.data(), static_cast<std::streamsize>(head.size()));
  head.resize(static_cast<std::size_t>(std::max<std::streamsize>(in.gcount(), 0)));
  return head;
}

/// The checks every opened sound gets: `f` is what sf_open or sf_open_virtual returned for `name`; `head`, the
/// file's first bytes, explains a refusal more plainly than libsndfile does (it may be empty when `f` is not null).
inline SndfilePtr checked_sound(SNDFILE* f, const SF_INFO& info, const std::string& name, std::string_view head) {
  if (!f) {
    const int err = sf_error(nullptr);
    const std::string why = sf_strerror(nullptr);
    if (err == SF_ERR_SYSTEM) throw io_error("cannot read audio file '" + name + "': " + why);
    if (wav_sample_rate(head) == 0u)
      throw format_error("audio file '" + name + "' declares a sample rate of 0 Hz in its header (a damaged file)");
    // libsndfile's words when a header declares a sample rate below 1 Hz (or another impossible format).
    if (why.starts_with("Internal error : SF_INFO struct incomplete"))
      throw format_error("audio file '" + name + "' cannot be decoded: its header declares an impossible format "
                         "(such as a sample rate of 0 Hz)");
    throw format_error("audio file '" + name + "' cannot be decoded: " + why);
  }
  SndfilePtr p(f);
  if (info.channels < 1) throw format_error("audio file '" + name + "' declares no channels");
  if (info.samplerate < 1) throw format_error("audio file '" + name + "' declares sample rate " +
                                              std::to_string(info.samplerate));
  return p;
}

/// Opens `path` for reading with clear errors for every way it can fail.
inline SndfilePtr open_sound(const std::filesystem::path& path, SF_INFO& info) {
  const std::string name = path.string();
  std::error_code ec;
  const auto st = std::filesystem::status(path, ec);
  if (ec || !std::filesystem::exists(st)) {
    const std::string why = ec && ec != std::errc::no_such_file_or_directory ? ec.message() : "no such file";
    throw io_error("cannot read audio file '" + name + "': " + why);
  }
  if (std::filesystem::is_directory(st)) throw io_error("cannot read audio file '" + name + "': it is a directory");
  if (!std::filesystem::is_regular_file(st))
    throw io_error("cannot read audio file '" + name + "': it is not a regular file (a device, pipe or socket)");
  const auto size = std::filesystem::file_size(path, ec);
  if (!ec && size == 0) throw format_error("audio file '" + name + "' is empty (0 bytes)");
  info = SF_INFO{};
  errno = 0;
  SNDFILE* f = sf_open(name.c_str(), SFM_READ, &info);
  return checked_sound(f, info, name, f ? std::string() : file_head(path));
}

/// The bytes of an audio file held in memory, read through libsndfile's SF_VIRTUAL_IO callbacks (sf_open_virtual).
struct MemoryStream {
  std::string_view bytes;
  sf_count_t pos = 0;

  static MemoryStream& of(void* user) { return *static_cast<MemoryStream*>(user); }
  static sf_count_t length(void* user) { return static_cast<sf_count_t>(of(user).bytes.size()); }
  static sf_count_t seek(sf_count_t offset, int whence, void* user) {
    MemoryStream& m = of(user);
    const sf_count_t size = length(user);
    const sf_count_t base = whence == SEEK_CUR ? m.pos : whence == SEEK_END ? size : 0;
    // Out of [0, size] is an error for libsndfile (-1), as fseek past a read-only file's end reads nothing.
    if ((offset > 0 && base > size - offset) || base + offset < 0) return -1;
    m.pos = base + offset;
    return m.pos;
  }
  static sf_count_t read(void* out, sf_count_t count, void* user) {
    MemoryStream& m = of(user);
    const sf_count_t left = length(user) - m.pos;
    const sf_count_t n = count < 0 ? 0 : count < left ? count : left;
    if (n > 0) std::memcpy(out, m.bytes.data() + m.pos, static_cast<std::size_t>(n));
    m.pos += n;
    return n;
  }
  static sf_count_t write(const void*, sf_count_t, void*) { return 0; }  // opened for reading only
  static sf_count_t tell(void* user) { return of(user).pos; }
};

/// Opens the in-memory file `stream` (named `name` in errors) with the checks of open_sound.
inline SndfilePtr open_sound_memory(MemoryStream& stream, const std::string& name, SF_INFO& info) {
  if (stream.bytes.empty()) throw format_error("audio file '" + name + "' is empty (0 bytes)");
  SF_VIRTUAL_IO io{&MemoryStream::length, &MemoryStream::seek, &MemoryStream::read, &MemoryStream::write,
                   &MemoryStream::tell};
  info = SF_INFO{};
  return checked_sound(sf_open_virtual(&io, SFM_READ, &info, &stream), info, name, stream.bytes);
}

inline AudioInfo make_info(const std::string& name, const SF_INFO& sf) {
  AudioInfo a;
  a.path = name;
  a.sample_rate = sf.samplerate;
  a.channels = sf.channels;
  a.frames = sf.frames == SF_COUNT_MAX ? -1 : static_cast<std::int64_t>(sf.frames);
  a.duration = a.frames < 0 ? -1.0 : static_cast<double>(sf.frames) / static_cast<double>(sf.samplerate);
  a.container = major_name(sf.format & SF_FORMAT_TYPEMASK);
  a.sample_format = subtype_name(sf.format & SF_FORMAT_SUBMASK);
  a.container_description = format_description(sf.format & SF_FORMAT_TYPEMASK);
  a.sample_format_description = format_description(sf.format & SF_FORMAT_SUBMASK);
  return a;
}

/// libsndfile's log for this file says the WAV-family data chunk declares more bytes than the file holds ("data :
/// 88450 (should be 19956)"). The sizes 0 and 0xFFFFFFFF are placeholders that streaming writers leave, not
/// truncation.
inline bool log_reports_truncation(SNDFILE* f) {
  char log[8192] = {0};
  sf_command(f, SFC_GET_LOG_INFO, log, sizeof(log) - 1);
  const std::string s(log);
  for (std::size_t at = s.find("data : "); at != std::string::npos; at = s.find("data : ", at + 1)) {
    unsigned long long declared = 0, actual = 0;
    if (std::sscanf(s.c_str() + at, "data : %llu (should be %llu)", &declared, &actual) == 2 && declared > actual &&
        declared != 0xFFFFFFFFull && declared != 0)
      return true;
  }
  return false;
}

}  // namespace detail

/// The header of an audio file: rate, channels, frames, duration, container and sample format.
inline AudioInfo probe_audio(const std::filesystem::path& path) {
  SF_INFO sf;
  auto f = detail::open_sound(path, sf);
  return detail::make_info(path.string(), sf);
}

namespace detail {

inline void check_read_options(const ReadOptions& options) {
  if (!(options.sample_rate == 0 || (std::isfinite(options.sample_rate) && options.sample_rate > 0)))
    throw value_error("freemo::audio::read_audio: target sample rate must be > 0 (or 0 to keep the file's rate)");
}

/// Decodes an opened sound `f` named `name` (see read_audio).
inline Audio decode_sound(SNDFILE* f, const SF_INFO& sf, const std::string& name, const ReadOptions& options) {
  Audio out;
  out.source = make_info(name, sf);
  if (log_reports_truncation(f))
    throw format_error("audio file '" + name + "' is truncated: its header declares more data than the file holds");
  const bool length_known = sf.frames != SF_COUNT_MAX;
  if (sf.frames <= 0) throw format_error("audio file '" + name + "' holds no audio frames");

  const auto channels = static_cast<std::size_t>(sf.channels);
  const std::size_t declared = length_known ? static_cast<std::size_t>(sf.frames) : 0;
  const auto too_long = [&](std::size_t frames) {
    return format_error("audio file '" + name + "' holds " + (length_known ? "" : "over ") + std::to_string(frames) +
                        " frames, over the limit of " + std::to_string(options.max_frames) +
                        " (ReadOptions::max_frames)");
  };
  if (length_known && declared > options.max_frames) throw too_long(declared);
  // The header's frame count is a claim, not a size to allocate up front: a 100-byte file may declare 2^28 frames.
  // Memory follows what is decoded (a reserve of at most 2^22 frames, then the vector's own growth), and each read
  // takes at most 8192 samples, however many channels the header declares.
  std::vector<float> mono;
  if (length_known) mono.reserve(std::min(declared, std::size_t{1} << 22));
  const std::size_t block = std::max<std::size_t>(1, 8192 / channels);
  std::vector<float> buf(block * channels);
  std::size_t total = 0;
  for (;;) {
    const sf_count_t got = sf_readf_float(f, buf.data(), static_cast<sf_count_t>(block));
    if (got <= 0) break;
    const auto g = static_cast<std::size_t>(got);
    if (channels == 1) {
      mono.insert(mono.end(), buf.begin(), buf.begin() + static_cast<std::ptrdiff_t>(g));
    } else {
      for (std::size_t i = 0; i < g; ++i) {
        double s = 0;
        for (std::size_t c = 0; c < channels; ++c) s += buf[i * channels + c];
        mono.push_back(static_cast<float>(s / static_cast<double>(channels)));
      }
    }
    total += g;
    if (length_known && total > declared) break;
    if (total > options.max_frames) throw too_long(total);
  }
  const int err = sf_error(f);
  if (err != SF_ERR_NO_ERROR)
    throw format_error("audio file '" + name + "' cannot be decoded after " + std::to_string(total) +
                       " frames: " + sf_strerror(f));
  if (!length_known && (sf.format & SF_FORMAT_TYPEMASK) == SF_FORMAT_OGG)
    // A complete Ogg stream ends with a page that gives its length; libsndfile finds none when the file is cut.
    throw format_error("audio file '" + name + "' is truncated: the Ogg stream has no final page (decoded " +
                       std::to_string(total) + " frames before the end of the file)");
  if (length_known && total != declared)
    throw format_error("audio file '" + name + "' is truncated: the header declares " + std::to_string(declared) +
                       " frames, " + std::to_string(total) + " could be decoded");
  if (total == 0) throw format_error("audio file '" + name + "' holds no audio frames");
  for (std::size_t i = 0; i < mono.size(); ++i) {  // a float WAV may hold NaN or infinity: all features would be NaN
    if (std::isfinite(mono[i])) continue;
    const double at = static_cast<double>(i) / static_cast<double>(sf.samplerate);
    throw format_error("audio file '" + name + "' holds a non-finite sample (" + std::to_string(mono[i]) +
                       ") at frame " + std::to_string(i) + " (" + std::to_string(at) + " s)");
  }
  out.source.frames = static_cast<std::int64_t>(total);
  out.source.duration = static_cast<double>(total) / static_cast<double>(sf.samplerate);

  out.sample_rate = static_cast<double>(sf.samplerate);
  if (options.sample_rate > 0 && options.sample_rate != out.sample_rate) {
    out.samples = resample(mono, out.sample_rate, options.sample_rate, options.quality);
    // A few frames at an absurd rate (a damaged header: 2^31 - 1 Hz) are microseconds of sound: no sample is left.
    if (out.samples.empty()) {
      std::ostringstream why;
      why << "audio file '" << name << "' holds " << total << " frames at " << sf.samplerate << " Hz ("
          << out.source.duration << " s): not one sample at " << options.sample_rate << " Hz";
      throw format_error(why.str());
    }
    out.sample_rate = options.sample_rate;
  } else {
    out.samples = std::move(mono);
  }
  return out;
}

}  // namespace detail

/// Decodes the whole file, averages its channels and resamples to options.sample_rate (see the top of this file).
inline Audio read_audio(const std::filesystem::path& path, const ReadOptions& options = {}) {
  detail::check_read_options(options);
  SF_INFO sf;
  auto f = detail::open_sound(path, sf);
  return detail::decode_sound(f.get(), sf, path.string(), options);
}

/// read_audio for the bytes of an audio file held in memory (any format libsndfile reads from a file, through its
/// SF_VIRTUAL_IO callbacks), with the same checks and errors; `source` names the bytes in messages and in
/// Audio::source.path.
inline Audio read_audio_memory(std::string_view bytes, const std::string& source = "<memory>",
                               const ReadOptions& options = {}) {
  detail::check_read_options(options);
  detail::MemoryStream stream{bytes};
  SF_INFO sf;
  auto f = detail::open_sound_memory(stream, source, sf);
  return detail::decode_sound(f.get(), sf, source, options);
}

}  // namespace freemo::audio
