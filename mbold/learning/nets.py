"""The networks of appendix A.1, shared by every learned model of the study.

Convolutional encoder (A.1): input 64 x 64 x 6 (an image and a goal image stacked
on channels, values in [0, 1]); four 2-D convolutions with 8, 16, 32, 64 filters,
kernel 4, stride 2; Leaky ReLU after each intermediate convolution (the first
three) and batch norm after the second and third Leaky ReLU. A.1 gives neither the
Leaky ReLU slope (we use 0.2) nor the padding: we pad by 1, so the spatial size
halves exactly (64, 32, 16, 8, 4) and the flattened output has 64 * 4 * 4 = 1024
features.

The authors' release differs where A.1 is silent and in two places where it is
not; both are options here (``encoder(variant="release")``): its fourth
convolution has stride 1 and no padding (64 x 5 x 5 = 1,600 features; A.1 says
stride 2 throughout), batch norm comes before every activation (A.1: after the
second and third), and the convolutions have no biases. The critic's action
enters after its first linear layer in the release (``Twin(join="fc1")``);
images are scaled to [-1, 1] there (``images_to_input(scale="symmetric")``).

MLP stacks: ``n_layers`` linear layers, every one but the last followed by ReLU
then batch norm (A.1's order), the last one linear.

``Twin`` holds two independent critics and runs their MLP heads as batched matrix
products. Its outputs are exactly those of two separate networks; it only saves
the per-layer overhead, which on a CPU is a large share of a small network's cost.
"""
from __future__ import annotations

import math

import torch
from torch import nn

from mbold.core import settings

ENCODER_CHANNELS = (8, 16, 32, 64)
FEATURES = 64 * 4 * 4  # the encoder's output size for a 64 x 64 input
ENCODERS = {"appendix": FEATURES, "release": 64 * 5 * 5}  # variant -> flattened features


def encoder(in_channels: int = 6, variant: str = "appendix") -> nn.Sequential:
    """A.1's convolutional encoder, or the release's variant (module docstring)."""
    if variant not in ENCODERS:
        raise ValueError(f"encoder: variant must be one of {sorted(ENCODERS)}, got {variant!r}")
    layers, c, last = [], in_channels, len(ENCODER_CHANNELS) - 1
    for i, out in enumerate(ENCODER_CHANNELS):
        if variant == "appendix":
            layers.append(nn.Conv2d(c, out, 4, 2, 1))
            if i < last:
                layers.append(nn.LeakyReLU(0.2))
                if i in (1, 2):
                    layers.append(nn.BatchNorm2d(out))
        else:
            layers.append(nn.Conv2d(c, out, 4, 1 if i == last else 2, 0 if i == last else 1, bias=False))
            if i < last:
                layers += [nn.BatchNorm2d(out), nn.LeakyReLU(0.2)]
        c = out
    layers.append(nn.Flatten())
    return nn.Sequential(*layers)


def mlp(in_features: int, out_features: int, n_layers: int, width: int = 128) -> nn.Sequential:
    """``n_layers`` linear layers; ReLU then batch norm between them (A.1)."""
    layers, f = [], in_features
    for _ in range(n_layers - 1):
        layers += [nn.Linear(f, width), nn.ReLU(), nn.BatchNorm1d(width)]
        f = width
    layers.append(nn.Linear(f, out_features))
    return nn.Sequential(*layers)


def images_to_input(obs: torch.Tensor, goal: torch.Tensor, scale: str = "unit") -> torch.Tensor:
    """(B, 64, 64, 3) uint8 image and goal -> (B, 6, 64, 64) float in [0, 1]
    (``scale="unit"``) or [-1, 1] (``"symmetric"``, the release's). Under autocast
    the result is in autocast's dtype, made once rather than by every convolution
    that reads it."""
    if scale not in settings.IMAGE_RANGES:
        raise ValueError(f"images_to_input: scale must be one of {settings.IMAGE_RANGES}, got {scale!r}")
    x = torch.cat([obs, goal], dim=-1).permute(0, 3, 1, 2)
    device = x.device.type
    x = x.to(torch.get_autocast_dtype(device) if torch.is_autocast_enabled(device) else torch.float32)
    return x.mul_(2.0 / 255.0).sub_(1.0) if scale == "symmetric" else x.div_(255.0)


class Critic(nn.Module):
    """Q(s, a, g) of A.1: the encoder of the (s, g) image pair, then 6 linear
    layers of 128 units ending in one value.

    A.1 does not say where the action enters. We concatenate it to the encoder's
    flattened features, before the first linear layer, so that one encoding serves
    any number of actions (``head``)."""

    def __init__(self, action_dim: int = 4, n_layers: int = 6, width: int = 128):
        super().__init__()
        self.encoder = encoder()
        self.head_net = mlp(FEATURES + action_dim, 1, n_layers, width)

    def encode(self, x: torch.Tensor) -> torch.Tensor:
        return self.encoder(x)

    def head(self, features: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return self.head_net(torch.cat([features, action], -1)).squeeze(-1)

    def forward(self, x, action):
        return self.head(self.encode(x), action)


class Actor(nn.Module):
    """pi(s, g) of A.1: the encoder, a 10-layer MLP of 128 units, tanh on 4 outputs."""

    def __init__(self, action_dim: int = 4, n_layers: int = 10, width: int = 128,
                 encoder_variant: str = "appendix"):
        super().__init__()
        self.encoder = encoder(variant=encoder_variant)
        self.mlp = mlp(ENCODERS[encoder_variant], action_dim, n_layers, width)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.mlp(self.encoder(x)))


class TwinLinear(nn.Module):
    """Two independent linear layers applied to a (2, N, in) stack. With
    ``float32=True`` the layer computes in float32 under autocast too (a critic's
    output layer: Q-values of about 5 to 10 that differ by a few hundredths between
    distances would be lost to bfloat16's 8-bit mantissa)."""

    def __init__(self, in_features: int, out_features: int, float32: bool = False):
        super().__init__()
        self.float32 = float32
        self.weight = nn.Parameter(torch.empty(2, in_features, out_features))
        self.bias = nn.Parameter(torch.empty(2, 1, out_features))
        bound = 1 / math.sqrt(in_features)  # nn.Linear's default initialisation
        nn.init.uniform_(self.weight, -bound, bound)
        nn.init.uniform_(self.bias, -bound, bound)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if self.float32 and torch.is_autocast_enabled(x.device.type):
            with torch.autocast(x.device.type, enabled=False):
                return torch.baddbmm(self.bias, x.float(), self.weight)
        return torch.baddbmm(self.bias, x, self.weight)


class TwinBatchNorm(nn.BatchNorm1d):
    """Batch norm of two stacked networks: statistics per network and feature."""

    def __init__(self, width: int):
        super().__init__(2 * width)
        self.width = width

    def forward(self, x: torch.Tensor) -> torch.Tensor:  # x: (2, N, width)
        n = x.shape[1]
        y = super().forward(x.permute(1, 0, 2).reshape(n, 2 * self.width))
        return y.reshape(n, 2, self.width).permute(1, 0, 2)


class Twin(nn.Module):
    """Two independent critics of ``Critic``'s architecture, evaluated together: the
    encoders one after the other (a grouped convolution is slower on a CPU), the
    MLP heads as one batched stack.

    ``encode(x)`` returns (2, B, F) features, ``head(features, actions)`` takes
    actions of shape (B, A) or (2, B, A) and returns (2, B) Q-values, or (2, B,
    outputs) with ``outputs`` > 1 (a distributional critic's logits). ``join``
    says where the action enters: with the encoder's ``"features"``, or after the
    first linear layer (``"fc1"``, joined to its 128 features, as in the release)."""

    def __init__(self, action_dim: int = 4, n_layers: int = 6, width: int = 128, join: str = "features",
                 encoder_variant: str = "appendix", outputs: int = 1):
        super().__init__()
        if join not in settings.ACTION_JOINS:
            raise ValueError(f"Twin: join must be one of {settings.ACTION_JOINS}, got {join!r}")
        self.join, self.outputs = join, outputs
        self.encoders = nn.ModuleList([encoder(variant=encoder_variant), encoder(variant=encoder_variant)])
        layers, f = [], ENCODERS[encoder_variant]
        if join == "fc1":
            self.first = nn.Sequential(TwinLinear(f, width), nn.ReLU(), TwinBatchNorm(width))
            f, n_layers = width, n_layers - 1
        f += action_dim
        for _ in range(n_layers - 1):
            layers += [TwinLinear(f, width), nn.ReLU(), TwinBatchNorm(width)]
            f = width
        layers.append(TwinLinear(f, outputs, float32=True))
        self.head_net = nn.Sequential(*layers)

    def encode(self, x: torch.Tensor) -> torch.Tensor:
        """(2, B, F) features of both critics: the encoders' output, and with
        ``join="fc1"`` the first linear layer's too (it does not see the action)."""
        feats = torch.stack([e(x) for e in self.encoders])
        return self.first(feats) if self.join == "fc1" else feats

    def encode_first(self, x: torch.Tensor) -> torch.Tensor:
        """Features for the first critic alone: ``head(encode_first(x), a)[0]`` is
        ``head(encode(x), a)[0]`` with one encoder run instead of two (row 1 holds
        the second critic's layers applied to the first's features, no value of
        either critic)."""
        f = self.encoders[0](x)
        f = f.expand(2, *f.shape)
        return self.first(f) if self.join == "fc1" else f

    def head(self, features: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        if action.dim() == 2:
            action = action.expand(2, *action.shape)
        out = self.head_net(torch.cat([features, action], -1))
        return out.squeeze(-1) if self.outputs == 1 else out

    def forward(self, x, action):
        return self.head(self.encode(x), action)

    @torch.no_grad()
    def load_critics(self, critics) -> None:
        """Copy the weights of two ``Critic`` networks into this stack (``join="features"``)."""
        if self.join != "features":
            raise ValueError("Twin.load_critics: Critic networks join the action with the features")
        for k, c in enumerate(critics):
            self.encoders[k].load_state_dict(c.encoder.state_dict())
            lins = [m for m in self.head_net if isinstance(m, TwinLinear)]
            tbns = [m for m in self.head_net if isinstance(m, TwinBatchNorm)]
            for mine, theirs in zip(lins, [m for m in c.head_net if isinstance(m, nn.Linear)]):
                mine.weight[k] = theirs.weight.T
                mine.bias[k, 0] = theirs.bias
            for mine, theirs in zip(tbns, [m for m in c.head_net if isinstance(m, nn.BatchNorm1d)]):
                w = mine.width
                for name in ("weight", "bias", "running_mean", "running_var"):
                    getattr(mine, name)[k * w:(k + 1) * w] = getattr(theirs, name)


def polyak(target: nn.Module, source: nn.Module, rho: float) -> None:
    """target <- rho * target + (1 - rho) * source, parameters and batch-norm statistics."""
    with torch.no_grad():
        t = list(target.parameters()) + [b for b in target.buffers() if b.dtype.is_floating_point]
        s = list(source.parameters()) + [b for b in source.buffers() if b.dtype.is_floating_point]
        torch._foreach_lerp_(t, s, 1.0 - rho)
