import numpy as np
import pytest

import freemo
from conftest import BUNDLED, SOURCE, SPEECH, TEXTGRID, capsule_owned


def test_the_model_and_its_card(model):
    assert model.preset == "small" and model.features == "psf_paper"
    assert (model.fps, model.frames_per_chunk, model.pose_dim, model.audio_dim) == (25.0, 25, 108, 13)
    assert model.latent_dim == 128 and model.audio_rows == 100 and model.latent
    assert model.parameter_count == 1701208
    assert model.metadata["freemo.preset"] == "small"
    for a in (model.mean_pose, model.norm_mean, model.norm_std):
        assert a.shape == (108,) and a.dtype == np.float32 and capsule_owned(a)
    assert (model.norm_std > 0).all()
    x = np.random.default_rng(0).normal(size=(3, 25, 108)).astype(np.float32)
    np.testing.assert_allclose(model.normalize(x), (x - model.norm_mean) / model.norm_std, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(model.denormalize(model.normalize(x)), x, atol=1e-5)
    assert str(BUNDLED) in repr(model)
    assert freemo.load_model().preset == "small"  # None: the bundled model


def test_generate_equals_the_command_line(model, cli, out_dir):
    out = out_dir / "generate_prosody.npy"
    cli("generate", SPEECH, "--samples", 3, "--seed", 7, "--model", BUNDLED, "-o", out)
    g = model.generate(SPEECH, samples=3, seed=7)
    assert g.dtype == np.float32 and g.shape == (3, 300, 108) and capsule_owned(g)
    np.testing.assert_array_equal(g, np.load(out))


def test_generate_with_words_manual_codes_and_an_initial_pose_equals_the_command_line(model, cli, out_dir):
    out = out_dir / "generate_keyword.npy"
    cli("generate", SPEECH, "--textgrid", TEXTGRID, "--samples", 2, "--seed", 3, "--model", BUNDLED, "-o", out)
    np.testing.assert_array_equal(model.generate(SPEECH, textgrid=TEXTGRID, samples=2, seed=3), np.load(out))

    initial = np.load(out)[1, 100:140]  # (40, 108): its first 25 frames are taken
    np.save(out_dir / "initial.npy", initial)
    code = "011010011101"
    out = out_dir / "generate_manual.npy"
    cli("generate", SPEECH, "--switch", f"manual:{code}", "--initial", out_dir / "initial.npy", "--samples", 2,
        "--seed", 5, "--smooth-seams", "--model", BUNDLED, "-o", out)
    want = np.load(out)
    got = model.generate(SPEECH, f"manual:{code}", samples=2, seed=5, initial=initial, smooth_seams=True)
    np.testing.assert_array_equal(got, want)
    codes = [int(c) for c in code]
    np.testing.assert_array_equal(
        model.generate(SPEECH, codes, samples=2, seed=5, initial=initial, smooth_seams=True), want)
    np.testing.assert_array_equal(
        model.generate(SPEECH, np.array(codes + [1, 1]), samples=2, seed=5, initial=initial[:25], smooth_seams=True),
        want)


def test_generate_from_an_array_and_determinism(model, speech):
    a = model.generate(speech, samples=2, seed=11)
    np.testing.assert_array_equal(a, model.generate(SPEECH, samples=2, seed=11))
    np.testing.assert_array_equal(a, model.generate(speech, samples=2, seed=11))
    assert not np.array_equal(a, model.generate(speech, samples=2, seed=12))
    # every chunk a fresh draw of the prior: the samples differ
    b = model.generate(speech, [1] * 12, samples=2, seed=11)
    assert np.abs(b[0] - b[1]).mean() > 1e-3
    # a model trained with its VAE and all-zero codes: z = 0, so every sample is the same motion
    z = model.generate(speech, [0] * 12, samples=3, seed=11)
    np.testing.assert_allclose(z[0], z[2], atol=1e-5)
    # 2.5 s of speech: 3 chunks (one per started second)
    assert model.generate(speech[:40000], samples=1).shape == (1, 75, 108)


def test_generate_errors(model, speech):
    with pytest.raises(ValueError, match="generate: samples must be 1 to 1024, not 0"):
        model.generate(speech, samples=0)
    with pytest.raises(freemo.ShapeError, match="the initial pose has shape \\(10, 108\\)"):
        model.generate(speech, samples=1, initial=np.zeros((10, 108), np.float32))
    bad = np.tile(model.mean_pose, (25, 1))
    bad[3, 4] = np.nan
    with pytest.raises(ValueError, match="initial pose holds a NaN"):
        model.generate(speech, samples=1, initial=bad)
    with pytest.raises(ValueError, match="generate: unknown switch 'nope' \\(choose keyword, prosody"):
        model.generate(speech, "nope", samples=1)
    with pytest.raises(ValueError, match="switch gives 3 codes, the audio needs 12"):
        model.generate(speech, [0, 1, 0], samples=1)
    with pytest.raises(ValueError, match="switch code 1 is 2.0+, not 0 or 1"):
        model.generate(speech, [0, 2] + [0] * 10, samples=1)
    with pytest.raises(ValueError, match="generate: switch keyword needs the words: give textgrid=PATH"):
        model.generate(speech, "keyword", samples=1)
    with pytest.raises(ValueError, match="textgrid is used by switch='keyword' only"):
        model.generate(speech, "prosody", textgrid=TEXTGRID, samples=1)
    with pytest.raises(ValueError, match="precision 'fp16' is not one of fp32, bf16"):
        model.generate(speech, samples=1, precision="fp16")
    with pytest.raises(OSError, match="nope.freemo"):
        freemo.load_model("nope.freemo")
    with pytest.raises(freemo.FormatError, match="not a freemo checkpoint"):
        freemo.load_model(SOURCE / "LICENSE")
