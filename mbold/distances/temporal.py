"""C.2: temporal distance regression.

A network d(s, g) regresses the number of steps between two frames of one
trajectory, capped:

    L = mean (d(s_{t_i}, s_{t_g}) - min(t_g - t_i, maxdist))^2,   maxdist = 10,

with t_i ~ U{0..29}, t_g ~ U{t_i + 1..30} (as GCBC's pairs, B.3). The network is
A.1's convolutional encoder of the stacked image pair followed by 5 linear layers
of 256 units (ReLU and batch norm between them); batch 32, the Q-distance's Adam
at 3e-4 (C.2; 1,000 epochs in the paper). The planner's cost is d of the final
imagined frame and the goal image.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from mbold.learning import nets, train
from mbold.core import settings
from mbold.data.goals import uniform_pairs


@dataclass
class TemporalConfig(train.Schedule):
    """C.2's regression of the temporal distance."""

    maxdist: int = settings.count(10)  # C.2: labels are min(t_g - t_i, maxdist)
    lr: float = settings.positive(3e-4)  # Adam, as the Q-distance (Table 2)
    batch_size: int = settings.count(32)  # C.2
    iterations: int = settings.count(3_125_000)  # C.2: 1,000 epochs

    def __post_init__(self):
        settings.check(self)


def label(steps, maxdist: int = 10) -> np.ndarray:
    """C.2's regression target for pairs ``steps`` apart."""
    return np.minimum(np.asarray(steps), maxdist).astype(np.float32)


def batch(dataset, split: str, rng: np.random.Generator, cfg: TemporalConfig) -> dict:
    """Uniform pairs (``mbold.data.goals.uniform_pairs``) with their labels as ``target``."""
    pairs = uniform_pairs(dataset, split, rng, cfg.batch_size)
    return {**pairs, "target": label(pairs["steps"], cfg.maxdist)}


class TemporalDistance(train.Learner):
    """The regression network, its loss, and the planner's cost."""

    def __init__(self, cfg: TemporalConfig | None = None, device=None):
        self.cfg = cfg or TemporalConfig()
        super().__init__(nn.Sequential(nets.encoder(), nets.mlp(nets.FEATURES, 1, 5, 256)), self.cfg.lr, device, self.cfg.precision)

    def loss(self, b: dict) -> tuple[torch.Tensor, dict]:
        pred = self.net(nets.images_to_input(b["obs"], b["goal"])).squeeze(-1)
        loss = ((pred - b["target"]) ** 2).mean()
        return loss, {"temporal/mse": loss.item(), "temporal/prediction": pred.mean().item()}

    @torch.no_grad()
    def predict(self, obs, goal, chunk: int = 512) -> torch.Tensor:
        """d(s, g) for uint8 images (N, 64, 64, 3) and goals of that shape or one goal."""
        self.net.eval()
        obs = torch.as_tensor(np.asarray(obs), device=self.device)
        goal = torch.as_tensor(np.asarray(goal), device=self.device)
        if goal.dim() == 3:
            goal = goal.expand(len(obs), *goal.shape)
        out = [self.net(nets.images_to_input(obs[i:i + chunk], goal[i:i + chunk])).squeeze(-1)
               for i in range(0, len(obs), chunk)]
        return torch.cat(out) if out else torch.empty(0, device=self.device)

    def cost(self, frames, goal) -> torch.Tensor:
        return self.predict(frames, goal)

    def distance(self, obs, goal) -> np.ndarray:
        return self.predict(obs, goal).cpu().numpy()


def fit(dataset, cfg: TemporalConfig | None = None, seed: int = 0) -> tuple[TemporalDistance, object]:
    """The regression of ``cfg`` trained on the train split (or loaded from the cache)."""
    cfg = cfg or TemporalConfig()
    return train.train(lambda dev: TemporalDistance(cfg, dev), lambda rng: batch(dataset, "train", rng, cfg),
                       cfg, dataset, seed, "distances", "temporal", "temporal distance")
