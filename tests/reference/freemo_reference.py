#!/usr/bin/python3
"""The FreeMo paper model "(A)" and its training objective in PyTorch (float64), written from the official code
(TheTempAccount/Co-Speech-Motion-Generation: the Oct-2021 release 5641b54, nets/Core.py, seq_encoder.py,
latent_encoder.py, latent_decoder.py, seq_decoder.py, audio2pose.py; the losses of b721f97 src/nets/freeMo_dev.py
L692-832 and src/losses/losses.py, with the paper-era arguments of 5641b54 generate_on_audio.py L58-101) and the
paper (eq. 5-11), with the parameter names of the C++ kit (include/freemo/model/paper_policies.hpp), so weights move between the two by name.

  /usr/bin/python3 tests/reference/freemo_reference.py golden [OUT_DIR]
      writes the small-width parity case (default tests/golden/freemo_small): inputs, weights, outputs of both modes
      (prediction, mu, logvar, z, reconstructions, embeddings), the loss terms and the parameter gradients of the
      total loss of each mode. Eval mode (Dropout is the identity), step 1000, paper-era loss options.
  /usr/bin/python3 tests/reference/freemo_reference.py compute DIR
      reads config.json, param.<name>.npy and the inputs from DIR (written by the C++ test), runs the same objective
      and writes the results into DIR/ref/ (used at the paper's full sizes by tests/test_model_parity_full.cpp).
"""
import json
import math
import os
import sys

import numpy as np
import torch
import torch.nn as nn

torch.set_default_dtype(torch.float64)


class ResBlock(nn.Module):
    """ResBlock(in, f): ReLU(L3(ReLU(L2(ReLU(L1(x)))))) + ReLU(Ls(x)) (official src/nets/layers.py L976-1015)."""

    def __init__(self, i, f):
        super().__init__()
        self.body = nn.Sequential(nn.Linear(i, f // 2), nn.ReLU(), nn.Linear(f // 2, f // 2), nn.ReLU(),
                                  nn.Linear(f // 2, f), nn.ReLU())
        self.shortcut = nn.Sequential(nn.Linear(i, f), nn.ReLU())

    def forward(self, x):
        return self.body(x) + self.shortcut(x)


class Encoder(nn.Module):
    def __init__(self, c):
        super().__init__()
        self.C = c["C"]
        self.rnn = nn.LSTM(c["P"], c["H"])
        self.fc = nn.Linear(c["H"], c["C"] + c["S"])
        self.style_norm = nn.LayerNorm(c["S"])

    def forward(self, m):  # (B, P, T) -> (B, C + S)
        y, _ = self.rnn(m.permute(2, 0, 1))
        e = self.fc(y[-1])
        return torch.cat([e[:, :self.C], self.style_norm(e[:, self.C:])], dim=1)


class Posterior(nn.Module):
    def __init__(self, c):
        super().__init__()
        self.input_norm = nn.LayerNorm(c["S"])
        self.body = nn.Sequential(ResBlock(c["S"], c["F"]), nn.LayerNorm(c["F"]))
        self.mu = nn.Linear(c["F"], c["L"])
        self.logvar = nn.Linear(c["F"], c["L"])

    def forward(self, his, fut):
        h = self.body(self.input_norm(fut - his))
        return self.mu(h), self.logvar(h)


class LatentDecoder(nn.Module):
    def __init__(self, c):
        super().__init__()
        S, C, F, H, L = c["S"], c["C"], c["F"], c["H"], c["L"]
        self.C = C
        self.map_noise = nn.Sequential(nn.Linear(L, S), nn.LayerNorm(S))
        self.transition = nn.Sequential(ResBlock(2 * S, S), nn.LayerNorm(S), nn.Linear(S, S), nn.LayerNorm(S))
        self.post_norm = nn.LayerNorm(S)
        self.code = nn.Sequential(ResBlock(C + S, F), nn.LayerNorm(F))
        self.h_fc = nn.Linear(F, H)
        self.c_fc = nn.Linear(F, H)

    def state(self, code_in):
        h = self.code(code_in)
        return torch.tanh(self.h_fc(h)), self.c_fc(h)

    def forward(self, z, his):
        content, style = his[:, :self.C], his[:, self.C:]
        zm = self.map_noise(z)
        t = self.transition(torch.cat([zm, style], dim=1))
        s_new = self.post_norm(style + t)
        h0, c0 = self.state(torch.cat([content, s_new], dim=1))
        return h0, c0, s_new

    def reconstruct(self, e):
        h0, c0 = self.state(e)
        return h0, c0, e[:, self.C:]


class Decoder(nn.Module):
    def __init__(self, c):
        super().__init__()
        self.rnn = nn.LSTM(c["S"], c["H"])
        self.out = nn.Linear(c["H"], c["P"])

    def forward(self, h0, c0, inp, steps):
        x = inp.unsqueeze(0).expand(steps, -1, -1).contiguous()
        y, _ = self.rnn(x, (h0.unsqueeze(0), c0.unsqueeze(0)))
        return self.out(y).permute(1, 2, 0)  # (B, P, T)


def audio2pose(c):
    A, (C1, C2, C3), (D1, D2), P, steps = c["A"], c["G_enc"], c["G_dec"], c["P"], c["T"]
    L = []
    for i, o in ((A, C1), (C1, C2), (C2, C3)):
        L += [nn.ReflectionPad1d(2), nn.Conv1d(i, o, 7), nn.LeakyReLU(0.2), nn.AvgPool1d(2, 2)]
    for i, o in ((C3, D1), (D1, D2)):
        L += [nn.Upsample(scale_factor=2), nn.ReflectionPad1d(3), nn.Conv1d(i, o, 7), nn.Dropout(0.2),
              nn.LeakyReLU(0.2)]
    L += [nn.Upsample(size=steps), nn.ReflectionPad1d(3), nn.Conv1d(D2, P, 7)]
    return nn.Sequential(*L)


class Pose(nn.Module):
    def __init__(self, c):
        super().__init__()
        self.encoder, self.posterior = Encoder(c), Posterior(c)
        self.latent_decoder, self.decoder = LatentDecoder(c), Decoder(c)


class Rhythm(nn.Module):
    def __init__(self, c):
        super().__init__()
        self.generator = nn.Module()
        self.generator.net = audio2pose(c)


class FreeMo(nn.Module):
    def __init__(self, c):
        super().__init__()
        self.c = c
        self.pose, self.rhythm = Pose(c), Rhythm(c)


def weight(w, step):
    return w["weight"] - (w["weight"] - w["start"]) * w["decay"] ** step if w["annealed"] else w["weight"]


PAPER_OPTIONS = {  # paper-era defaults (Oct-2021 argument list), as include/freemo/model/losses.hpp
    "keypoint": {"weight": 1.0, "annealed": False},
    "kl": {"weight": 1.0, "annealed": True, "start": 1e-5, "decay": 0.99995},
    "kl_tolerance": 0.01,
    "zero_latent": {"weight": 1.0, "annealed": False},
    "zero_latent_form": "code_squares",
    "audio": {"weight": 1.0, "annealed": False},
    "recon_input": {"weight": 0.001, "annealed": False},
    "velocity": {"weight": 5.0, "annealed": True, "start": 1e-5, "decay": 0.99995},
    "velocity_length": 8,
    "confidence_threshold": 0.01,
}


def velocity(pred, gt, prev, k):
    last = prev[:, :, -1:]
    vp = torch.cat([last, pred], dim=2).diff(dim=2)[:, :, :k]
    vg = torch.cat([last, gt], dim=2).diff(dim=2)[:, :, :k]
    return ((vp - vg) ** 2).mean()


def objective(model, mode, inp, opt, step):
    """The training objective of one batch of `mode` windows (official HEAD freeMo_dev.py L692-832 structure)."""
    p = model.pose
    C = model.c["C"]
    his, fut = inp["history"], inp["future"]
    e_his, e_fut = p.encoder(his), p.encoder(fut)
    mu, logvar = p.posterior(e_his[:, C:], e_fut[:, C:])
    trans = mode == "trans"
    z = mu + torch.exp(0.5 * logvar) * inp["noise"] if trans else torch.zeros_like(mu)
    h0, c0, s_new = p.latent_decoder(z, e_his)
    pose_pred = p.decoder(h0, c0, s_new, fut.shape[2])
    out = {"e_history": e_his, "e_future": e_fut, "mu": mu, "logvar": logvar, "z": z, "pose_prediction": pose_pred}
    if trans:
        pred = pose_pred
        mask = inp["confidence"] >= opt["confidence_threshold"]
        rec = ((pred[mask] - fut[mask]) ** 2).mean()
        kl_rows = -0.5 * torch.sum(1 + logvar - mu ** 2 - logvar.exp(), dim=1)
        vae = kl_rows.mean() if bool((kl_rows > opt["kl_tolerance"]).any()) else torch.zeros(())
        rhythm_loss = torch.zeros(())
        w_vae = weight(opt["kl"], step)
    else:
        rhythm = model.rhythm.generator.net(inp["audio"])
        out["rhythm"] = rhythm
        pred = pose_pred + rhythm
        rec = ((pred - fut) ** 2).mean()
        if opt["zero_latent_form"] == "code_squares":
            vae = (mu ** 2).sum() + (logvar ** 2).sum()
        else:
            vae = mu.norm() + logvar.norm()
        rhythm_loss = ((rhythm - (fut - fut.mean(dim=2, keepdim=True))) ** 2).mean()
        w_vae = weight(opt["zero_latent"], step)
    out["prediction"] = pred
    rh = p.decoder(*p.latent_decoder.reconstruct(e_his), his.shape[2])
    rf = p.decoder(*p.latent_decoder.reconstruct(e_fut), fut.shape[2])
    out["recon_history"], out["recon_future"] = rh, rf
    reg = ((rh - his) ** 2).mean() + ((rf - fut) ** 2).mean()
    vel = velocity(pred, fut, his, opt["velocity_length"])
    total = (weight(opt["keypoint"], step) * rec + w_vae * vae +
             (0.0 if trans else weight(opt["audio"], step)) * rhythm_loss +
             weight(opt["recon_input"], step) * reg + weight(opt["velocity"], step) * vel)
    terms = {"rec": rec, "vae": vae, "rhythm": rhythm_loss, "reg": reg, "velocity": vel, "total": total}
    return out, terms


def run_both(model, inp, opt, step):
    """Outputs, terms and parameter gradients of the total loss for each mode (eval mode)."""
    model.eval()
    res = {}
    for mode in ("trans", "zero"):
        model.zero_grad()
        out, terms = objective(model, mode, inp, opt, step)
        terms["total"].backward()
        grads = {n: (q.grad.detach().clone() if q.grad is not None else torch.zeros_like(q))
                 for n, q in model.named_parameters()}
        res[mode] = (out, terms, grads)
    return res


def save(d, name, t, dtype=np.float64):
    a = t.detach().numpy() if torch.is_tensor(t) else np.asarray(t)
    a = np.ascontiguousarray(np.asarray(a, dtype=dtype))
    if a.ndim == 0:
        a = a.reshape(1)
    np.save(os.path.join(d, name + ".npy"), a, allow_pickle=False)


def write_results(d, res, grad_dtype=np.float64):
    for mode, (out, terms, grads) in res.items():
        for k, v in out.items():
            save(d, f"{mode}.{k}", v)
        for k, v in terms.items():
            save(d, f"{mode}.loss.{k}", v)
        for n, g in grads.items():
            save(d, f"grad_{mode}.{n}", g, grad_dtype)


SMALL = {"P": 6, "H": 8, "C": 4, "S": 4, "L": 3, "F": 8, "A": 3, "La": 100, "G_enc": [4, 4, 4], "G_dec": [4, 4],
         "T": 6, "B": 3, "step": 1000}


def golden(out_dir):
    torch.manual_seed(1)
    c = SMALL
    model = FreeMo(c)
    with torch.no_grad():  # away from the default init so every path carries signal
        for q in model.parameters():
            q.add_(0.1 * torch.randn_like(q))
    g = torch.Generator().manual_seed(2)

    def r(*shape):  # inputs exactly representable in float32
        return torch.randn(*shape, generator=g).float().double()

    B, P, T = c["B"], c["P"], c["T"]
    inp = {"history": r(B, P, T), "future": r(B, P, T), "audio": r(B, c["A"], c["La"]), "noise": r(B, c["L"]),
           "confidence": (torch.rand(B, P, T, generator=g) < 0.8).double() * 0.5}
    os.makedirs(out_dir, exist_ok=True)
    for f in os.listdir(out_dir):
        if f.endswith(".npy") or f == "config.json":
            os.remove(os.path.join(out_dir, f))
    for k, v in inp.items():
        save(out_dir, k, v)
    for n, q in model.named_parameters():
        save(out_dir, "param." + n, q.detach().float().double())
        with torch.no_grad():
            q.copy_(q.float().double())  # the C++ float run loads the same (float-representable) weights
    res = run_both(model, inp, PAPER_OPTIONS, c["step"])
    write_results(out_dir, res)
    with open(os.path.join(out_dir, "config.json"), "w") as f:
        json.dump({"config": c, "options": PAPER_OPTIONS,
                   "generator": "/usr/bin/python3 tests/reference/freemo_reference.py golden"}, f, indent=1)
    for mode, (_, terms, _) in res.items():
        print(mode, {k: float(v) for k, v in terms.items()})


def compute(d):
    with open(os.path.join(d, "config.json")) as f:
        cfg = json.load(f)
    c = cfg["config"]
    model = FreeMo(c)
    with torch.no_grad():
        for n, q in model.named_parameters():
            a = np.load(os.path.join(d, "param." + n + ".npy"))
            q.copy_(torch.from_numpy(a.astype(np.float64)).reshape(q.shape))
    inp = {k: torch.from_numpy(np.load(os.path.join(d, k + ".npy")).astype(np.float64))
           for k in ("history", "future", "audio", "noise", "confidence")}
    res = run_both(model, inp, cfg.get("options", PAPER_OPTIONS), cfg["step"])
    ref = os.path.join(d, "ref")
    os.makedirs(ref, exist_ok=True)
    write_results(ref, res, np.float32)  # gradients rounded to float32: the C++ side of this run is float
    print("parameters", sum(q.numel() for q in model.parameters()))
    for mode, (_, terms, _) in res.items():
        print(mode, {k: float(v) for k, v in terms.items()})


if __name__ == "__main__":
    if len(sys.argv) >= 2 and sys.argv[1] == "golden":
        here = os.path.dirname(os.path.abspath(__file__))
        golden(sys.argv[2] if len(sys.argv) > 2 else os.path.join(here, "..", "golden", "freemo_small"))
    elif len(sys.argv) == 3 and sys.argv[1] == "compute":
        compute(sys.argv[2])
    else:
        print(__doc__)
        sys.exit(2)
