#!/usr/bin/python3
"""The official FreeMo paper module, with the official parameter names and structure, in PyTorch: what
`torch.load(ckpt)['generator']` of the official trainer fits (TheTempAccount/Co-Speech-Motion-Generation, the Oct-2021
release 5641b54: nets/Core.py with seq_encoder.py, latent_encoder.py, latent_decoder.py, seq_decoder.py, audio2pose.py
and nets/layers.py's ResNet_Block; README arguments --audio_decoding --normalization --noise_size 512, latent_fc_layers
1, dec_fc_layers 1, dec_interaction 'add', T_layer_norm 1). Tensors are time-major as there: history (T, B, 108),
output (T, B, 108); MFCC (B, 13, 100).

  /usr/bin/python3 tests/reference/official_freemo.py golden [OUT_DIR]
      the committed parity case (default tests/golden/official_tiny): a tiny width of the structure, saved as the
      official trainer saves it, in torch's ZIP format (checkpoint.pt) and the legacy format (checkpoint_legacy.pt), a
      bare state dict (state_dict.pt), norm_stats.npy, the inputs and the official module's outputs in both modes
  /usr/bin/python3 tests/reference/official_freemo.py names
      prints the state dict at the paper's widths, one 'name [shape]' a line, and the parameter count
  /usr/bin/python3 tests/reference/official_freemo.py make-paper OUT.pt [--legacy] [--seed N]
      a checkpoint of the paper model at its widths with random weights (as the official trainer saves it)
  /usr/bin/python3 tests/reference/official_freemo.py fuzz-seeds [OUT_DIR]
      small torch.save files for the fuzz harness (default tests/fuzz/corpus/torch): state dicts of Linear(3, 2) +
      LayerNorm(2) in the ZIP and legacy formats, a training checkpoint with Adam state, pickle protocol 4, float64
  /usr/bin/python3 tests/reference/official_freemo.py forward CKPT.pt INPUTS.npz OUT.npz
      the official module's outputs of both modes for the inputs (history, mfcc, z), eval mode
"""
import os
import sys

import numpy as np
import torch
import torch.nn as nn

PAPER = {"P": 108, "H": 1024, "E": 1024, "C": 512, "L": 512, "F": 1024, "A": 13, "G_enc": [64, 128, 256],
         "G_dec": [256, 128], "T": 25}
# A tiny width of the same structure for the committed golden (the audio geometry, 100 MFCC frames to 25, is fixed).
TINY = {"P": 6, "H": 8, "E": 8, "C": 4, "L": 3, "F": 8, "A": 13, "G_enc": [4, 4, 4], "G_dec": [4, 4], "T": 25}


class ResNetBlock(nn.Module):
    """nets/layers.py ResNet_Block: layers = Linear, ReLU, Linear, ReLU, Linear, ReLU; shortcut_layer = Linear, ReLU."""

    def __init__(self, i, f):
        super().__init__()
        self.layers = nn.Sequential(nn.Linear(i, f // 2), nn.ReLU(), nn.Linear(f // 2, f // 2), nn.ReLU(),
                                    nn.Linear(f // 2, f), nn.ReLU())
        self.shortcut_layer = nn.Sequential(nn.Linear(i, f), nn.ReLU())

    def forward(self, x):
        return self.layers(x) + self.shortcut_layer(x)


class SeqEncoder(nn.Module):
    def __init__(self, c):
        super().__init__()
        self.C = c["C"]
        self.lstm = nn.LSTM(c["P"], c["H"])
        self.fc = nn.Linear(c["H"], c["E"])
        self.layer_norm = nn.LayerNorm(c["E"] - c["C"])

    def forward(self, x):  # (T, B, P) -> content (B, C), style (B, E - C)
        y, _ = self.lstm(x)
        e = self.fc(y[-1])
        return e[:, :self.C], self.layer_norm(e[:, self.C:])


class LatentEncoder(nn.Module):
    def __init__(self, c):
        super().__init__()
        S = c["E"] - c["C"]
        self.layer_norm_1 = nn.LayerNorm(S)
        self.latent_fc_layers = nn.Sequential(nn.Sequential(ResNetBlock(S, c["F"]), nn.LayerNorm(c["F"])))
        self.mu_fc = nn.Linear(c["F"], c["L"])
        self.var_fc = nn.Linear(c["F"], c["L"])

    def forward(self, his_style, fut_style):
        h = self.latent_fc_layers(self.layer_norm_1(fut_style - his_style))
        return self.mu_fc(h), self.var_fc(h)


class LatentDecoder(nn.Module):
    def __init__(self, c):
        super().__init__()
        S = c["E"] - c["C"]
        self.map_noise = nn.Sequential(nn.Linear(c["L"], S), nn.LayerNorm(S))
        self.interaction_fc = nn.Sequential(nn.Sequential(ResNetBlock(2 * S, S), nn.LayerNorm(S)), nn.Linear(S, S))
        self.style_norm_prev = nn.LayerNorm(S)
        self.style_norm_post = nn.LayerNorm(S)
        self.dec_fc_layers = nn.Sequential(nn.Sequential(ResNetBlock(c["E"], c["E"]), nn.LayerNorm(c["E"])))
        self.h_fc = nn.Linear(c["E"], c["H"])
        self.c_hc = nn.Linear(c["E"], c["H"])

    def forward(self, z, content, style):  # the 'add' interaction: s_new = LN_post(style + LN_prev(T))
        t = self.style_norm_prev(self.interaction_fc(torch.cat([self.map_noise(z), style], dim=1)))
        s_new = self.style_norm_post(style + t)
        code = self.dec_fc_layers(torch.cat([content, s_new], dim=1))
        return torch.tanh(self.h_fc(code)), self.c_hc(code), s_new


class SeqDecoder(nn.Module):
    def __init__(self, c):
        super().__init__()
        self.T = c["T"]
        self.lstm = nn.LSTM(c["E"] - c["C"], c["H"])
        self.fc = nn.Linear(c["H"], c["P"])

    def forward(self, h0, c0, s_new):  # the new style at every step -> (T, B, P)
        x = s_new.unsqueeze(0).expand(self.T, -1, -1).contiguous()
        y, _ = self.lstm(x, (h0.unsqueeze(0), c0.unsqueeze(0)))
        return self.fc(y)


class AudioEncoder(nn.Module):
    def __init__(self, c):
        super().__init__()
        L = []
        for i, o in zip([c["A"]] + c["G_enc"][:2], c["G_enc"]):
            L += [nn.ReflectionPad1d(2), nn.Conv1d(i, o, 7), nn.LeakyReLU(0.2), nn.AvgPool1d(2, 2)]
        self.model = nn.Sequential(*L)

    def forward(self, x):
        return self.model(x)


class AudioDecoder(nn.Module):
    def __init__(self, c):
        super().__init__()
        L = []
        for i, o in zip([c["G_enc"][2], c["G_dec"][0]], c["G_dec"]):
            L += [nn.Upsample(scale_factor=2), nn.ReflectionPad1d(3), nn.Conv1d(i, o, 7), nn.Dropout(0.2),
                  nn.LeakyReLU(0.2)]
        L += [nn.Upsample(size=c["T"]), nn.ReflectionPad1d(3), nn.Conv1d(c["G_dec"][1], c["P"], 7)]
        self.model = nn.Sequential(*L)

    def forward(self, x):
        return self.model(x)


class Audio2Pose(nn.Module):
    def __init__(self, c):
        super().__init__()
        self.aud_enc = AudioEncoder(c)
        self.aud_dec = AudioDecoder(c)

    def forward(self, mfcc):  # (B, 13, 100) -> (B, P, T)
        return self.aud_dec(self.aud_enc(mfcc))


class Generator(nn.Module):
    """nets/Core.py's generator: the attributes in the order its state_dict lists them."""

    def __init__(self, c):
        super().__init__()
        self.seq_encoder = SeqEncoder(c)
        self.seq_decoder = SeqDecoder(c)
        self.latent_encoder = LatentEncoder(c)
        self.latent_decoder = LatentDecoder(c)
        self.aud2pose = Audio2Pose(c)

    def forward(self, history, mfcc, z, mode):
        """One chunk at inference: trans (c = 1) with the given z, zero (c = 0) with z = 0 and the rhythm added."""
        content, style = self.seq_encoder(history)
        if mode == "zero":
            z = torch.zeros_like(z)
        h0, c0, s_new = self.latent_decoder(z, content, style)
        out = self.seq_decoder(h0, c0, s_new)
        if mode == "zero":
            out = out + self.aud2pose(mfcc).permute(2, 0, 1)
        return out


def official_checkpoint(model, epoch=48, steps=50000):
    return {"generator": model.state_dict(), "generator_optim": {"state": {}, "param_groups": []}, "epoch": epoch,
            "global_steps": steps}


def golden(out_dir):
    torch.manual_seed(7)
    torch.set_default_dtype(torch.float64)
    model = Generator(TINY).eval()
    with torch.no_grad():  # away from the default init, every value exactly representable in float32
        for q in model.parameters():
            q.add_(0.3 * torch.randn_like(q))
            q.copy_(q.float().double())
    os.makedirs(out_dir, exist_ok=True)
    f32 = {k: v.float() for k, v in model.state_dict().items()}
    trained = Generator(TINY).float()  # a real Adam state in 'generator_optim', as the official trainer saves it
    opt = torch.optim.Adam(trained.parameters(), lr=1e-4)
    trained(torch.randn(TINY["T"], 2, TINY["P"]).float(), torch.randn(2, TINY["A"], 100).float(), torch.randn(2, TINY["L"]).float(),
            "zero").square().mean().backward()
    opt.step()
    ckpt = {"generator": f32, "generator_optim": opt.state_dict(), "epoch": 48, "global_steps": 50000}
    torch.save(ckpt, os.path.join(out_dir, "checkpoint.pt"))
    torch.save(ckpt, os.path.join(out_dir, "checkpoint_legacy.pt"), _use_new_zipfile_serialization=False)
    torch.save(f32, os.path.join(out_dir, "state_dict.pt"))
    g = torch.Generator().manual_seed(8)
    B, P, T = 3, TINY["P"], TINY["T"]
    r = lambda *s: torch.randn(*s, generator=g).float().double()  # noqa: E731
    history, mfcc, z = r(T, B, P), 10 * r(B, TINY["A"], 100), r(B, TINY["L"])
    mean, std = r(1, 1, P), 0.5 + r(1, 1, P).abs()
    np.save(os.path.join(out_dir, "norm_stats.npy"), np.stack([mean.numpy(), std.numpy()]))
    with torch.no_grad():
        trans, zero = model(history, mfcc, z, "trans"), model(history, mfcc, z, "zero")
    for name, t in (("history", history), ("mfcc", mfcc), ("z", z), ("trans", trans), ("zero", zero)):
        np.save(os.path.join(out_dir, name + ".npy"), t.numpy())


def fuzz_seeds(out_dir):
    os.makedirs(out_dir, exist_ok=True)
    torch.manual_seed(3)
    m = nn.Sequential(nn.Linear(3, 2), nn.LayerNorm(2)).float()
    opt = torch.optim.Adam(m.parameters(), lr=1e-4)
    m(torch.randn(4, 3)).sum().backward()
    opt.step()
    sd = m.state_dict()
    p = lambda name: os.path.join(out_dir, name)  # noqa: E731
    torch.save(sd, p("seed-state-dict.pt"))
    torch.save(sd, p("seed-state-dict-legacy.pt"), _use_new_zipfile_serialization=False)
    ckpt = {"generator": sd, "generator_optim": opt.state_dict(), "epoch": 3, "global_steps": 1234}
    torch.save(ckpt, p("seed-training.pt"))
    torch.save(ckpt, p("seed-training-legacy.pt"), _use_new_zipfile_serialization=False)
    torch.save(sd, p("seed-protocol4.pt"), pickle_protocol=4)
    torch.save({k: v.double() for k, v in sd.items()}, p("seed-float64.pt"))
    torch.save({"weight": torch.arange(12.0).reshape(3, 4).t()}, p("seed-strided.pt"))  # a non-contiguous view


def main():
    cmd = sys.argv[1] if len(sys.argv) > 1 else ""
    torch.set_num_threads(1)
    if cmd == "golden":
        golden(sys.argv[2] if len(sys.argv) > 2 else os.path.join(os.path.dirname(__file__), "..", "golden",
                                                                   "official_tiny"))
    elif cmd == "fuzz-seeds":
        fuzz_seeds(sys.argv[2] if len(sys.argv) > 2 else os.path.join(os.path.dirname(__file__), "..", "fuzz",
                                                                       "corpus", "torch"))
    elif cmd == "names":
        m = Generator(PAPER)
        for k, v in m.state_dict().items():
            print(f"{k} [{', '.join(str(s) for s in v.shape)}]")
        print(sum(p.numel() for p in m.parameters()), "parameters")
    elif cmd == "make-paper":
        seed = int(sys.argv[sys.argv.index("--seed") + 1]) if "--seed" in sys.argv else 1
        torch.manual_seed(seed)
        m = Generator(PAPER)
        torch.save(official_checkpoint(m), sys.argv[2], _use_new_zipfile_serialization="--legacy" not in sys.argv)
    elif cmd == "forward":
        ckpt = torch.load(sys.argv[2])
        sd = ckpt["generator"] if "generator" in ckpt else ckpt
        c = dict(PAPER)
        c["P"], c["H"] = sd["seq_decoder.fc.weight"].shape
        c["E"], c["C"] = sd["seq_encoder.fc.weight"].shape[0], sd["seq_encoder.fc.weight"].shape[0] - \
            sd["seq_encoder.layer_norm.weight"].shape[0]
        c["L"], c["F"] = sd["latent_encoder.mu_fc.weight"].shape
        c["G_enc"] = [sd[f"aud2pose.aud_enc.model.{i}.weight"].shape[0] for i in (1, 5, 9)]
        c["G_dec"] = [sd[f"aud2pose.aud_dec.model.{i}.weight"].shape[0] for i in (2, 7)]
        m = Generator(c).eval()
        m.load_state_dict(sd, strict=True)
        x = np.load(sys.argv[3])
        with torch.no_grad():
            args = [torch.from_numpy(np.ascontiguousarray(x[k], dtype=np.float32)) for k in ("history", "mfcc", "z")]
            np.savez(sys.argv[4], trans=m(*args, "trans").numpy(), zero=m(*args, "zero").numpy())
    else:
        print(__doc__)
        sys.exit(2)


if __name__ == "__main__":
    main()
