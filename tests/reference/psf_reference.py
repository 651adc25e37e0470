"""A numpy reimplementation of python_speech_features 0.6.1 `mfcc`, written from the library's documented algorithm
(base.mfcc / base.fbank / base.get_filterbanks / base.lifter, sigproc.preemphasis / framesig / powspec), for making
goldens where the library itself is not installed (Debian ships no python3-python-speech-features and no scipy).

The DCT is scipy.fftpack.dct(type=2, norm='ortho') written as a matrix product. Every step is float64, as in psf.

    psf_mfcc(signal, samplerate=16000, winlen=0.025, winstep=0.01, numcep=13, nfilt=26, nfft=None, lowfreq=0,
             highfreq=None, preemph=0.97, ceplifter=22, appendEnergy=True)

has psf's signature and defaults (rectangular window). Checked against the library's own output: the goldens in
<FREEMO_DATA>/golden/mfcc (docs/data.md says how to make them; see tests/reference/README.md, section MFCC, for the
measured error).
"""

import decimal
import math

import numpy as np


def _round_half_up(number):
    return int(decimal.Decimal(number).quantize(decimal.Decimal("1"), rounding=decimal.ROUND_HALF_UP))


def hz2mel(hz):
    return 2595 * np.log10(1 + hz / 700.0)


def mel2hz(mel):
    return 700 * (10 ** (mel / 2595.0) - 1)


def calculate_nfft(samplerate, winlen):
    """Smallest power of two >= the window length in samples (psf 0.6.1's default nfft)."""
    window_length_samples = winlen * samplerate
    nfft = 1
    while nfft < window_length_samples:
        nfft *= 2
    return nfft


def preemphasis(signal, coeff):
    """y[0] = x[0]; y[n] = x[n] - coeff * x[n - 1], over the whole signal."""
    return np.append(signal[0], signal[1:] - coeff * signal[:-1])


def framesig(sig, frame_len, frame_step):
    """Frames of frame_len samples every frame_step; 1 + ceil((N - L) / H) frames (1 when N <= L), the last ones
    zero-padded. Rectangular window (multiplying by ones changes nothing)."""
    slen = len(sig)
    frame_len = int(_round_half_up(frame_len))
    frame_step = int(_round_half_up(frame_step))
    if slen <= frame_len:
        numframes = 1
    else:
        numframes = 1 + int(math.ceil((1.0 * slen - frame_len) / frame_step))
    padlen = int((numframes - 1) * frame_step + frame_len)
    padsignal = np.concatenate((sig, np.zeros((padlen - slen,))))
    idx = np.arange(frame_len)[None, :] + frame_step * np.arange(numframes)[:, None]
    return padsignal[idx]


def powspec(frames, nfft):
    """|rfft(frame, nfft)|^2 / nfft (frames longer than nfft are truncated by rfft, as in psf)."""
    return 1.0 / nfft * np.square(np.absolute(np.fft.rfft(frames, nfft)))


def get_filterbanks(nfilt, nfft, samplerate, lowfreq, highfreq):
    """Triangular filters between nfilt + 2 points equally spaced in mel, snapped to bins floor((nfft+1) f / sr)."""
    highfreq = highfreq or samplerate / 2
    assert highfreq <= samplerate / 2, "highfreq is greater than samplerate/2"
    melpoints = np.linspace(hz2mel(lowfreq), hz2mel(highfreq), nfilt + 2)
    bins = np.floor((nfft + 1) * mel2hz(melpoints) / samplerate)
    fbank = np.zeros([nfilt, nfft // 2 + 1])
    for j in range(nfilt):
        for i in range(int(bins[j]), int(bins[j + 1])):
            fbank[j, i] = (i - bins[j]) / (bins[j + 1] - bins[j])
        for i in range(int(bins[j + 1]), int(bins[j + 2])):
            fbank[j, i] = (bins[j + 2] - i) / (bins[j + 2] - bins[j + 1])
    return fbank


def dct_ortho_matrix(n):
    """(n, n) matrix D with D @ x = scipy dct(x, type=2, norm='ortho')."""
    k = np.arange(n)[:, None]
    j = np.arange(n)[None, :]
    d = np.cos(np.pi * k * (2 * j + 1) / (2 * n)) * np.sqrt(2.0 / n)
    d[0, :] = np.sqrt(1.0 / n)
    return d


def lifter(cepstra, L=22):
    if L > 0:
        n = np.arange(cepstra.shape[1])
        return (1 + (L / 2.0) * np.sin(np.pi * n / L)) * cepstra
    return cepstra


def psf_mfcc(signal, samplerate=16000, winlen=0.025, winstep=0.01, numcep=13, nfilt=26, nfft=None, lowfreq=0,
             highfreq=None, preemph=0.97, ceplifter=22, appendEnergy=True):
    signal = np.asarray(signal, dtype=np.float64)
    nfft = nfft or calculate_nfft(samplerate, winlen)
    highfreq = highfreq or samplerate / 2
    sig = preemphasis(signal, preemph)
    frames = framesig(sig, winlen * samplerate, winstep * samplerate)
    pspec = powspec(frames, nfft)
    energy = np.sum(pspec, 1)
    energy = np.where(energy == 0, np.finfo(float).eps, energy)
    fb = get_filterbanks(nfilt, nfft, samplerate, lowfreq, highfreq)
    feat = np.dot(pspec, fb.T)
    feat = np.where(feat == 0, np.finfo(float).eps, feat)
    feat = np.log(feat)
    feat = (feat @ dct_ortho_matrix(nfilt).T)[:, :numcep]
    feat = lifter(feat, ceplifter)
    if appendEnergy:
        feat[:, 0] = np.log(energy)
    return feat


def psf_paper(int16_samples):
    """The FreeMo paper model's feature: mfcc(x, 16000) on the raw int16 values."""
    return psf_mfcc(np.asarray(int16_samples, dtype=np.float64), 16000)


def psf_dev(int16_samples):
    """The FreeMo dev model's feature: mfcc(x / 32768, 16000, numcep=64, nfilt=64, nfft=2048, winstep=0.04)."""
    x = np.asarray(int16_samples, dtype=np.float64) / 32768
    return psf_mfcc(x, 16000, numcep=64, nfilt=64, nfft=2048, winstep=0.04)


def read_wav_int16(path):
    """Samples of a 16-bit PCM mono WAV (the stdlib wave module; no scipy here)."""
    import wave

    with wave.open(str(path), "rb") as w:
        assert w.getsampwidth() == 2 and w.getnchannels() == 1, f"{path}: expected 16-bit mono"
        rate = w.getframerate()
        data = np.frombuffer(w.readframes(w.getnframes()), dtype="<i2")
    return data, rate


if __name__ == "__main__":
    # Compare with the real library's goldens: python3 tests/reference/psf_reference.py [DATA_DIR]
    import os
    import sys

    here = os.path.dirname(os.path.abspath(__file__))
    data = sys.argv[1] if len(sys.argv) > 1 else os.environ.get(
        "FREEMO_DATA", os.path.join(here, "..", "..", "..", "shared", "data"))
    golden = os.path.join(data, "golden", "mfcc")
    wavs = {"clip000028_tCAkv4ggPgI": "ted/audio", "clip000040_TWeBl1yQ1oI": "ted/audio",
            "clip000040_ozfGHONpdTA": "ted/audio", "067_Speech_2_part1": "zeggs"}
    if not os.path.isdir(golden):
        sys.exit(f"no goldens at {golden}")
    worst = {"psf_paper": 0.0, "psf_dev": 0.0}
    for clip, sub in wavs.items():
        x, rate = read_wav_int16(os.path.join(data, sub, clip + ".wav"))
        assert rate == 16000
        for preset, fn in (("psf_paper", psf_paper), ("psf_dev", psf_dev)):
            g = np.load(os.path.join(golden, f"{clip}.{preset}.npy"))
            a = fn(x)
            assert a.shape == g.shape, (clip, preset, a.shape, g.shape)
            err = float(np.max(np.abs(a - g)))
            worst[preset] = max(worst[preset], err)
            print(f"{clip}.{preset}: shape {a.shape}, max |diff| {err:.3e}")
    print("worst:", ", ".join(f"{k} {v:.3e}" for k, v in worst.items()))
