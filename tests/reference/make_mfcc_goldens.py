"""Writes the MFCC goldens of the project's own speech fixtures (tests/fixtures/audio/*.wav, 16 kHz int16 mono):

    tests/golden/mfcc/<fixture>.psf_paper.npy  psf_reference.psf_paper(x)
                                               = python_speech_features 0.6.1 mfcc(x, 16000)
    tests/golden/mfcc/<fixture>.psf_dev.npy    psf_reference.psf_dev(x)
                                               = mfcc(x / 32768, 16000, numcep=64, nfilt=64, nfft=2048, winstep=0.04)
    tests/golden/mfcc/<fixture>.kaldi.npy      torchaudio.compliance.kaldi.mfcc(x[None], dither=0.0, energy_floor=0.0,
                                               use_energy=True) on the int16 values x as float64 (Kaldi's sample
                                               scale); every other argument at torchaudio's default

x is the int16 sample values. All float64 (frames, coefficients), C order. Run from the repository root with the
Python that sees Debian's torchaudio:

    /usr/bin/python3 tests/reference/make_mfcc_goldens.py

Running it again gives byte-identical files. It only touches tests/golden/mfcc/.
"""

import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
sys.path.insert(0, HERE)
import psf_reference  # noqa: E402

FIXTURES = os.path.join(ROOT, "tests", "fixtures", "audio")
OUT = os.path.join(ROOT, "tests", "golden", "mfcc")
CLIPS = ["speech_a", "speech_b"]


def kaldi_mfcc(int16_samples):
    import torch
    import torchaudio.compliance.kaldi as kaldi

    torch.set_num_threads(1)
    wav = torch.from_numpy(np.asarray(int16_samples, dtype=np.float64)).unsqueeze(0)
    return kaldi.mfcc(wav, dither=0.0, energy_floor=0.0, use_energy=True).numpy().astype(np.float64)


def main():
    import torch
    import torchaudio

    os.makedirs(OUT, exist_ok=True)
    lines = [f"# MFCC goldens: numpy {np.__version__}, torch {torch.__version__}, torchaudio {torchaudio.__version__}"]
    for clip in CLIPS:
        x, rate = psf_reference.read_wav_int16(os.path.join(FIXTURES, clip + ".wav"))
        assert rate == 16000, (clip, rate)
        for preset, fn in (("psf_paper", psf_reference.psf_paper), ("psf_dev", psf_reference.psf_dev),
                           ("kaldi", kaldi_mfcc)):
            feat = np.ascontiguousarray(fn(x), dtype=np.float64)
            assert np.all(np.isfinite(feat)), (clip, preset)
            np.save(os.path.join(OUT, f"{clip}.{preset}.npy"), feat)
            lines.append(f"{clip}.{preset}.npy {feat.shape} from {len(x)} samples")
    with open(os.path.join(OUT, "MANIFEST.txt"), "w") as f:
        f.write("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
