"""C.3: acting with a Q-function instead of planning.

``QShooting`` is MBOLD's Q-learning (A.1: twin critics, targets, CQL, the same
goals and rewards) with the actor replaced by random shooting: the target takes
the best of 100 actions drawn uniformly from [-1, 1]^4,

    y = r + gamma * (1 - done) * max_i min_j Q'_j(s', a_i, g),   a_i ~ U[-1, 1]^4,

and ``QPolicy`` acts with a* = argmax_i min_j Q'_j(s, a_i, g) over 100 fresh
uniform actions (C.3). ``ActorPolicy`` acts with the actor that MBOLD's own
Q-learning trains, pi'(s, g), the policy that C.3 reports performs far worse.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from mbold.learning import nets
from mbold.core import settings
from mbold.distances.qfunction import QConfig, QDistance, to_tensors


@dataclass
class QShootingConfig(QConfig):
    """A.1's Q-learning (Table 2) with random shooting in place of the actor (C.3)."""

    shooting_actions: int = settings.count(100)  # C.3: uniform actions in the target's and the policy's maximum


def best_of_random(score, n_states: int, n_actions: int, action_dim: int, generator=None,
                   device=None) -> tuple[torch.Tensor, torch.Tensor]:
    """Random shooting: for each of ``n_states`` states, the best of ``n_actions``
    uniform actions in [-1, 1]^A under ``score(actions) -> (n_states, n_actions)``
    (higher is better; ``actions`` is (n_states, n_actions, A)). Returns the best
    actions (n_states, A) and their scores (n_states,)."""
    acts = torch.rand(n_states, n_actions, action_dim, generator=generator, device=device) * 2.0 - 1.0
    values = score(acts)
    best = values.argmax(1)
    rows = torch.arange(n_states, device=acts.device)
    return acts[rows, best], values[rows, best]


def twin_min_scores(critic: nets.Twin, x: torch.Tensor):
    """``score`` for ``best_of_random``: min_j Q_j(s, a, g) of every action, with the
    image pair encoded once per state."""
    feats = critic.encode(x)  # (2, B, F)

    def score(acts: torch.Tensor) -> torch.Tensor:
        b, n, a = acts.shape
        q = critic.head(feats.repeat_interleave(n, dim=1), acts.reshape(b * n, a))
        return q.min(0).values.view(b, n)

    return score


class QShooting(QDistance):
    """Q-learning with random-shooting targets; no actor is trained."""

    config, cache_name, label = QShootingConfig, "q-shooting", "Q-function (random shooting)"

    @torch.no_grad()
    def value(self, x: torch.Tensor) -> torch.Tensor:
        """max_i min_j Q'_j(s, a_i, g) over uniform actions: the target's and the cost's."""
        n = self.cfg.shooting_actions
        return best_of_random(twin_min_scores(self.critic_target, x), len(x), n, 4, device=x.device)[1]

    next_value = value

    def update(self, batch: dict) -> dict:
        """The critics' update (A.1's loss with the random-shooting target), then Polyak."""
        info = self.critic_step(to_tensors(batch, self.device))
        self.updates += 1
        nets.polyak(self.critic_target, self.critic, self.cfg.polyak)
        return info


class QPolicy:
    """C.3's controller: argmax of the target critics over uniform random actions."""

    name = "q_policy"

    def __init__(self, q: QShooting, n_actions: int | None = None, seed: int = 0):
        self.q, self.n, self.seed, self.episode = q, n_actions or q.cfg.shooting_actions, seed, -1
        self.generator = torch.Generator(device=q.device)

    def reset(self, env, goal: dict) -> None:
        self.goal = torch.as_tensor(goal["goal_image"], device=self.q.device)[None]
        # the goal's index (else the episode's) and the seed draw the episode's actions
        self.episode = goal.get("index", self.episode + 1)
        self.generator.manual_seed(int(np.random.SeedSequence([self.seed, self.episode]).generate_state(1)[0]))

    @torch.no_grad()
    def act(self, obs, info) -> np.ndarray:
        x = self.q.inputs(torch.as_tensor(obs, device=self.q.device)[None], self.goal)
        best, _ = best_of_random(twin_min_scores(self.q.critic_target, x), 1, self.n, 4, self.generator,
                                 self.q.device)
        return best[0].cpu().numpy()


class ActorPolicy:
    """Acting with the actor of MBOLD's Q-learning: a = pi'(s, g)."""

    name = "actor_policy"

    def __init__(self, q: QDistance):
        self.q = q

    def reset(self, env, goal: dict) -> None:
        self.goal = torch.as_tensor(goal["goal_image"], device=self.q.device)[None]

    @torch.no_grad()
    def act(self, obs, info) -> np.ndarray:
        x = self.q.inputs(torch.as_tensor(obs, device=self.q.device)[None], self.goal)
        return self.q.actor_target(x)[0].cpu().numpy()
