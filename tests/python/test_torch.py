"""Official PyTorch checkpoints: freemo.export_torch / import_torch, and the export in Debian's PyTorch against the
official module's structure (tests/reference/official_freemo.py)."""
import sys

import numpy as np
import pytest
import torch

import freemo
from conftest import BUNDLED, SOURCE

sys.path.insert(0, str(SOURCE / "tests" / "reference"))
import official_freemo as official  # noqa: E402

# The small preset's widths in the official module's terms (model/presets.hpp: SmallFreeMo).
SMALL = {"P": 108, "H": 256, "E": 256, "C": 128, "L": 128, "F": 256, "A": 13, "G_enc": [32, 64, 128],
         "G_dec": [128, 64], "T": 25}


@pytest.fixture(scope="module")
def exported(out_dir):
    pt, stats = out_dir / "small.pt", out_dir / "small_norm_stats.npy"
    report = freemo.export_torch(BUNDLED, pt, norm_stats=stats)
    return pt, stats, report


def test_export_then_import_generates_the_same_motion(model, speech, exported, out_dir):
    pt, stats, report = exported
    assert report == {"preset": "small", "tensors": len(official.Generator(SMALL).state_dict()),
                      "parameters": model.parameter_count}
    back = out_dir / "small_reimported.freemo"
    info = freemo.import_torch(pt, back, norm_stats=stats)
    assert info["preset"] == "small" and info["format"] == "zip" and info["state_dict_key"] == "generator"
    assert info["tensors"] == report["tensors"] and info["parameters"] == model.parameter_count
    assert info["norm_stats"] is True and info["epoch"] == 0 and info["global_steps"] == 0
    again = freemo.load_model(back)
    assert again.preset == "small" and again.latent_dim == model.latent_dim
    np.testing.assert_array_equal(again.norm_mean, model.norm_mean)
    np.testing.assert_array_equal(again.norm_std, model.norm_std)
    initial = np.tile(model.mean_pose, (25, 1))  # an import's default initial pose is the statistics' mean
    np.testing.assert_array_equal(again.generate(speech, samples=2, seed=4, initial=initial),
                                  model.generate(speech, samples=2, seed=4, initial=initial))
    # a loaded model exports from its file: the same bytes
    assert freemo.export_torch(model, out_dir / "small_again.pt")["preset"] == "small"
    assert (out_dir / "small_again.pt").read_bytes() == pt.read_bytes()
    # without the statistics: identity ones, outputs in the model's normalised units
    bare = out_dir / "small_bare.freemo"
    assert freemo.import_torch(pt, bare, preset="small")["norm_stats"] is False
    unit = freemo.load_model(bare)
    np.testing.assert_array_equal(unit.norm_mean, np.zeros(108, np.float32))
    np.testing.assert_array_equal(unit.norm_std, np.ones(108, np.float32))


def test_the_export_is_the_official_modules_state_dict(model, exported):
    pt, stats, _ = exported
    ckpt = torch.load(pt)
    assert set(ckpt) >= {"generator", "epoch", "global_steps"}
    net = official.Generator(SMALL).eval()
    want = net.state_dict()
    got = ckpt["generator"]
    assert list(got) == list(want)
    assert all(tuple(got[k].shape) == tuple(want[k].shape) and got[k].dtype == torch.float32 for k in want)
    net.load_state_dict(got, strict=True)
    mean, std = np.load(stats)  # as the official trainer writes it: np.save((mean, std))
    np.testing.assert_array_equal(mean.reshape(-1), model.norm_mean)
    np.testing.assert_array_equal(std.reshape(-1), model.norm_std)
    # the official module's forward on one chunk is forward_chunk's
    rng = np.random.default_rng(8)
    history = rng.normal(size=(25, 2, 108)).astype(np.float32)
    mfcc = rng.normal(size=(2, 13, 100)).astype(np.float32)
    z = rng.normal(size=(2, model.latent_dim)).astype(np.float32)
    torch.set_num_threads(1)
    with torch.no_grad():
        args = [torch.from_numpy(a) for a in (history, mfcc, z)]
        trans, zero = net(*args, "trans").numpy(), net(*args, "zero").numpy()
    np.testing.assert_allclose(model.forward_chunk(history, mfcc, z, mode="trans"), trans, atol=1e-4)
    np.testing.assert_allclose(model.forward_chunk(history, mfcc, mode="zero"), zero, atol=1e-4)


def test_errors(exported, out_dir):
    pt, stats, _ = exported
    with pytest.raises(freemo.FormatError, match="fits no preset of the paper model; preset paper: "):
        freemo.import_torch(pt, out_dir / "never.freemo", preset="paper")
    with pytest.raises(ValueError, match="unknown preset 'big' \\(choose small or paper\\)"):
        freemo.import_torch(pt, out_dir / "never.freemo", preset="big")
    with pytest.raises(OSError, match="no_such.pt"):
        freemo.import_torch(out_dir / "no_such.pt", out_dir / "never.freemo")
    with pytest.raises(freemo.FormatError):
        freemo.import_torch(SOURCE / "LICENSE", out_dir / "never.freemo")
    with pytest.raises(freemo.FormatError, match="not a freemo checkpoint"):
        freemo.export_torch(SOURCE / "LICENSE", out_dir / "never.pt")
    assert not (out_dir / "never.freemo").exists() and not (out_dir / "never.pt").exists()


def test_an_official_checkpoint_at_the_papers_widths_forwards_as_the_official_module(out_dir):
    torch.manual_seed(11)
    torch.set_num_threads(1)
    net = official.Generator(official.PAPER).eval()
    ckpt = out_dir / "paper_official.pt"
    torch.save(official.official_checkpoint(net), ckpt)  # as the official trainer saves it
    target = out_dir / "paper_official.freemo"
    info = freemo.import_torch(ckpt, target)
    assert info["preset"] == "paper" and info["parameters"] == 21790424 and info["tensors"] == 76
    assert info["epoch"] == 48 and info["global_steps"] == 50000 and info["format"] == "zip"
    paper = freemo.load_model(target)
    rng = np.random.default_rng(12)
    history = rng.normal(size=(25, 3, 108)).astype(np.float32)
    mfcc = (10 * rng.normal(size=(3, 13, 100))).astype(np.float32)
    z = rng.normal(size=(3, 512)).astype(np.float32)
    with torch.no_grad():
        args = [torch.from_numpy(a) for a in (history, mfcc, z)]
        want = {"trans": net(*args, "trans").numpy(), "zero": net(*args, "zero").numpy()}
    got = {"trans": paper.forward_chunk(history, mfcc, z, mode="trans"), "zero": paper.forward_chunk(history, mfcc,
                                                                                                      mode="zero")}
    for mode in ("trans", "zero"):  # within 1e-4 of the largest output
        err, scale = np.abs(got[mode] - want[mode]).max(), np.abs(want[mode]).max()
        assert scale > 0.1 and err <= 1e-4 * scale, (mode, err, scale)
