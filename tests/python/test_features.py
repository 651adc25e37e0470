import wave

import numpy as np
import pytest

import freemo
from conftest import SOURCE, SPEECH, capsule_owned


def test_features_of_a_file_match_the_command_line(cli, out_dir):
    out = out_dir / "features.npy"
    cli("features", SPEECH, "-o", out)
    f = freemo.features(SPEECH)
    assert f.dtype == np.float32 and f.shape == (1188, 13) and f.flags.c_contiguous
    np.testing.assert_array_equal(f, np.load(out))


def test_features_of_an_array_equal_those_of_its_file(speech):
    assert speech.dtype == np.float32 and speech.shape == (190172,)
    np.testing.assert_array_equal(freemo.features(speech), freemo.features(SPEECH))
    np.testing.assert_array_equal(freemo.features(speech, rate=16000), freemo.features(str(SPEECH)))
    # float64 and a strided view are converted once; the values are the same
    np.testing.assert_array_equal(freemo.features(speech.astype(np.float64)), freemo.features(speech))
    doubled = np.repeat(speech, 2)
    np.testing.assert_array_equal(freemo.features(doubled[::2]), freemo.features(speech))


def test_arrays_come_back_without_a_copy(speech):
    f = freemo.features(speech)
    assert capsule_owned(f) and f.flags.writeable
    assert capsule_owned(speech)
    f[0, 0] = 123.0  # the array is the module's buffer, handed over: writable and ours
    assert f[0, 0] == 123.0


def test_presets_and_resampling(speech, out_dir):
    assert freemo.features(speech, preset="psf_dev").shape[1] == 64
    assert freemo.features(speech, preset="kaldi").shape[1] == 13
    at_8k = freemo.read_audio(SPEECH, rate=8000)
    assert at_8k.dtype == np.float32 and abs(at_8k.size - speech.size // 2) <= 1
    # an 8 kHz array is resampled to the preset's 16 kHz as an 8 kHz file is
    pcm = np.round(np.clip(at_8k, -1, 1) * 32767).astype("<i2")
    path = out_dir / "speech_8k.wav"
    with wave.open(str(path), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(8000)
        w.writeframes(pcm.tobytes())
    f = freemo.features(pcm / 32768.0, rate=8000)
    assert abs(f.shape[0] - 1188) <= 1 and f.shape[1] == 13
    np.testing.assert_array_equal(f, freemo.features(path))


def test_errors_carry_the_kits_message(speech):
    with pytest.raises(ValueError, match="unknown preset 'nope' \\(choose psf_paper, psf_dev or kaldi\\)"):
        freemo.features(speech, preset="nope")
    with pytest.raises(freemo.ShapeError, match="the audio array has shape \\(2, 100\\)"):
        freemo.features(np.zeros((2, 100), np.float32))
    bad = speech.copy()
    bad[1000] = np.nan
    with pytest.raises(ValueError, match="non-finite sample \\(nan\\) at index 1000"):
        freemo.features(bad)
    with pytest.raises(ValueError, match="shorter than one psf_paper frame"):
        freemo.features(np.zeros(100, np.float32))
    with pytest.raises(OSError, match="no_such.wav"):
        freemo.features("no_such.wav")
    with pytest.raises(freemo.FormatError, match="LICENSE"):
        freemo.features(SOURCE / "LICENSE")
    with pytest.raises(ValueError, match="rate is the sample rate of an audio array"):
        freemo.features(SPEECH, rate=8000)
    with pytest.raises(TypeError):
        freemo.features(object())
    assert issubclass(freemo.ShapeError, ValueError) and issubclass(freemo.FormatError, ValueError)
