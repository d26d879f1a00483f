"""C.1 (and B.1's RIG): a beta-VAE of single frames, and the distance between codes.

Encoder q(z | s): A.1's convolutional encoder of one 64 x 64 frame, then two
linear layers (128 units, ReLU and batch norm between them) giving the mean and
log-variance of a diagonal Gaussian. Decoder p(s | z): two linear layers with
batch norm and ReLU after each (128 units, the second giving the 1,024 features
the transposed convolutions start from), then the encoder's layers inverted as
transposed convolutions, ending in a sigmoid. The loss on frames drawn uniformly
from the dataset (B.1), images in [0, 1]:

    L = (1 / HW) || s - s_hat ||^2 + beta * KL(q(z | s) || N(0, I)).

C.1's distance uses latent size 256 and beta = 1e-5 (``VAEConfig``'s defaults);
RIG (B.1) the same model with latent size 8 and beta = 1e-3. Batch 32 and the
Q-distance's Adam at 3e-4 (C.1: 1,000 epochs in the paper). The planner's cost is
the mean squared difference between the latent means of the final imagined frame
and of the goal image.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from mbold.learning import nets, train
from mbold.core import settings


@dataclass
class VAEConfig(train.Schedule):
    """The beta-VAE of C.1 (RIG, B.1: latent 8, kl_weight 1e-3)."""

    latent: int = settings.count(256)  # C.1
    kl_weight: float = settings.natural(1e-5)  # C.1: beta
    lr: float = settings.positive(3e-4)  # Adam, as the Q-distance (Table 2)
    batch_size: int = settings.count(32)  # C.1
    iterations: int = settings.count(3_125_000)  # C.1: 1,000 epochs

    def __post_init__(self):
        settings.check(self)


def decoder_convs() -> nn.Sequential:
    """A.1's encoder inverted: (B, 1024) features -> (B, 3, 64, 64) in [0, 1]."""
    chans = nets.ENCODER_CHANNELS[::-1] + (3,)  # 64, 32, 16, 8 -> 3
    layers: list[nn.Module] = [nn.Unflatten(1, (chans[0], 4, 4))]
    for i, (cin, cout) in enumerate(zip(chans[:-1], chans[1:])):
        layers.append(nn.ConvTranspose2d(cin, cout, 4, 2, 1))
        if i < len(chans) - 2:
            layers.append(nn.LeakyReLU(0.2))
            if i in (0, 1):  # mirrors the batch norms after the encoder's 2nd and 3rd layers
                layers.append(nn.BatchNorm2d(cout))
    layers.append(nn.Sigmoid())
    return nn.Sequential(*layers)


class VAENet(nn.Module):
    def __init__(self, latent: int, width: int = 128):
        super().__init__()
        self.encoder = nn.Sequential(nets.encoder(3), nn.Linear(nets.FEATURES, width), nn.ReLU(),
                                     nn.BatchNorm1d(width), nn.Linear(width, 2 * latent))
        self.decoder = nn.Sequential(nn.Linear(latent, width), nn.BatchNorm1d(width), nn.ReLU(),
                                     nn.Linear(width, nets.FEATURES), nn.BatchNorm1d(nets.FEATURES), nn.ReLU(),
                                     decoder_convs())

    def encode(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.encoder(x).chunk(2, -1)  # mean, log-variance

    def forward(self, x: torch.Tensor):
        mean, logvar = self.encode(x)
        z = mean + torch.randn_like(mean) * (0.5 * logvar).exp()
        return self.decoder(z), mean, logvar


def to_input(frames: torch.Tensor) -> torch.Tensor:
    """(B, 64, 64, 3) uint8 -> (B, 3, 64, 64) float in [0, 1]."""
    return frames.permute(0, 3, 1, 2).float().div_(255.0)


class VAE(train.Learner):
    """The beta-VAE, its loss, and the latent distance."""

    def __init__(self, cfg: VAEConfig | None = None, device=None):
        self.cfg = cfg or VAEConfig()
        super().__init__(VAENet(self.cfg.latent), self.cfg.lr, device, self.cfg.precision)

    def loss(self, b: dict) -> tuple[torch.Tensor, dict]:
        x = to_input(b["obs"])
        recon, mean, logvar = self.net(x)
        pixel = ((recon - x) ** 2).sum((1, 2, 3)).mean() / (x.shape[-1] * x.shape[-2])
        kl = (-0.5 * (1.0 + logvar - mean ** 2 - logvar.exp()).sum(-1)).mean()
        loss = pixel + self.cfg.kl_weight * kl
        return loss, {"vae/loss": loss.item(), "vae/pixel": pixel.item(), "vae/kl": kl.item()}

    @torch.no_grad()
    def embed(self, frames, chunk: int = 512) -> torch.Tensor:
        """Latent means of uint8 frames (N, 64, 64, 3)."""
        self.net.eval()
        frames = torch.as_tensor(np.asarray(frames), device=self.device)
        out = [self.net.encode(to_input(frames[i:i + chunk]))[0] for i in range(0, len(frames), chunk)]
        return torch.cat(out) if out else torch.empty(0, self.cfg.latent, device=self.device)

    @torch.no_grad()
    def reconstruct(self, frames) -> np.ndarray:
        """Decoded latent means, uint8 (N, 64, 64, 3)."""
        recon = self.net.decoder(self.embed(frames))
        return recon.mul(255.0).round_().to(torch.uint8).permute(0, 2, 3, 1).cpu().numpy()

    def predict(self, obs, goal) -> torch.Tensor:
        """Mean squared difference of latent means; ``goal`` one frame or one per obs."""
        z = self.embed(obs)
        g = self.embed(np.asarray(goal)[None] if np.ndim(goal) == 3 else goal)
        return ((z - g) ** 2).mean(-1)

    def cost(self, frames, goal) -> torch.Tensor:
        return self.predict(frames, goal)

    def distance(self, obs, goal) -> np.ndarray:
        return self.predict(obs, goal).cpu().numpy()


def frames(dataset, split: str, rng: np.random.Generator, n: int) -> dict:
    """``n`` frames drawn uniformly from the trajectories of ``split``."""
    traj = rng.choice(dataset.split(split), size=n)
    t = rng.integers(0, dataset.images.shape[1], size=n)
    return {"obs": dataset.images[traj, t]}


def fit(dataset, cfg: VAEConfig | None = None, seed: int = 0) -> tuple[VAE, object]:
    """The VAE of ``cfg`` trained on the train split (or loaded from the cache)."""
    cfg = cfg or VAEConfig()
    return train.train(lambda dev: VAE(cfg, dev), lambda rng: frames(dataset, "train", rng, cfg.batch_size),
                       cfg, dataset, seed, "distances", "vae", "VAE")
