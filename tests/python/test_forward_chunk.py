import numpy as np
import pytest

import freemo
from conftest import SPEECH, capsule_owned


@pytest.fixture(scope="module")
def inputs(model):
    rng = np.random.default_rng(1)
    history = rng.normal(size=(25, 3, 108)).astype(np.float32)  # normalised units, time-major
    mfcc = freemo.features(SPEECH)[:300].reshape(3, 100, 13).transpose(0, 2, 1).copy()  # (3, 13, 100)
    z = rng.normal(size=(3, model.latent_dim)).astype(np.float32)
    return history, mfcc, z


def test_shapes_and_determinism(model, inputs):
    history, mfcc, z = inputs
    y = model.forward_chunk(history, mfcc, z)
    assert y.shape == (25, 3, 108) and y.dtype == np.float32 and capsule_owned(y)
    np.testing.assert_array_equal(y, model.forward_chunk(history, mfcc, z, mode="trans"))
    np.testing.assert_array_equal(model.forward_chunk(history, seed=4), model.forward_chunk(history, seed=4))
    assert not np.array_equal(model.forward_chunk(history, seed=4), model.forward_chunk(history, seed=5))
    # zero mode: z = 0 unless given, no draw
    zero = model.forward_chunk(history, mfcc, mode="zero", seed=4)
    np.testing.assert_array_equal(zero, model.forward_chunk(history, mfcc, mode="zero", seed=5))
    np.testing.assert_array_equal(zero, model.forward_chunk(history, mfcc, np.zeros_like(z), mode="zero"))
    # trans mode reads no audio
    np.testing.assert_array_equal(model.forward_chunk(history, z=z), y)


def test_zero_mode_adds_the_rhythm_branch_to_trans_at_z_0(model, inputs):
    history, mfcc, z = inputs
    zeros = np.zeros_like(z)
    rhythm = model.forward_chunk(history, mfcc, zeros, mode="zero") - model.forward_chunk(history, z=zeros)
    other = np.random.default_rng(2).normal(size=history.shape).astype(np.float32)
    rhythm_other = model.forward_chunk(other, mfcc, zeros, mode="zero") - model.forward_chunk(other, z=zeros)
    np.testing.assert_allclose(rhythm, rhythm_other, atol=1e-4)  # G_r(mfcc): the same whatever the history
    assert np.abs(rhythm).mean() > 1e-3
    # and it follows the audio: another chunk's MFCC gives another rhythm
    rolled = np.roll(mfcc, 1, axis=0)
    rhythm_rolled = model.forward_chunk(history, rolled, zeros, mode="zero") - model.forward_chunk(history, z=zeros)
    np.testing.assert_allclose(rhythm_rolled[:, 1], rhythm[:, 0], atol=1e-4)
    assert not np.allclose(rhythm_rolled, rhythm, atol=1e-4)


def test_batch_rows_are_independent(model, inputs):
    history, mfcc, z = inputs
    for mode in ("trans", "zero"):
        y = model.forward_chunk(history, mfcc, z, mode=mode)
        for b in range(3):
            one = model.forward_chunk(history[:, b:b + 1], mfcc[b:b + 1], z[b:b + 1], mode=mode)
            np.testing.assert_allclose(one[:, 0], y[:, b], atol=1e-5)


def test_one_chunk_of_generate(model):
    """forward_chunk from the normalised mean pose is generate's first chunk (same seed, same draw), normalised."""
    B = 2
    start = np.tile(model.normalize(model.mean_pose), (25, B, 1))  # (25, B, 108)
    mfcc0 = np.zeros((B, 13, 100), np.float32)
    f = freemo.features(SPEECH)[:100]
    mfcc0[:, :, : f.shape[0]] = f.T
    for code, mode in ((1, "trans"), (0, "zero")):
        g = model.generate(SPEECH, [code] * 12, samples=B, seed=9)[:, :25]  # (B, 25, 108) localised
        y = model.forward_chunk(start, mfcc0, mode=mode, seed=9)  # (25, B, 108) normalised
        np.testing.assert_allclose(model.denormalize(y.transpose(1, 0, 2)), g, atol=1e-4)


def test_errors(model, inputs):
    history, mfcc, z = inputs
    with pytest.raises(freemo.ShapeError,
                       match="forward_chunk: history has shape \\(24, 3, 108\\), expected \\(25, B, 108\\)"):
        model.forward_chunk(history[:24], mfcc, z)
    with pytest.raises(freemo.ShapeError, match="forward_chunk: history has shape \\(3, 108\\)"):
        model.forward_chunk(history[0], mfcc, z)
    with pytest.raises(freemo.ShapeError,
                       match="forward_chunk: mfcc has shape \\(3, 13, 99\\), expected \\(3, 13, 100\\)"):
        model.forward_chunk(history, mfcc[:, :, :99], mode="zero")
    with pytest.raises(freemo.ShapeError, match="forward_chunk: z has shape \\(2, 128\\), expected \\(3, 128\\)"):
        model.forward_chunk(history, mfcc, z[:2])
    bad = history.copy()
    bad[5, 1, 7] = np.nan
    with pytest.raises(ValueError, match="forward_chunk: history holds a non-finite value"):
        model.forward_chunk(bad, mfcc, z)
    bad_z = z.copy()
    bad_z[0, 0] = np.inf
    with pytest.raises(ValueError, match="z is not finite"):
        model.forward_chunk(history, mfcc, bad_z)
    with pytest.raises(ValueError, match="forward_chunk: unknown mode 'nope' \\(choose trans or zero\\)"):
        model.forward_chunk(history, mfcc, z, mode="nope")
    with pytest.raises(ValueError, match="mode 'zero' needs mfcc \\(B, 13, 100\\)"):
        model.forward_chunk(history, mode="zero")
