"""B.3: goal-conditioned behaviour cloning (GCBC).

A policy pi(s, g) regresses the dataset's action from the state and a goal that
the same trajectory reaches later:

    L = mean over the batch and action dimensions of (pi(s_{t_i}, s_{t_g}) - a_{t_i})^2,
    t_i ~ U{0..29},  t_g ~ U{t_i + 1..30},

with A.1's actor architecture (``mbold.learning.nets.Actor``), batch 32 and the Q-distance's
Adam at 3e-4 (B.3; 1,000 epochs, 3,125,000 updates, in the paper). At test time
it acts with pi(s_t, goal image).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from mbold.learning import nets, train
from mbold.core import settings
from mbold.data.goals import uniform_pairs


@dataclass
class GCBCConfig(train.Schedule):
    """B.3's training of the behaviour-cloning policy."""

    lr: float = settings.positive(3e-4)  # Adam, as the Q-distance (Table 2)
    batch_size: int = settings.count(32)  # B.3
    iterations: int = settings.count(3_125_000)  # B.3: 1,000 epochs
    precision: str = settings.one_of(settings.PRECISIONS, "float32")  # the loss's forward pass (mbold.learning.compute.autocast): bfloat16 is not faster here (benchmarks/train_step.py)

    def __post_init__(self):
        settings.check(self)


class GCBC(train.Learner):
    """The policy, its loss, and the controller interface of ``mbold.evaluate``."""

    name = "gcbc"

    def __init__(self, cfg: GCBCConfig | None = None, device=None):
        self.cfg = cfg or GCBCConfig()
        super().__init__(nets.Actor(), self.cfg.lr, device, self.cfg.precision)

    def loss(self, b: dict) -> tuple[torch.Tensor, dict]:
        pred = self.net(nets.images_to_input(b["obs"], b["goal"]))
        loss = ((pred - b["action"]) ** 2).mean()
        return loss, {"gcbc/mse": loss.item(), "gcbc/action_abs": pred.abs().mean().item()}

    @torch.no_grad()
    def policy(self, obs, goal) -> np.ndarray:
        """pi(s, g) for uint8 image batches (N, 64, 64, 3)."""
        self.net.eval()
        x = nets.images_to_input(torch.as_tensor(np.asarray(obs), device=self.device),
                                 torch.as_tensor(np.asarray(goal), device=self.device))
        return self.net(x).cpu().numpy()

    # the controller of mbold.evaluate
    def reset(self, env, goal: dict) -> None:
        self.goal_image = goal["goal_image"]

    def act(self, obs, info) -> np.ndarray:
        return self.policy(obs[None], self.goal_image[None])[0]


def fit(dataset, cfg: GCBCConfig | None = None, seed: int = 0) -> tuple[GCBC, object]:
    """The GCBC policy of ``cfg`` trained on the train split (or loaded from the cache)."""
    cfg = cfg or GCBCConfig()
    return train.train(lambda dev: GCBC(cfg, dev), lambda rng: uniform_pairs(dataset, "train", rng, cfg.batch_size),
                       cfg, dataset, seed, "policies", "gcbc", "GCBC")
