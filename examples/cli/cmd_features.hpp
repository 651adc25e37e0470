// `freemo features IN [--preset psf_paper|psf_dev|kaldi] -o OUT.npy`: MFCC features of an audio file as a float32
// .npy array of shape (frames, coefficients), written atomically (io::save_npy). The file is decoded, averaged to
// mono and resampled to 16 kHz (audio::read_audio); the preset is one of audio::MfccOptions' (mfcc_options.hpp):
// psf_paper (the FreeMo paper model's python_speech_features defaults, 13 x 100 frames/s), psf_dev (the official
// dev model's, 64 x 25 frames/s) or kaldi (torchaudio.compliance.kaldi.mfcc, 13 x 100 frames/s).
//
// `freemo features --info IN`: the file's sample rate, channels, duration and sample format, from its header.
//
// Every bad input (missing, unreadable or undecodable file, unknown preset, no -o, audio shorter than one frame) is
// an exception, which main() prints as one line "freemo: <reason>" with exit status 1.
#pragma once

#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>
#include <span>
#include <string>

#include "cli/command.hpp"
#include "freemo/audio/audio_file.hpp"
#include "freemo/audio/mfcc.hpp"
#include "freemo/audio/mfcc_options.hpp"
#include "freemo/core/error.hpp"
#include "freemo/io/npy.hpp"

namespace freemo::cli {

namespace detail {

/// The named MFCC preset; value_error naming the choices otherwise.
inline audio::MfccOptions mfcc_preset(const std::string& name) {
  if (name == "psf_paper") return audio::MfccOptions::psf_paper();
  if (name == "psf_dev") return audio::MfccOptions::psf_dev();
  if (name == "kaldi") return audio::MfccOptions::kaldi();
  throw value_error("features: unknown preset '" + name + "' (choose psf_paper, psf_dev or kaldi)");
}

inline std::string fixed(double v, int digits) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", digits, v);
  return buf;
}

}  // namespace detail

inline Command add_features(CLI::App& app) {
  struct Settings {
    std::string input, output, preset = "psf_paper";
    bool info = false;
  };
  auto s = std::make_shared<Settings>();
  CLI::App* cmd = app.add_subcommand("features", "Compute MFCC features of an audio file (.npy), or show its format");
  cmd->add_option("input", s->input, "Audio file (WAV, FLAC, OGG, ... any rate and channel count)")->required();
  cmd->add_option("-o,--output", s->output, "Output .npy file: float32, frames x coefficients");
  cmd->add_option("--preset", s->preset, "MFCC configuration: psf_paper (default), psf_dev or kaldi");
  cmd->add_flag("--info", s->info, "Print the file's sample rate, channels, duration and sample format, then stop");
  return {cmd, [s] {
            if (s->info) {
              const audio::AudioInfo a = audio::probe_audio(s->input);
              std::cout << "file: " << a.path << "\n"
                        << "sample rate: " << a.sample_rate << " Hz\n"
                        << "channels: " << a.channels << "\n"
                        << "duration: " << detail::fixed(a.duration, 3) << " s (" << a.frames
                        << " samples per channel)\n"
                        << "container: " << a.container << "\n"
                        << "sample format: " << a.sample_format << "\n";
              return 0;
            }
            const audio::MfccOptions options = detail::mfcc_preset(s->preset);  // before any work
            if (s->output.empty()) throw value_error("features: no output file (give -o OUT.npy, or --info)");
            std::error_code same_ec;
            if (std::filesystem::equivalent(s->input, s->output, same_ec))
              throw value_error("features: -o '" + s->output + "' is the input file itself; write elsewhere");
            if (std::filesystem::path(s->output).extension() != ".npy")
              throw value_error("features: -o must end in .npy, got '" + s->output + "'");
            audio::ReadOptions read;
            read.sample_rate = options.sample_rate;
            const audio::Audio sound = audio::read_audio(s->input, read);
            const audio::Mfcc<float, double> mfcc(options);
            if (mfcc.num_frames(sound.samples.size()) == 0)
              throw value_error("features: '" + s->input + "' is " + detail::fixed(sound.duration(), 4) +
                                " s long, shorter than one " + options.name + " frame (" +
                                std::to_string(options.frame_length) + " samples)");
            const Tensor<float> features = mfcc.compute(std::span<const float>(sound.samples));
            io::save_npy(s->output, features);
            std::cout << "wrote " << s->output << ": " << features.shape()[0] << " frames x " << features.shape()[1]
                      << " coefficients (" << options.name << ", " << detail::fixed(options.frame_rate(), 2)
                      << " frames/s, " << detail::fixed(sound.duration(), 3) << " s of audio)\n";
            return 0;
          }};
}

}  // namespace freemo::cli
