"""A.2: the action-conditioned video prediction model MBOLD plans with.

A deterministic convolutional-LSTM encoder-decoder of the CDNA / SAVP family
(Finn et al. 2016; Lee et al. 2018). At each step it reads the previous frame
x_{t-1} and the action a_{t-1} and composes the next frame from candidates:

    x_t = m_0 * warp(x_{t-1}, flow) + sum_k m_k * (K_k conv x_{t-1}) + m_{K+1} * x_first,

where ``flow`` is a predicted per-pixel displacement, K_1..K_K are predicted
normalised 5 x 5 CDNA kernels, x_first is the first context frame and the masks
m are a per-pixel softmax. The recurrent state lives in two conv-LSTMs (at 16 x 16
and at 8 x 8, where the tiled action joins, or with ``actions_at="every_layer"``
the input of every layer after the first); transposed convolutions with skip
connections decode to 32 x 32, where one convolution predicts the flow and the
masks, upsampled bilinearly to 64 x 64 (a full-resolution decoder layer would cost
the most of any layer for little: flow and masks are smooth); the kernels come
from the 8 x 8 state. ``width`` scales every layer: the paper preset
uses the release's size, the cpu preset a smaller one.

Training (reference notes): windows of 15 frames, 2 context frames and 13
predicted, L1 loss on the predicted frames, batch 16, Adam 1e-3, scheduled
sampling: while training, each sample feeds its model the true previous frame
with probability k / (k + exp(i / k)) at update i (Bengio et al. 2015's inverse
sigmoid), its own prediction otherwise.
"""
from __future__ import annotations

import copy
import hashlib
import math
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from mbold.core import settings
from mbold.learning import compute, train

HORIZON = 13  # Table 3: the planning horizon, the frames the model predicts (CEMConfig's horizon reads it)

WINDOW = 15  # frames per training window: 2 context + 13 predicted
ACTIONS_AT = ("bottleneck", "every_layer")  # VideoConfig.actions_at


@dataclass
class VideoConfig(train.Schedule):
    """The video model and its training (reference notes, A.2)."""

    width: int = settings.count(32)  # channels of the first layer; deeper layers have 2x and 4x
    cdna_kernels: int = settings.natural(4)  # CDNA-transformed copies of the previous frame
    kernel_size: int = settings.count(5)  # CDNA kernel size
    context: int = settings.count(2)  # context frames
    horizon: int = settings.count(HORIZON)  # predicted frames: Table 3's planning horizon
    lr: float = settings.positive(1e-3)  # Adam
    batch_size: int = settings.count(16)  # training windows per update
    iterations: int = settings.count(110_000)  # updates (the release: about 110k-200k)
    sampling_k: float = settings.positive(2000.0)  # scheduled sampling: P(true frame) = k / (k + exp(i / k))
    validate_every: int = settings.natural(500)  # updates between rows of the closed-loop validation curve (0: none; a multiple of log_every)
    validate_windows: int = settings.count(32)  # validation windows that curve predicts, the same ones each time
    actions_at: str = settings.one_of(ACTIONS_AT, "bottleneck")  # where the action enters: the 8 x 8 ConvLSTM only, or "every_layer" after the first

    def __post_init__(self):
        settings.check(self)
        if self.validate_every % self.log_every:
            raise ValueError(f"VideoConfig.validate_every ({self.validate_every}) must be a multiple of "
                             f"log_every ({self.log_every})")


class ConvLSTM(nn.Module):
    def __init__(self, cin: int, ch: int, k: int = 3):
        super().__init__()
        self.ch = ch
        self.conv = nn.Conv2d(cin + ch, 4 * ch, k, padding=k // 2)
        self.norm = nn.GroupNorm(4, 4 * ch)

    def forward(self, x, state):
        if state is None:
            z = x.new_zeros(x.shape[0], self.ch, *x.shape[2:])
            state = (z, z)
        h, c = state
        i, f, o, g = self.norm(self.conv(torch.cat([x, h], 1))).chunk(4, 1)
        c = torch.sigmoid(f) * c + torch.sigmoid(i) * torch.tanh(g)
        h = torch.sigmoid(o) * torch.tanh(c)
        return h, (h, c)


def _tile(h: torch.Tensor, a: torch.Tensor | None) -> torch.Tensor:
    """``h`` (B, C, H, W) with the action ``a`` (B, A) tiled over it as A more channels
    (``h`` itself where ``a`` is None)."""
    return h if a is None else torch.cat([h, a[:, :, None, None].expand(-1, -1, *h.shape[2:])], 1)


def _grid(size: int, device) -> torch.Tensor:
    r = torch.linspace(-1.0, 1.0, size, device=device)
    yy, xx = torch.meshgrid(r, r, indexing="ij")
    return torch.stack([xx, yy], -1)  # (H, W, 2) in grid_sample's (x, y) order


class VideoModel(nn.Module):
    """One step: ``step(frame, action, first, state) -> (next_frame, state)``;
    frames are (B, 3, 64, 64) floats in [0, 1]."""

    def __init__(self, cfg: VideoConfig, action_dim: int = 4):
        super().__init__()
        w, self.cfg = cfg.width, cfg
        a = action_dim if cfg.actions_at == "every_layer" else 0  # action channels of the layers after e1
        self.e1 = nn.Conv2d(3, w, 4, 2, 1)  # 32 x 32
        self.e2 = nn.Conv2d(w + a, 2 * w, 4, 2, 1)  # 16 x 16
        self.l2 = ConvLSTM(2 * w + a, 2 * w)
        self.e3 = nn.Conv2d(2 * w + a, 4 * w, 4, 2, 1)  # 8 x 8
        self.l3 = ConvLSTM(4 * w + action_dim, 4 * w)
        self.d2 = nn.ConvTranspose2d(4 * w + a, 2 * w, 4, 2, 1)  # 16 x 16
        self.d1 = nn.ConvTranspose2d(4 * w + a, w, 4, 2, 1)  # 32 x 32 (after the 16 x 16 skip)
        k, n = cfg.kernel_size, cfg.cdna_kernels
        # flow (2) and mask logits (n + 2) at 32 x 32 (after the 32 x 32 skip), upsampled
        self.head = nn.Conv2d(2 * w + a, 2 + n + 2, 3, padding=1)
        self.kernels = nn.Linear(4 * w * 8 * 8, n * k * k) if n else None
        with torch.no_grad():
            self.head.weight[:2].zero_()  # start from zero flow
            self.head.bias[:2].zero_()

    def step(self, frame, action, first, state=None):
        s2, s3 = state if state is not None else (None, None)
        dt = self.e1.weight.dtype  # the network's dtype; the frames stay float32
        act = action.to(dt)
        a = act if self.cfg.actions_at == "every_layer" else None  # the action of every layer but l3's
        h1 = F.relu(self.e1(frame.to(dt)))
        h2, s2 = self.l2(_tile(F.relu(self.e2(_tile(h1, a))), a), s2)
        h3 = F.relu(self.e3(_tile(h2, a)))
        h3, s3 = self.l3(_tile(h3, act), s3)
        u2 = F.relu(self.d2(_tile(h3, a)))
        u1 = F.relu(self.d1(_tile(torch.cat([u2, h2], 1), a)))
        b, _, hgt, wid = frame.shape
        # flow (bounded, in pixels) and mask weights at 32 x 32, upsampled bilinearly: an
        # interpolation of softmax weights is still non-negative and sums to 1. Channels-last
        # is the fast layout for this few-channel convolution and the upsampling, and gives
        # the flow's (x, y) pairs contiguous.
        h = self.head(_tile(torch.cat([u1, h1], 1), a).contiguous(memory_format=torch.channels_last)).float()
        low = torch.cat([torch.tanh(h)[:, :2] * (8.0 * 2.0 / wid), F.softmax(h[:, 2:], 1)], 1)
        out = F.interpolate(low.contiguous(memory_format=torch.channels_last), size=(hgt, wid),
                            mode="bilinear", align_corners=False)
        grid = _grid(wid, frame.device) + out[:, :2].permute(0, 2, 3, 1)
        masks = out[:, 2:, None].contiguous()  # (B, n + 2, 1, H, W)
        # candidate 1: the previous frame warped by the flow
        warped = F.grid_sample(frame, grid, padding_mode="border", align_corners=True)
        k, n = self.cfg.kernel_size, self.cfg.cdna_kernels
        if not n:  # two candidates: the composite is a per-pixel interpolation between them
            return torch.lerp(first, warped, masks[:, 0]), (s2, s3)
        # candidates 2..n+1: CDNA kernels, normalised, applied to the previous frame; n+2: the
        # first context frame; the composite, without stacking the candidates
        kern = F.softmax(self.kernels(h3.flatten(1)).float().view(b, n, k * k), -1).view(b, 1, n, k, k)
        weight = kern.expand(b, 3, n, k, k).reshape(b * 3 * n, 1, k, k)
        cdna = F.conv2d(frame.reshape(1, b * 3, hgt, wid), weight, padding=k // 2, groups=b * 3)
        cdna = cdna.view(b, 3, n, hgt, wid).transpose(1, 2)
        mixed = masks[:, 0] * warped + masks[:, -1] * first + (masks[:, 1:-1] * cdna).sum(1)
        return mixed, (s2, s3)

    def rollout(self, frames, actions, true_prob: float = 0.0, generator=None):
        """Predict frames 1..T of windows ``frames`` (B, T + 1, 3, H, W) given actions
        (B, T, A). The first ``context`` frames are always the true ones; afterwards
        each sample sees the true previous frame with probability ``true_prob``."""
        c = self.cfg.context
        first, state, prev, out = frames[:, 0], None, frames[:, 0], []
        for t in range(actions.shape[1]):
            if t >= c and true_prob > 0:
                keep = torch.rand(len(prev), 1, 1, 1, device=prev.device, generator=generator) < true_prob
                prev = torch.where(keep, frames[:, t], prev)
            elif t < c:
                prev = frames[:, t]
            pred, state = self.step(prev, actions[:, t], first, state)
            out.append(pred)
            prev = pred
        return torch.stack(out, 1)


def to_float(frames_uint8: torch.Tensor) -> torch.Tensor:
    """(..., H, W, 3) uint8 -> (..., 3, H, W) float in [0, 1]."""
    return frames_uint8.movedim(-1, -3).float().div_(255.0)


def to_uint8(frames: torch.Tensor) -> torch.Tensor:
    return frames.clamp(0, 1).mul(255.0).round_().to(torch.uint8).movedim(-3, -1)


class VideoLearner:
    """Trains a ``VideoModel`` with ``mbold.learning.train.loop`` and predicts with it.

    Training's forward pass runs under ``cfg.precision`` (bfloat16 autocast where the
    hardware has it), ``evaluate_prediction`` in float32. ``predict`` (the planner's
    imagination) runs a copy of the network in ``inference_dtype``, bfloat16 by default
    where the hardware has it: the frames are composed in float32 and returned as 8-bit
    images (``benchmarks/plan.py`` measures how far they are from float32's)."""

    def __init__(self, cfg: VideoConfig | None = None, device=None, inference_dtype=None):
        self.cfg = cfg or VideoConfig()
        self.device = torch.device(device or "cpu")
        self.model = VideoModel(self.cfg).to(self.device)
        self.opt = torch.optim.Adam(self.model.parameters(), lr=self.cfg.lr, fused=True)
        self.updates = 0
        self.inference_dtype = inference_dtype or compute.fast_dtype(self.device)
        self._inference_model = None  # the copy predict runs, made when first needed

    def inference_model(self) -> VideoModel:
        if self.inference_dtype == torch.float32:
            return self.model.eval()
        if self._inference_model is None:
            self._inference_model = copy.deepcopy(self.model).to(self.inference_dtype).eval()
        return self._inference_model

    def true_prob(self) -> float:
        k = self.cfg.sampling_k
        return k / (k + math.exp(min(self.updates / k, 700.0)))

    def loss(self, frames, actions, true_prob: float):
        """L1 over the predicted (post-context) frames of a window."""
        pred = self.model.rollout(frames, actions, true_prob)
        c = self.cfg.context
        return (pred[:, c - 1:] - frames[:, c:]).abs().mean()

    def update(self, batch: dict) -> dict:
        frames = to_float(torch.as_tensor(batch["images"], device=self.device))
        actions = torch.as_tensor(batch["actions"], device=self.device)
        p = self.true_prob()
        self.model.train()
        with compute.autocast(self.cfg.precision, self.device):
            loss = self.loss(frames, actions, p)
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        self.opt.step()
        self.updates += 1
        self._inference_model = None
        return {"video/l1": loss.item(), "video/true_frame_prob": p}

    def checkpoint(self) -> dict:
        return {"model": self.model.state_dict(), "opt": self.opt.state_dict(), "updates": self.updates}

    def restore(self, ckpt: dict) -> None:
        self.model.load_state_dict(ckpt["model"])
        self.opt.load_state_dict(ckpt["opt"])
        self.updates = ckpt["updates"]
        self._inference_model = None

    def eval(self):
        self.model.eval()
        return self

    def weights(self) -> dict:
        """What the planner reads: the video model's parameters and buffers."""
        return self.model.state_dict()

    def load_weights(self, weights: dict) -> None:
        self.model.load_state_dict(weights)
        self._inference_model = None

    @torch.no_grad()
    def predict(self, context, context_actions, actions, final_only: bool = False) -> torch.Tensor:
        """Imagine the frames that ``actions`` (N, H, A) lead to from ``context``
        (C, 64, 64, 3) uint8, the last C real frames, shared by all N samples, with
        the C - 1 actions between them; returns (N, H, 64, 64, 3) uint8, or with
        ``final_only`` the (N, 64, 64, 3) final frames. One batched call for every
        sample."""
        model = self.inference_model()
        ctx = to_float(torch.as_tensor(np.asarray(context), device=self.device))
        acts = torch.as_tensor(np.asarray(actions, dtype=np.float32), device=self.device)
        n = len(acts)
        ca = torch.as_tensor(np.asarray(context_actions, dtype=np.float32), device=self.device)
        state = None
        for t in range(len(ctx) - 1):  # read the context once: it is the same for every sample
            _, state = model.step(ctx[t:t + 1], ca[t:t + 1], ctx[:1], state)
        if state is not None:
            state = tuple(tuple(s.expand(n, *s.shape[1:]) for s in layer) for layer in state)
        first, prev = ctx[0].expand(n, -1, -1, -1).contiguous(), ctx[-1].expand(n, -1, -1, -1)
        out = []
        for t in range(acts.shape[1]):
            prev, state = model.step(prev, acts[:, t], first, state)
            if not final_only:
                out.append(prev)
        return to_uint8(prev if final_only else torch.stack(out, 1))

    def imagine(self, context, context_actions, actions) -> torch.Tensor:
        """The planner's view of the model: only the final imagined frames."""
        return self.predict(context, context_actions, actions, final_only=True)


def windows(dataset, split: str, rng: np.random.Generator, n: int) -> dict:
    """``n`` random 15-frame windows (and their 14 actions) of a split's trajectories."""
    traj = rng.choice(dataset.split(split), size=n)
    start = rng.integers(0, dataset.images.shape[1] - WINDOW + 1, size=n)
    idx = start[:, None] + np.arange(WINDOW)
    return {"images": dataset.images[traj[:, None], idx],
            "actions": np.asarray(dataset.actions[traj[:, None], idx[:, :-1]], np.float32)}


@torch.no_grad()
def closed_loop(learner: VideoLearner, w: dict) -> dict:
    """The model's fully closed-loop predictions of windows ``w`` (each frame after the
    context predicted from its own previous prediction, as the planner imagines), in
    float32: their mean L1 and the PSNR of the last predicted frame, as the training
    log's ``val/l1`` and ``val/psnr_last``."""
    frames = to_float(torch.as_tensor(w["images"], device=learner.device))
    actions = torch.as_tensor(w["actions"], device=learner.device)
    learner.model.eval()
    c = learner.cfg.context
    pred = learner.model.rollout(frames, actions)[:, c - 1:].clamp(0, 1)
    true = frames[:, c:]
    return {"val/l1": float((pred - true).abs().mean()), "val/psnr_last": float(psnr(pred[:, -1], true[:, -1]).mean())}


def fit(dataset, cfg: VideoConfig | None = None, seed: int = 0) -> tuple[VideoLearner, object]:
    """The video model of ``cfg`` trained on the train split (or loaded from the cache).
    Every ``cfg.validate_every`` updates the log gains a row of ``closed_loop`` on
    ``cfg.validate_windows`` validation windows drawn once: the training loss cannot say
    how the model predicts from its own frames while scheduled sampling still feeds it
    true ones."""
    cfg = cfg or VideoConfig()
    val: dict = {}  # drawn at the first validation, so that a model loaded from the cache reads none

    def validate(learner) -> dict:
        if not val:
            val.update(windows(dataset, "val", np.random.default_rng(seed), cfg.validate_windows))
        return closed_loop(learner, val)

    return train.train(lambda dev: VideoLearner(cfg, dev), lambda rng: windows(dataset, "train", rng, cfg.batch_size),
                       cfg, dataset, seed, "video", "video", "video",
                       evaluate=validate if cfg.validate_every else None, evaluate_every=cfg.validate_every)


def run_dir(dataset, cfg: VideoConfig, seed: int = 0, make: bool = True):
    """The cache folder of the video model ``fit`` trains for these arguments (with
    ``make=False`` only its path, nothing created)."""
    return train.folder("video", "video", cfg, dataset, seed, __name__, make=make)


def psnr(pred: torch.Tensor, true: torch.Tensor) -> torch.Tensor:
    """Per-frame PSNR (dB) of (..., 3, H, W) images in [0, 1]."""
    mse = ((pred - true) ** 2).flatten(-3).mean(-1)
    return 10.0 * torch.log10(1.0 / mse.clamp_min(1e-10))


def ssim(pred: torch.Tensor, true: torch.Tensor, size: int = 7, sigma: float = 1.5) -> torch.Tensor:
    """Per-frame SSIM (Wang et al. 2004) of (..., 3, H, W) images in [0, 1], with a
    Gaussian window, averaged over pixels and channels."""
    shape = pred.shape
    x, y = pred.reshape(-1, 1, *shape[-2:]), true.reshape(-1, 1, *shape[-2:])
    r = torch.arange(size, dtype=x.dtype, device=x.device) - size // 2
    g = torch.exp(-r ** 2 / (2 * sigma ** 2))
    win = (g[:, None] * g[None, :] / g.sum() ** 2)[None, None]
    blur = lambda z: F.conv2d(z, win)  # noqa: E731
    mx, my = blur(x), blur(y)
    sxx, syy, sxy = blur(x * x) - mx ** 2, blur(y * y) - my ** 2, blur(x * y) - mx * my
    c1, c2 = 0.01 ** 2, 0.03 ** 2
    s = ((2 * mx * my + c1) * (2 * sxy + c2)) / ((mx ** 2 + my ** 2 + c1) * (sxx + syy + c2))
    return s.flatten(1).mean(1).view(*shape[:-3], 3).mean(-1)


@torch.no_grad()
def evaluate_prediction(learner: VideoLearner, dataset, split: str = "val", n: int = 64,
                        seed: int = 0) -> dict:
    """Per predicted step, PSNR and SSIM of the model's open-loop predictions and of
    copying the last context frame, on ``n`` windows of ``split``."""
    w = windows(dataset, split, np.random.default_rng(seed), n)
    frames = to_float(torch.as_tensor(w["images"], device=learner.device))
    actions = torch.as_tensor(w["actions"], device=learner.device)
    learner.model.eval()
    c = learner.cfg.context
    pred8 = to_uint8(learner.model.rollout(frames, actions)[:, c - 1:])  # 8-bit, as the planner sees
    pred, true = to_float(pred8), frames[:, c:]
    copy = frames[:, c - 1:c].expand_as(true)
    return {"psnr": psnr(pred, true).mean(0).cpu().numpy(), "ssim": ssim(pred, true).mean(0).cpu().numpy(),
            "psnr_copy": psnr(copy, true).mean(0).cpu().numpy(),
            "ssim_copy": ssim(copy, true).mean(0).cpu().numpy(),
            "true": w["images"][:4, c:], "predicted": pred8[:4].cpu().numpy()}


def digest(learner: VideoLearner) -> str:
    """The SHA-256 of the model's weights (names and bytes, in ``state_dict`` order):
    which model a run planned with."""
    h = hashlib.sha256()
    for name, value in learner.model.state_dict().items():
        h.update(name.encode())
        h.update(value.detach().cpu().contiguous().reshape(-1).view(torch.uint8).numpy().tobytes())
    return h.hexdigest()


def check_shared(learner: VideoLearner, record: dict) -> None:
    """An error when ``learner`` is not the model the a2 ``record`` planned with (its
    ``video.digest``): with the cache gone, another kind of machine trains another
    model from the same seed, and a run must not mix them."""
    want, have = record["video"].get("digest"), digest(learner)
    if want is not None and have != want:
        task, seed = record["task"], record["seed"]
        raise RuntimeError(f"the video model here (sha256 {have[:12]}) is not the one a2_mpc-{task}-s{seed} planned "
                           f"with (sha256 {want[:12]}, trained on {record['machine']['cpu']}): this machine trained "
                           f"it again from the same seed and got another one; run that a2 again here first "
                           f"(python -m mbold run --preset {record['preset']} --notebook a2_mpc --tasks {task} "
                           f"--seeds {seed} --force)")


def from_record(dataset, record: dict) -> VideoLearner:
    """The video model an a2 record planned with (from the cache; trained if
    missing), checked to be that model (``check_shared``)."""
    learner, _ = fit(dataset, VideoConfig(**record["video"]["config"]), seed=record["video"]["seed"])
    check_shared(learner, record)
    return learner
