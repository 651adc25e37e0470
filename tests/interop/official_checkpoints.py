#!/usr/bin/python3
"""Official PyTorch FreeMo checkpoints through `freemo import-torch` / `export-torch` at the paper model's widths
(21,790,424 parameters), against the official module (tests/reference/official_freemo.py) in Debian's PyTorch.

  /usr/bin/python3 tests/interop/official_checkpoints.py CHECK FREEMO WORK_DIR

CHECK is one of
  roundtrip   a checkpoint as the official trainer saves it (ZIP and legacy format) imports as the paper preset; the
              two imports export to the same bytes; export -> import -> export gives the same bytes again; the
              exported file loads into the official module with load_state_dict(strict=True) and holds exactly the
              original tensors; the norm_stats.npy written back equals the official one
  generate    `freemo generate --switch manual:000...` (c = 0 at every chunk: z = 0 plus the rhythm branch, no random
              draws) of the imported model equals the official module run chunk after chunk on the kit's own MFCC
              (`freemo features`), every chunk within 1e-4 of its largest value
  misfit      a state dict with a tensor missing and one of another shape: exit 1, every misfit named, no file
Prints "ok: ..." on success and "FAIL: ..." (exit 1) otherwise.
"""
import os
import subprocess
import sys

import numpy as np
import torch

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "reference"))
import official_freemo as official  # noqa: E402

SOURCE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..")


def fail(msg):
    print("FAIL: " + msg)
    sys.exit(1)


def run(freemo, *args, expect=0):
    p = subprocess.run([freemo, *args], capture_output=True, text=True)
    if p.returncode != expect:
        fail(f"freemo {' '.join(args)} exited {p.returncode}, expected {expect}:\n{p.stdout}{p.stderr}")
    return p.stdout + p.stderr


def paper_checkpoint(work, legacy=False):
    path = os.path.join(work, "official_legacy.pt" if legacy else "official.pt")
    torch.manual_seed(1)
    model = official.Generator(official.PAPER)
    torch.save(official.official_checkpoint(model), path, _use_new_zipfile_serialization=not legacy)
    return path, model


def norm_stats(work):
    rng = np.random.default_rng(5)
    path = os.path.join(work, "norm_stats.npy")
    mean = rng.normal(0, 1, (1, 1, 108))
    std = rng.uniform(0.2, 2.0, (1, 1, 108))
    np.save(path, np.stack([mean, std]))  # as the official Trainer.py: np.save((mean, std))
    return path


def same_bytes(a, b):
    with open(a, "rb") as fa, open(b, "rb") as fb:
        return fa.read() == fb.read()


def roundtrip(freemo, work):
    zip_ckpt, model = paper_checkpoint(work)
    legacy_ckpt, _ = paper_checkpoint(work, legacy=True)
    stats = norm_stats(work)
    out = run(freemo, "import-torch", zip_ckpt, "--norm-stats", stats, "-o", os.path.join(work, "a.freemo"))
    for want in ("PyTorch zip format", "state dict 'generator'", "epoch 48", "step 50000", "76 tensors",
                 "21790424 parameters", "preset paper"):
        if want not in out:
            fail(f"import-torch did not report '{want}':\n{out}")
    out = run(freemo, "import-torch", legacy_ckpt, "--norm-stats", stats, "-o", os.path.join(work, "b.freemo"))
    if "PyTorch legacy format" not in out:
        fail("the legacy file was not read as such:\n" + out)
    a_pt, b_pt, ns_out = (os.path.join(work, n) for n in ("a.pt", "b.pt", "norm_stats_out.npy"))
    run(freemo, "export-torch", os.path.join(work, "a.freemo"), "-o", a_pt, "--norm-stats", ns_out)
    run(freemo, "export-torch", os.path.join(work, "b.freemo"), "-o", b_pt)
    if not same_bytes(a_pt, b_pt):
        fail("the ZIP and the legacy checkpoint of one model exported to different files")
    run(freemo, "import-torch", a_pt, "--norm-stats", stats, "-o", os.path.join(work, "a2.freemo"))
    run(freemo, "export-torch", os.path.join(work, "a2.freemo"), "-o", os.path.join(work, "a2.pt"))
    if not same_bytes(a_pt, os.path.join(work, "a2.pt")):
        fail("import -> export -> import -> export changed the file")
    ckpt = torch.load(a_pt)
    if sorted(ckpt) != ["epoch", "generator", "global_steps"] or ckpt["epoch"] != 48 or ckpt["global_steps"] != 50000:
        fail(f"the exported checkpoint holds {sorted(ckpt)}")
    fresh = official.Generator(official.PAPER)
    fresh.load_state_dict(ckpt["generator"], strict=True)
    if list(ckpt["generator"]) != list(model.state_dict()):
        fail("the exported state dict is not in the official order")
    for name, t in model.state_dict().items():
        if not torch.equal(t, fresh.state_dict()[name]):
            fail(f"tensor {name} changed on the way through the kit")
    if not np.array_equal(np.load(ns_out), np.load(stats)):
        fail("the exported norm_stats.npy differs from the official one")
    print("ok: ZIP and legacy imports agree, the round trip is byte-identical, load_state_dict(strict=True) takes it")


def generate(freemo, work):
    ckpt, model = paper_checkpoint(work)
    stats = norm_stats(work)
    model_path = os.path.join(work, "g.freemo")
    run(freemo, "import-torch", ckpt, "--norm-stats", stats, "-o", model_path)
    speech = os.path.join(SOURCE, "examples", "bundled", "speech.wav")
    feats = os.path.join(work, "features.npy")
    run(freemo, "features", speech, "-o", feats)
    f = np.load(feats)  # (frames, 13) at 100 frames/s
    chunks = -(-len(f) // 100)  # one per started second
    out = os.path.join(work, "g.npy")
    run(freemo, "generate", speech, "--model", model_path, "--switch", "manual:" + "0" * chunks, "--samples", "1",
        "-o", out)
    kit = np.load(out)  # (1, chunks * 25, 108) in localised units
    if kit.shape != (1, chunks * 25, 108):
        fail(f"generate wrote {kit.shape}")
    mean, std = np.load(stats)
    model.eval()
    history = torch.zeros(25, 1, 108)  # the default initial pose: the mean pose, normalised 0
    ref = []
    with torch.no_grad():
        for s in range(chunks):
            rows = np.zeros((100, 13), np.float32)
            have = f[100 * s:100 * (s + 1)]
            rows[:len(have)] = have
            mfcc = torch.from_numpy(rows.T.copy()).unsqueeze(0)
            history = model(history, mfcc, torch.zeros(1, 512), "zero")
            ref.append(history[:, 0, :].numpy() * std.reshape(1, 108) + mean.reshape(1, 108))
    ref = np.concatenate(ref)
    for s in range(chunks):
        a, b = kit[0, 25 * s:25 * (s + 1)], ref[25 * s:25 * (s + 1)]
        err, scale = np.abs(a - b).max(), np.abs(b).max()
        tol = 1e-4
        if not err <= tol * scale:
            fail(f"chunk {s}: largest difference {err:.3g}, {err / scale:.3g} of the largest value (allowed {tol})")
        print(f"chunk {s}: largest difference {err:.3g} ({err / scale:.2g} of the largest value {scale:.3g})")
    print("ok: the imported paper model generates what the official module does, chunk after chunk")


def misfit(freemo, work):
    torch.manual_seed(2)
    sd = official.Generator(official.PAPER).state_dict()
    del sd["latent_decoder.c_hc.bias"]
    sd["seq_decoder.fc.weight"] = torch.zeros(100, 1024)
    path = os.path.join(work, "edited.pt")
    torch.save({"generator": sd, "epoch": 1, "global_steps": 2}, path)
    target = os.path.join(work, "edited.freemo")
    msg = run(freemo, "import-torch", path, "-o", target, expect=1)
    for want in ("fits no preset of the paper model", "preset paper:", "'latent_decoder.c_hc.bias' (1024,) is missing",
                 "'seq_decoder.fc.weight' has shape (100, 1024) in the file, (108, 1024) in the model",
                 "preset small:"):
        if want not in msg:
            fail(f"the error does not say '{want}':\n{msg}")
    if os.path.exists(target):
        fail("a model file was written for a checkpoint that does not fit")
    torch.save({"generator": sd, "note": np.float64(1.0)}, path)  # a numpy object: refused, nothing run
    msg = run(freemo, "import-torch", path, "-o", target, expect=1)
    if "refers to the Python object 'numpy" not in msg:
        fail("a numpy object in the checkpoint was not refused by name:\n" + msg)
    print("ok: misfits and foreign objects are named, nothing is written")


def main():
    if len(sys.argv) != 4 or sys.argv[1] not in ("roundtrip", "generate", "misfit"):
        print(__doc__)
        sys.exit(2)
    torch.set_num_threads(1)
    os.makedirs(sys.argv[3], exist_ok=True)
    globals()[sys.argv[1]](sys.argv[2], sys.argv[3])


if __name__ == "__main__":
    main()
