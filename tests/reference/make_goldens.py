#!/usr/bin/python3
"""PyTorch parity goldens for the freemo C++ tests (tests/test_parity_*.cpp).

Command (from the repository root; Debian's PyTorch is only visible to /usr/bin/python3):

    /usr/bin/python3 tests/reference/make_goldens.py

It deletes and rewrites tests/golden/ (one folder per case, plus tests/golden/MANIFEST.txt). Everything is computed
in float64 by torch's own modules and autograd, on one CPU thread, from fixed seeds, so running it again gives
byte-identical files. Every input, parameter, buffer and upstream gradient is a float64 value that is exactly
representable in float32 (drawn in float64, rounded through float32), so the same golden serves the C++ float and
double runs. Files are numpy .npy, float64, C order; scalars are stored as shape (1,).

File names inside tests/golden/<case>/ (see tests/reference/README.md):
    input.npy, output.npy, grad_output.npy, grad_input.npy   single-input layers (loss = sum(output * grad_output))
    param.<name>.npy / grad.<name>.npy                          parameters by state_dict name and their gradients
    buffer.<name>.npy / buffer_after.<name>.npy                 running statistics before / after a training forward
    other names (h0, hT, grad_h0, mask, step<k>.*, ...)         listed per case in MANIFEST.txt
"""

import os
import shutil
import zlib

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
GOLDEN = os.path.join(ROOT, "golden")

torch.set_default_dtype(torch.float64)
torch.set_num_threads(1)

MANIFEST = []  # (case, description, [(file, shape)])


# ---- helpers --------------------------------------------------------------------------------------------------------

def f32(t):
    """float64 values exactly representable in float32."""
    return t.float().double()


def randn(*shape, scale=1.0):
    return f32(torch.randn(*shape) * scale)


def seed_for(name):
    torch.manual_seed(zlib.crc32(name.encode()))


class Case:
    def __init__(self, name, description):
        self.name = name
        self.description = description
        self.dir = os.path.join(GOLDEN, name)
        if os.path.isdir(self.dir):
            shutil.rmtree(self.dir)
        os.makedirs(self.dir)
        self.files = []
        seed_for(name + "/case")  # a stream of its own, independent of what the caller drew from seed_for(name)

    def save(self, fname, value):
        if isinstance(value, torch.Tensor):
            value = value.detach().cpu().numpy()
        arr = np.ascontiguousarray(np.asarray(value, dtype=np.float64))
        if arr.ndim == 0:
            arr = arr.reshape(1)
        assert np.all(np.isfinite(arr)), (self.name, fname)
        np.save(os.path.join(self.dir, fname + ".npy"), arr, allow_pickle=False)
        self.files.append((fname + ".npy", arr.shape))

    def params(self, module):
        for name, p in module.named_parameters():
            self.save("param." + name, p)

    def grads(self, module):
        for name, p in module.named_parameters():
            self.save("grad." + name, p.grad if p.grad is not None else torch.zeros_like(p))

    def done(self):
        MANIFEST.append((self.name, self.description, self.files))


def round_parameters(module, norm_affine=True):
    """Keep torch's default initialisation but round it through float32; give norm layers non-trivial affine
    parameters (their defaults 1 and 0 would hide a transposed or missing weight)."""
    with torch.no_grad():
        for m in module.modules():
            if isinstance(m, (nn.LayerNorm, nn.BatchNorm1d)) and norm_affine:
                m.weight.copy_(f32(1.0 + 0.3 * torch.randn_like(m.weight)))
                m.bias.copy_(f32(0.2 * torch.randn_like(m.bias)))
        for p in module.parameters():
            p.copy_(f32(p))


def layer_case(name, description, module, x, training=False, buffers=()):
    """Single-input layer: input, parameters, grad_output, output, grad_input, parameter gradients and, for
    `buffers`, their values before (buffer.*) and after (buffer_after.*) the forward."""
    c = Case(name, description)
    round_parameters(module)
    module.train(training)
    c.save("input", x)
    c.params(module)
    state = module.state_dict()
    for b in buffers:
        c.save("buffer." + b, state[b])
    x = x.clone().requires_grad_(True)
    y = module(x)
    gy = randn(*y.shape)
    (y * gy).sum().backward()
    c.save("grad_output", gy)
    c.save("output", y)
    c.save("grad_input", x.grad)
    c.grads(module)
    if training:
        state = module.state_dict()
        for b in buffers:
            c.save("buffer_after." + b, state[b])
    c.done()


# ---- layers ---------------------------------------------------------------------------------------------------------

def layers():
    seed_for("linear")
    layer_case("linear", "nn.Linear(7, 5), input (3, 7)", nn.Linear(7, 5), randn(3, 7))
    seed_for("linear_3d")
    layer_case("linear_3d", "nn.Linear(6, 4) over the last dim, input (2, 3, 6)", nn.Linear(6, 4), randn(2, 3, 6))

    def act_input(name):
        seed_for(name)
        x = randn(3, 9, scale=2.0)
        x[0, :3] = 0.0  # the derivative convention at exactly 0 (torch: 0 for ReLU, slope for LeakyReLU)
        return x

    layer_case("relu", "nn.ReLU(), input (3, 9) with exact zeros in row 0", nn.ReLU(), act_input("relu"))
    layer_case("leaky_relu", "nn.LeakyReLU() (slope 0.01), input (3, 9) with zeros", nn.LeakyReLU(),
               act_input("leaky_relu"))
    layer_case("leaky_relu_0.2", "nn.LeakyReLU(0.2), input (3, 9) with zeros", nn.LeakyReLU(0.2),
               act_input("leaky_relu_0.2"))
    layer_case("tanh", "nn.Tanh(), input (3, 9)", nn.Tanh(), act_input("tanh"))
    seed_for("sigmoid")
    xs = randn(3, 9, scale=3.0)
    xs[0, 0], xs[0, 1] = 40.0, -40.0  # saturated ends
    layer_case("sigmoid", "nn.Sigmoid(), input (3, 9) including +-40", nn.Sigmoid(), xs)

    # Conv1d
    seed_for("conv1d_zeros")
    layer_case("conv1d_zeros", "nn.Conv1d(5, 6, 3, padding=1), input (3, 5, 12)", nn.Conv1d(5, 6, 3, padding=1),
               randn(3, 5, 12))
    seed_for("conv1d_reflect")
    layer_case("conv1d_reflect", "nn.Conv1d(5, 6, 5, padding=2, padding_mode='reflect'), input (3, 5, 11)",
               nn.Conv1d(5, 6, 5, padding=2, padding_mode="reflect"), randn(3, 5, 11))
    seed_for("conv1d_stride2")
    layer_case("conv1d_stride2", "nn.Conv1d(4, 6, 4, stride=2, padding=1), input (3, 4, 13)",
               nn.Conv1d(4, 6, 4, stride=2, padding=1), randn(3, 4, 13))
    seed_for("conv1d_k7")
    layer_case("conv1d_k7", "nn.Conv1d(5, 7, 7) (no padding), input (2, 5, 16)", nn.Conv1d(5, 7, 7),
               randn(2, 5, 16))
    seed_for("conv1d_nobias")
    layer_case("conv1d_nobias", "nn.Conv1d(4, 5, 3, padding=1, bias=False), input (3, 4, 10)",
               nn.Conv1d(4, 5, 3, padding=1, bias=False), randn(3, 4, 10))

    # padding, pooling, upsampling
    seed_for("reflection_pad1d")
    layer_case("reflection_pad1d", "nn.ReflectionPad1d(3), input (3, 4, 10)", nn.ReflectionPad1d(3),
               randn(3, 4, 10))
    seed_for("reflection_pad1d_2_1")
    layer_case("reflection_pad1d_2_1", "nn.ReflectionPad1d((2, 1)), input (3, 4, 9)", nn.ReflectionPad1d((2, 1)),
               randn(3, 4, 9))
    seed_for("avg_pool1d")
    layer_case("avg_pool1d", "nn.AvgPool1d(2) (stride 2), input (3, 4, 11): odd length drops the last column",
               nn.AvgPool1d(2), randn(3, 4, 11))
    seed_for("avg_pool1d_pad")
    layer_case("avg_pool1d_pad", "nn.AvgPool1d(3, stride=2, padding=1) (count_include_pad), input (3, 4, 12)",
               nn.AvgPool1d(3, stride=2, padding=1), randn(3, 4, 12))
    seed_for("upsample_by2")
    layer_case("upsample_by2", "nn.Upsample(scale_factor=2, mode='nearest'), input (3, 4, 10)",
               nn.Upsample(scale_factor=2, mode="nearest"), randn(3, 4, 10))
    seed_for("upsample_to25")
    layer_case("upsample_to25", "nn.Upsample(size=25, mode='nearest'), input (2, 3, 40) -> (2, 3, 25)",
               nn.Upsample(size=25, mode="nearest"), randn(2, 3, 40))
    seed_for("upsample_to7")
    layer_case("upsample_to7", "nn.Upsample(size=7, mode='nearest'), input (3, 4, 10) -> (3, 4, 7)",
               nn.Upsample(size=7, mode="nearest"), randn(3, 4, 10))

    # normalisation
    seed_for("layer_norm")
    layer_case("layer_norm", "nn.LayerNorm(8) (eps 1e-5), input (3, 8), random affine", nn.LayerNorm(8),
               randn(3, 8, scale=2.0) + 0.5)
    seed_for("layer_norm_3d")
    layer_case("layer_norm_3d", "nn.LayerNorm(6) over the last dim, input (4, 3, 6)", nn.LayerNorm(6),
               randn(4, 3, 6))
    bn_buffers = ("running_mean", "running_var")

    def batch_norm(name, description, shape, training):
        seed_for(name)
        bn = nn.BatchNorm1d(5)
        with torch.no_grad():
            bn.running_mean.copy_(f32(0.3 * torch.randn(5)))
            bn.running_var.copy_(f32(0.5 + torch.rand(5)))
        layer_case(name, description, bn, randn(*shape, scale=1.5) + 0.7, training=training, buffers=bn_buffers)

    batch_norm("batch_norm_train_2d", "nn.BatchNorm1d(5) training mode (batch statistics, running-stat update "
               "momentum 0.1, unbiased running_var), input (6, 5)", (6, 5), True)
    batch_norm("batch_norm_train_3d", "nn.BatchNorm1d(5) training mode, input (3, 5, 9)", (3, 5, 9), True)
    batch_norm("batch_norm_eval_2d", "nn.BatchNorm1d(5) eval mode (running statistics), input (6, 5)", (6, 5), False)
    batch_norm("batch_norm_eval_3d", "nn.BatchNorm1d(5) eval mode, input (3, 5, 9)", (3, 5, 9), False)

    seed_for("dropout_eval")
    layer_case("dropout_eval", "nn.Dropout(0.2) in eval mode (identity), input (3, 7)", nn.Dropout(0.2),
               randn(3, 7))
    seed_for("dropout_p0_train")
    layer_case("dropout_p0_train", "nn.Dropout(0.0) in training mode (identity), input (3, 7)", nn.Dropout(0.0),
               randn(3, 7), training=True)


# ---- recurrent ------------------------------------------------------------------------------------------------------

def recurrent(name, cls, with_state):
    In, H, T, B = 5, 6, 6, 3
    kind = "LSTM" if cls is nn.LSTM else "GRU"
    if with_state:
        desc = (f"nn.{kind}({In}, {H}), input (T={T}, B={B}, {In}) time-major, initial state h0"
                + (", c0" if kind == "LSTM" else "") + " (B, H) given; loss = sum(output*grad_output) + "
                "sum(hT*grad_hT)" + (" + sum(cT*grad_cT)" if kind == "LSTM" else "")
                + "; grad_h0" + (", grad_c0" if kind == "LSTM" else "") + " are gradients to the initial state")
    else:
        desc = f"nn.{kind}({In}, {H}), input (T={T}, B={B}, {In}), zero initial state, loss = sum(output*grad_output)"
    c = Case(name, desc)
    rnn = cls(In, H)
    round_parameters(rnn)
    x = randn(T, B, In).requires_grad_(True)
    c.save("input", x)
    c.params(rnn)
    lstm = kind == "LSTM"
    if with_state:
        h0 = randn(B, H, scale=0.5).requires_grad_(True)
        c.save("h0", h0)
        if lstm:
            c0 = randn(B, H, scale=0.5).requires_grad_(True)
            c.save("c0", c0)
            y, (hT, cT) = rnn(x, (h0.unsqueeze(0), c0.unsqueeze(0)))
        else:
            y, hT = rnn(x, h0.unsqueeze(0))
    else:
        y, state = rnn(x)
        hT = state[0] if lstm else state
        cT = state[1] if lstm else None
    gy = randn(*y.shape)
    loss = (y * gy).sum()
    c.save("grad_output", gy)
    c.save("output", y)
    if with_state:
        ghT = randn(B, H)
        loss = loss + (hT[0] * ghT).sum()
        c.save("grad_hT", ghT)
        if lstm:
            gcT = randn(B, H)
            loss = loss + (cT[0] * gcT).sum()
            c.save("grad_cT", gcT)
    loss.backward()
    c.save("hT", hT[0])
    if lstm:
        c.save("cT", cT[0])
    c.save("grad_input", x.grad)
    if with_state:
        c.save("grad_h0", h0.grad)
        if lstm:
            c.save("grad_c0", c0.grad)
    c.grads(rnn)
    c.done()


# ---- composites -----------------------------------------------------------------------------------------------------

class ResBlock(nn.Module):
    """FreeMo's ResBlock(in, f) with the kit's state_dict names (body.0/2/4, shortcut.0)."""

    def __init__(self, n_in, f):
        super().__init__()
        self.body = nn.Sequential(nn.Linear(n_in, f // 2), nn.ReLU(), nn.Linear(f // 2, f // 2), nn.ReLU(),
                                  nn.Linear(f // 2, f), nn.ReLU())
        self.shortcut = nn.Sequential(nn.Linear(n_in, f), nn.ReLU())

    def forward(self, x):
        return self.body(x) + self.shortcut(x)


def audio2pose_small():
    """FreeMo's Audio2Pose (paper model G_r, official Oct-2021 nets/audio2pose.py) at small widths as one flat
    nn.Sequential: encoder 3 x [ReflectionPad1d(2), Conv1d(k7), LeakyReLU(0.2), AvgPool1d(2)], channels 4->6->8->8,
    length 40->19->8->3; decoder [Upsample x2, ReflectionPad1d(3), Conv1d(8->8,k7), Dropout(0.2), LeakyReLU(0.2)],
    [Upsample x2, ReflectionPad1d(3), Conv1d(8->6,k7), Dropout(0.2), LeakyReLU(0.2)],
    [Upsample(size=25), ReflectionPad1d(3), Conv1d(6->5,k7)] -> (B, 5, 25). Evaluated in eval mode."""
    enc = []
    for cin, cout in ((4, 6), (6, 8), (8, 8)):
        enc += [nn.ReflectionPad1d(2), nn.Conv1d(cin, cout, 7), nn.LeakyReLU(0.2), nn.AvgPool1d(2, 2)]
    dec = [nn.Upsample(scale_factor=2, mode="nearest"), nn.ReflectionPad1d(3), nn.Conv1d(8, 8, 7), nn.Dropout(0.2),
           nn.LeakyReLU(0.2),
           nn.Upsample(scale_factor=2, mode="nearest"), nn.ReflectionPad1d(3), nn.Conv1d(8, 6, 7), nn.Dropout(0.2),
           nn.LeakyReLU(0.2),
           nn.Upsample(size=25, mode="nearest"), nn.ReflectionPad1d(3), nn.Conv1d(6, 5, 7)]
    return nn.Sequential(*enc, *dec)


def composites():
    seed_for("resblock")
    layer_case("resblock", "FreeMo ResBlock(6, 8): ReLU(L3 ReLU(L2 ReLU(L1 x))) + ReLU(Ls x), input (3, 6)",
               ResBlock(6, 8), randn(3, 6))
    seed_for("audio2pose_small")
    layer_case("audio2pose_small", audio2pose_small.__doc__.split("\n")[0] + " (see make_goldens.py "
               "audio2pose_small): input (2, 4, 40) -> (2, 5, 25), eval mode", audio2pose_small(), randn(2, 4, 40))


# ---- losses ---------------------------------------------------------------------------------------------------------

def losses():
    c = Case("mse_loss", "F.mse_loss(pred, target) (mean over all elements); grad_pred = d loss / d pred")
    pred, target = randn(3, 7).requires_grad_(True), randn(3, 7)
    loss = F.mse_loss(pred, target)
    loss.backward()
    c.save("pred", pred), c.save("target", target), c.save("loss", loss), c.save("grad_pred", pred.grad)
    c.done()

    c = Case("mse_loss_masked", "F.mse_loss(pred[mask], target[mask]): mean over the elements where mask == 1 "
             "(mask is 0/1, FreeMo's confidence >= 0.01); grad_pred is 0 where mask == 0")
    pred, target = randn(3, 7).requires_grad_(True), randn(3, 7)
    mask = (torch.rand(3, 7) > 0.4).double()
    mask[0, 0], mask[0, 1] = 1.0, 0.0
    m = mask.bool()
    loss = F.mse_loss(pred[m], target[m])
    loss.backward()
    c.save("pred", pred), c.save("target", target), c.save("mask", mask), c.save("loss", loss)
    c.save("grad_pred", pred.grad)
    c.done()

    c = Case("l1_loss", "F.l1_loss(pred, target) (mean of |pred - target|); grad_pred = sign(pred - target) / n")
    pred, target = randn(3, 7).requires_grad_(True), randn(3, 7)
    loss = F.l1_loss(pred, target)
    loss.backward()
    c.save("pred", pred), c.save("target", target), c.save("loss", loss), c.save("grad_pred", pred.grad)
    c.done()

    c = Case("kl_standard_normal", "KL(N(mu, exp(logvar)) || N(0, I)): per sample kl_per_sample = "
             "-0.5 * sum_d(1 + logvar - mu^2 - exp(logvar)), loss = mean over the batch (rows); grads of loss")
    mu = randn(4, 6, scale=0.7).requires_grad_(True)
    logvar = randn(4, 6, scale=0.5).requires_grad_(True)
    per_sample = -0.5 * torch.sum(1 + logvar - mu.pow(2) - logvar.exp(), dim=1)
    loss = per_sample.mean()
    loss.backward()
    c.save("mu", mu), c.save("logvar", logvar), c.save("kl_per_sample", per_sample), c.save("loss", loss)
    c.save("grad_mu", mu.grad), c.save("grad_logvar", logvar.grad)
    c.done()

    c = Case("reparameterize", "z = mu + exp(0.5 * logvar) * eps with a given eps; loss = sum(z * grad_z); "
             "grad_mu, grad_logvar are its gradients")
    mu = randn(4, 6, scale=0.7).requires_grad_(True)
    logvar = randn(4, 6, scale=0.5).requires_grad_(True)
    eps = randn(4, 6)
    z = mu + torch.exp(0.5 * logvar) * eps
    gz = randn(4, 6)
    (z * gz).sum().backward()
    c.save("mu", mu), c.save("logvar", logvar), c.save("eps", eps), c.save("z", z), c.save("grad_z", gz)
    c.save("grad_mu", mu.grad), c.save("grad_logvar", logvar.grad)
    c.done()


# ---- optimisers -----------------------------------------------------------------------------------------------------

def mlp():
    return nn.Sequential(nn.Linear(6, 8), nn.Tanh(), nn.Linear(8, 3))


def optimiser_case(name, description, make_opt, max_norm, steps=5, adam=True):
    """`steps` training steps of a small MLP on a fixed batch: zero_grad, loss = mse_loss(net(x), target),
    backward, clip_grad_norm_(max_norm) (None: no clipping), optimiser step. Per step k (1-based):
    step<k>.loss, step<k>.grad.<name> (raw), step<k>.total_norm, step<k>.clipped_grad.<name>,
    step<k>.param.<name> (after the step) and for Adam step<k>.exp_avg.<name>, step<k>.exp_avg_sq.<name>
    (and step<k>.max_exp_avg_sq.<name> with amsgrad)."""
    c = Case(name, description)
    net = mlp()
    round_parameters(net)
    x, target = randn(5, 6), randn(5, 3)
    c.save("input", x), c.save("target", target)
    c.params(net)
    opt = make_opt(net.parameters())
    names = [n for n, _ in net.named_parameters()]
    for k in range(1, steps + 1):
        opt.zero_grad()
        loss = F.mse_loss(net(x), target)
        loss.backward()
        c.save(f"step{k}.loss", loss)
        for n, p in net.named_parameters():
            c.save(f"step{k}.grad.{n}", p.grad)
        if max_norm is not None:
            total = torch.nn.utils.clip_grad_norm_(net.parameters(), max_norm)
            assert total > max_norm, (name, k, float(total), max_norm)  # the clip must act at every step
            c.save(f"step{k}.total_norm", total)
            for n, p in net.named_parameters():
                c.save(f"step{k}.clipped_grad.{n}", p.grad)
        opt.step()
        for n, p in zip(names, net.parameters()):
            c.save(f"step{k}.param.{n}", p)
            st = opt.state[p]
            keys = ("exp_avg", "exp_avg_sq", "max_exp_avg_sq") if adam else ("momentum_buffer",)
            for key in keys:
                if key in st and st[key] is not None:
                    c.save(f"step{k}.{key}.{n}", st[key])
    c.done()


def optimisers():
    optimiser_case("adam_clip", "5 steps of torch.optim.Adam(lr=0.01, betas=(0.9, 0.999), eps=1e-8) with "
                   "clip_grad_norm_(max_norm=0.05, norm_type=2) on MLP Linear(6,8)-Tanh-Linear(8,3), "
                   "mse_loss(net(input), target)",
                   lambda p: torch.optim.Adam(p, lr=0.01), max_norm=0.05)
    optimiser_case("adam_amsgrad_wd", "5 steps of torch.optim.Adam(lr=0.02, betas=(0.8, 0.99), eps=1e-6, "
                   "weight_decay=0.05 (L2 added to the gradient), amsgrad=True), no clipping, same MLP",
                   lambda p: torch.optim.Adam(p, lr=0.02, betas=(0.8, 0.99), eps=1e-6, weight_decay=0.05,
                                              amsgrad=True), max_norm=None)
    optimiser_case("sgd_momentum", "5 steps of torch.optim.SGD(lr=0.1, momentum=0.9) (dampening 0, no "
                   "Nesterov) with clip_grad_norm_(max_norm=0.05), same MLP",
                   lambda p: torch.optim.SGD(p, lr=0.1, momentum=0.9), max_norm=0.05, adam=False)

    # clip_grad_norm_ alone, several norm types, on a flat gradient vector
    c = Case("clip_grad_norm", "torch.nn.utils.clip_grad_norm_ on one flat gradient vector grad (20,): "
             "<tag>.clipped = result, <tag>.total_norm = returned norm, for tag l2 (max_norm 1.0, norm_type 2), "
             "l1 (max_norm 2.0, norm_type 1), inf (max_norm 0.5, norm_type inf), noclip (max_norm 100, norm_type 2)")
    g = randn(20)
    c.save("grad", g)
    for tag, max_norm, norm_type in (("l2", 1.0, 2.0), ("l1", 2.0, 1.0), ("inf", 0.5, float("inf")),
                                     ("noclip", 100.0, 2.0)):
        p = torch.zeros(20, requires_grad=True)
        p.grad = g.clone()
        total = torch.nn.utils.clip_grad_norm_([p], max_norm, norm_type=norm_type)
        c.save(f"{tag}.clipped", p.grad)
        c.save(f"{tag}.total_norm", total)
    c.done()


# ---- main -----------------------------------------------------------------------------------------------------------

def main():
    # Only this script's cases are replaced: tests/golden also holds goldens of other reference scripts (mfcc/,
    # auto_label/). Cases listed in the previous MANIFEST.txt are removed first, so a dropped case leaves nothing.
    manifest = os.path.join(GOLDEN, "MANIFEST.txt")
    if os.path.exists(manifest):
        with open(manifest) as f:
            for line in f:
                if line.startswith("[") and line.rstrip().endswith("]"):
                    old = os.path.join(GOLDEN, line.strip()[1:-1])
                    if os.path.isdir(old):
                        shutil.rmtree(old)
    os.makedirs(GOLDEN, exist_ok=True)
    layers()
    recurrent("lstm_state", nn.LSTM, with_state=True)
    recurrent("lstm_zero_state", nn.LSTM, with_state=False)
    recurrent("gru_state", nn.GRU, with_state=True)
    recurrent("gru_zero_state", nn.GRU, with_state=False)
    composites()
    losses()
    optimisers()
    with open(os.path.join(GOLDEN, "MANIFEST.txt"), "w") as f:
        f.write("# freemo PyTorch parity goldens. Generated by: /usr/bin/python3 tests/reference/make_goldens.py\n")
        f.write(f"# torch {torch.__version__}, numpy {np.__version__}; float64, C order, scalars as shape (1,)\n")
        f.write("# Do not edit by hand; see tests/reference/README.md.\n")
        for name, desc, files in MANIFEST:
            f.write(f"\n[{name}]\n# {desc}\n")
            for fname, shape in files:
                f.write(f"{fname} {tuple(shape)}\n")


if __name__ == "__main__":
    main()
