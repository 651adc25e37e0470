import json

import numpy as np
import pytest

import freemo
from conftest import SPEECH


@pytest.fixture(scope="module")
def motions(model, out_dir):
    pred = model.generate(SPEECH, samples=4, seed=1)
    gt = model.generate(SPEECH, samples=1, seed=2)[0]
    real = model.generate(SPEECH, samples=3, seed=3)
    paths = {name: out_dir / f"metrics_{name}.npy" for name in ("pred", "gt", "real")}
    for name, x in (("pred", pred), ("gt", gt), ("real", real)):
        np.save(paths[name], x)
    return pred, gt, real, paths


def test_lvd_diversity_and_fgd_equal_the_command_line(cli, motions, out_dir):
    pred, gt, real, paths = motions
    encoder = out_dir / "fgd_cli.freemo"
    cli("metrics", "--real", paths["real"], "--train-fgd-encoder", encoder)
    report = json.loads(cli("metrics", "--pred", paths["pred"], "--gt", paths["gt"], "--fgd-encoder", encoder))
    lvd = freemo.metrics.lvd(pred, gt)
    assert isinstance(lvd, float) and lvd == pytest.approx(report["lvd"], rel=1e-12)
    assert freemo.metrics.diversity(pred) == pytest.approx(report["diversity"], rel=1e-12)
    assert freemo.metrics.l1div(pred) == pytest.approx(report["l1div"], rel=1e-12)
    fgd = freemo.metrics.fgd(pred, gt, encoder=encoder)
    # the Frechet distance's matrix square root is rounded as the compiler arranged it (the module is built at -O2,
    # the program at -O3): equal to about 1e-7
    assert fgd == pytest.approx(report["fgd"], rel=1e-6)
    # trained here by the same protocol and seed: the same encoder, the same FGD
    mine = out_dir / "fgd_py.freemo"
    info = freemo.metrics.train_fgd_encoder(real, mine)
    assert info["protocol"] == "freemo-fgd-v1" and info["windows"] == 36 and info["seed"] == 1
    assert freemo.metrics.fgd(pred, gt, encoder=mine) == pytest.approx(fgd, rel=1e-9)
    # without an encoder, one is trained on the real side
    assert freemo.metrics.fgd(pred, real) == pytest.approx(freemo.metrics.fgd(pred, real, encoder=mine), rel=1e-9)


def test_options_and_missing_points(motions):
    pred, gt, _, _ = motions
    assert freemo.metrics.lvd(pred[0], gt) == pytest.approx(freemo.metrics.lvd(pred[:1], gt), rel=1e-12)
    assert freemo.metrics.lvd(pred, gt, points="all") != freemo.metrics.lvd(pred, gt)
    assert freemo.metrics.lvd(pred, gt, points=[4, 7]) > 0
    assert freemo.metrics.lvd(pred, gt, begin=0, end_trim=0, signed_velocity=True) > 0
    assert freemo.metrics.diversity(pred, points="all") > 0
    # a point missing (NaN) throughout the prediction is left out: as if it moved as the ground truth does
    missing = pred.copy()
    missing[:, :, 8:10] = np.nan
    same = pred.copy()
    same[:, :, 8:10] = gt[:, 8:10]
    assert freemo.metrics.lvd(missing, gt) == pytest.approx(freemo.metrics.lvd(same, gt), rel=1e-12)


def test_errors(motions):
    pred, gt, real, _ = motions
    bad = pred.copy()
    bad[1, 50, 3] = np.nan
    with pytest.raises(ValueError, match="metrics.lvd: prediction holds a non-finite value"):
        freemo.metrics.lvd(bad, gt)
    with pytest.raises(freemo.ShapeError, match="needs at least 2 samples, got 1"):
        freemo.metrics.diversity(pred[:1])
    with pytest.raises(freemo.ShapeError, match="at least 37 frames are needed"):
        freemo.metrics.lvd(pred[:, :30], gt)
    with pytest.raises(freemo.ShapeError, match="metrics.lvd: prediction has shape \\(4, 300, 100\\), expected"):
        freemo.metrics.lvd(pred[:, :, :100], gt)
    with pytest.raises(freemo.ShapeError,
                       match="the ground truth has shape \\(2, 300, 108\\), expected \\(frames, 108\\)"):
        freemo.metrics.lvd(pred, pred[:2])
    with pytest.raises(ValueError, match="unknown points 'legs'"):
        freemo.metrics.lvd(pred, gt, points="legs")
    with pytest.raises(ValueError, match="point 54 is not one of the 54 points"):
        freemo.metrics.lvd(pred, gt, points=[54])
    with pytest.raises(OSError, match="no_such.freemo"):
        freemo.metrics.fgd(pred, real, encoder="no_such.freemo")
