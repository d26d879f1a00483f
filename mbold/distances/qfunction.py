"""A.1: MBOLD's dynamical distance, a goal-conditioned Q-function learned offline.

Goal-conditioned TD3 (Fujimoto et al. 2018) on image pairs, with the goals of
``mbold.data.goals`` and Lagrangian CQL (Kumar et al. 2020). With the rewards of A.1,
r = 1 on a step that does not reach the goal and r = 10 on the step that does
(which ends the episode; a negative goal is never reached), a goal k steps away
has

    Q_k = Q_far + (r_goal - Q_far) * gamma^(k - 1),   Q_far = r_step / (1 - gamma),

so Q lies in (5, 10] for gamma = 0.8 and higher means closer; ``steps`` inverts
this. The critics' loss, for twin critics Q_1, Q_2, target networks Q'_j, pi':

    y = r + gamma * (1 - done) * min_j Q'_j(s', clip(pi'(s', g) + clip(eps, -c, c), -1, 1), g),
    eps ~ N(0, sigma^2),  sigma = 0.1, c = 0.2,
    L_Q = sum_j mean (Q_j(s, a, g) - y)^2 + alpha * (gap - tau),
    gap = mean_j mean_batch [log sum_i exp(Q_j(s, a_i, g)) - log N - Q_j(s, a, g)],

with a_1..a_N (N = 10) uniform in [-1, 1]^4: the gap is how far the random
actions' soft maximum exceeds the data action's Q, averaged over the two critics
(the release's form; A.1 does not give it). ``cql_gap="density"`` is CQL(H)'s
form instead, per critic, with the uniform density mu = 2^-4 in place of 1 / N:

    L_Q = ... + alpha * sum_j (gap_j - tau),  gap_j = mean_batch [log sum_i exp(Q_j(s, a_i, g) - log mu) - Q_j],

which is the release's gap plus log N + 4 log 2 = 5.08 per critic: with the same
tau it keeps the random actions about 2 below the data actions, while the
release's form lets them come within tau. Conservatism
pushes down the Q of actions the data do not support; as higher Q means closer,
that makes unsupported actions look farther from the goal, never closer. alpha =
exp(log alpha) >= 0 is the Lagrange multiplier: it maximises alpha * (gap - tau),
so it grows while the gap exceeds the slack tau (Table 2: 3.0 reaching and
pushing, 10.0 door) and shrinks to 0 otherwise. The actor maximises Q_1(s,
pi(s, g), g); targets follow with Polyak 0.995 after every update.

The planner's cost for a predicted frame s and goal g is -min_j Q_j(s, pi(s, g), g),
evaluated with the target networks (``q_value``).

Defaults are Table 2's. Where A.1 is silent they are the authors' release's, each
a ``QConfig`` field: the CQL gap above; a negative goal reuses the transition of
a future-goal example, only the goal swapped (``negatives_share_transitions``),
so each state sees one real and one negative goal; negatives are used or not per
task (the release has none for reaching: ``TaskSpec.knn_negatives``, ``negative_goals``); the
action joins the critic after its first linear layer (``action_join``); images
enter in [-1, 1] (``image_range``). The release's encoder differs from A.1's
(``encoder``; A.1 stands, see ``mbold.learning.nets``). Our own choices where both are
silent: the actor and targets are updated on every step (``policy_delay``, as the
release); target networks and the cost run the networks in evaluation mode
(batch-norm running statistics), and so does the critic in the actor's loss, so
that the actor maximises the same function the targets use.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from mbold.core import settings
from mbold.core.tasks import SPECS
from mbold.data.goals import GoalSampler
from mbold.distances import diagnostics
from mbold.learning import compute, nets, train

@dataclass
class QConfig(train.Schedule):
    """Hyperparameters of the Q-distance (Table 2 unless noted)."""

    gamma: float = settings.unit(0.8)  # discount
    lr: float = settings.positive(3e-4)  # Adam, critics and actor
    polyak: float = settings.unit(0.995)  # target <- polyak * target + (1 - polyak) * online
    policy_noise: float = settings.natural(0.1)  # std of the target policy's smoothing noise
    noise_clip: float = settings.natural(0.2)  # its clip
    policy_delay: int = settings.count(1)  # critic updates per actor and target update (A.1: not given)
    r_step: float = 1.0  # reward on a step that does not reach the goal (ablation: 0)
    r_goal: float = 10.0  # reward on the step that reaches it (ablation: 1)
    cql: bool = True  # Lagrangian CQL on (ablation: off)
    cql_actions: int = settings.count(10)  # uniform random actions per state in the CQL term
    cql_tau: float = settings.natural(0.0)  # slack; 0 takes the task's value from Table 2 (TaskSpec.cql_tau)
    cql_gap: str = settings.one_of(settings.CQL_GAPS, "release")  # "release": logsumexp - log N, mean over critics; "density": CQL(H)'s, per critic
    alpha_lr: float = settings.natural(1e-3)  # Adam on log alpha
    log_alpha_init: float = 0.0  # alpha starts at 1
    clip_target: bool = False  # clip Bellman targets to [Q_far, r_goal], the values a return can take (TD3: off)
    # training (Table 2)
    iterations: int = settings.count(93_750)  # updates (Table 2: 300 epochs)
    batch_size: int = settings.count(64)  # half future goals, half negative goals
    p: float = settings.unit(0.3)  # geometric parameter of future-goal relabeling
    future_goals: bool = True  # draw future goals
    negative_goals: bool | None = None  # draw k-NN negative goals; None: per task as the release (TaskSpec.knn_negatives)
    negatives_share_transitions: bool = True  # negatives reuse the future half's transitions (release)
    knn_frames: int = settings.count(200_000)  # dataset frames in the k-NN index
    # networks where A.1 is silent or differs from the release (mbold.learning.nets)
    action_join: str = settings.one_of(settings.ACTION_JOINS, "fc1")  # the action enters after the critic's first linear layer (release) or "features"
    encoder: str = settings.one_of(settings.ENCODERS, "appendix")  # "appendix" (A.1, stride 2 throughout) or the release's variant
    image_range: str = settings.one_of(settings.IMAGE_RANGES, "symmetric")  # images in [-1, 1] (release) or "unit" [0, 1]
    diagnostics_every: int = settings.natural(0)  # updates between A.1's diagnostics on validation pairs, logged (0: never)
    diagnostics_pairs: int = settings.count(500)  # validation pairs per logged diagnostic

    def tau(self, task: str) -> float:
        return self.cql_tau or SPECS[task].cql_tau

    def negatives(self, task: str) -> bool:
        return SPECS[task].knn_negatives if self.negative_goals is None else self.negative_goals

    def __post_init__(self):
        settings.check(self)


ABLATIONS = {"no_cql": {"cql": False}, "rewards_0_1": {"r_step": 0.0, "r_goal": 1.0}}  # A.1's, as QConfig changes


@dataclass
class Ablations:
    """Which of A.1's ablations to train and plan with (``ABLATIONS``)."""

    variants: tuple = tuple(ABLATIONS)

    def __post_init__(self):
        settings.check(self)
        wrong = [v for v in self.variants if v not in ABLATIONS]
        if wrong or not self.variants:
            raise ValueError(f"Ablations.variants must be some of {list(ABLATIONS)}, got {list(self.variants)}")


def q_far(gamma: float, r_step: float) -> float:
    """Q of a goal that is never reached."""
    return r_step / (1.0 - gamma)


def steps(q, gamma: float = 0.8, r_step: float = 1.0, r_goal: float = 10.0):
    """Distance in steps k >= 1 of a Q-value (inverse of Q_k above); +inf for
    Q <= Q_far, 1 for Q >= r_goal."""
    far = q_far(gamma, r_step)
    frac = np.clip((np.asarray(q, dtype=np.float64) - far) / (r_goal - far), 0.0, 1.0)
    with np.errstate(divide="ignore"):
        return 1.0 + np.log(frac) / np.log(gamma)


def q_of_steps(k, gamma: float = 0.8, r_step: float = 1.0, r_goal: float = 10.0):
    far = q_far(gamma, r_step)
    return far + (r_goal - far) * gamma ** (np.asarray(k, dtype=np.float64) - 1.0)


def to_tensors(batch: dict, device) -> dict:
    return {k: torch.as_tensor(np.asarray(v), device=device) for k, v in batch.items()}


class QDistance(nn.Module):
    """Twin critics, actor, their targets, the CQL multiplier and the optimisers."""

    config, cache_name, label = QConfig, "q", "Q-distance"
    critic_outputs = 1  # values per critic (a distributional critic's bins)

    def __init__(self, task: str, cfg: QConfig | None = None, device=None):
        super().__init__()
        self.task, self.cfg = task, cfg or QConfig()
        self.tau = self.cfg.tau(task)
        c = self.cfg
        self.critic, self.critic_target = (nets.Twin(join=c.action_join, encoder_variant=c.encoder,
                                                     outputs=self.critic_outputs) for _ in range(2))
        self.actor, self.actor_target = (nets.Actor(encoder_variant=c.encoder) for _ in range(2))
        self.critic_target.load_state_dict(self.critic.state_dict())
        self.actor_target.load_state_dict(self.actor.state_dict())
        for m in (self.critic_target, self.actor_target):
            m.requires_grad_(False)
            m.eval()
        self.log_alpha = nn.Parameter(torch.tensor(float(self.cfg.log_alpha_init)))
        self.to(device or "cpu")
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=self.cfg.lr, fused=True)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=self.cfg.lr, fused=True)
        self.alpha_opt = torch.optim.Adam([self.log_alpha], lr=self.cfg.alpha_lr)
        self.updates = 0

    @property
    def device(self):
        return self.log_alpha.device

    def train(self, mode: bool = True):
        super().train(mode)
        self.critic_target.eval()
        self.actor_target.eval()
        return self

    def inputs(self, obs: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        """Stacked image pairs as the networks take them."""
        return nets.images_to_input(obs, goal, self.cfg.image_range)

    # --- the losses -----------------------------------------------------------
    def rewards(self, reached: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        c = self.cfg
        done = reached.float()
        return c.r_step + (c.r_goal - c.r_step) * done, done

    @torch.no_grad()
    def next_value(self, xn: torch.Tensor) -> torch.Tensor:
        """The target critics' minimum at the next state, for the target policy's
        smoothed action (TD3)."""
        c = self.cfg
        a = self.actor_target(xn)
        noise = (torch.randn_like(a) * c.policy_noise).clamp(-c.noise_clip, c.noise_clip)
        return self.critic_target(xn, (a + noise).clamp(-1.0, 1.0)).min(0).values

    @torch.no_grad()
    def target(self, b: dict) -> torch.Tensor:
        """Bellman targets y of a batch."""
        c = self.cfg
        r, done = self.rewards(b["reached"])
        q = self.next_value(self.inputs(b["next_obs"], b["goal"]))
        y = r + c.gamma * (1.0 - done) * q
        if c.clip_target:
            far = q_far(c.gamma, c.r_step)
            y = y.clamp(min(far, c.r_goal), max(far, c.r_goal))
        return y

    def state_input(self, b: dict) -> torch.Tensor:
        """The batch's stacked (state, goal) images, made once per batch for the
        critics' and the actor's losses."""
        if "x" not in b:
            b["x"] = self.inputs(b["obs"], b["goal"])
        return b["x"]

    def critic_loss(self, b: dict) -> tuple[torch.Tensor, dict]:
        c = self.cfg
        y = self.target(b)
        x = self.state_input(b)
        feats = self.critic.encode(x)  # once per state, for its data and random actions
        n, a_dim = b["action"].shape
        m = c.cql_actions if c.cql else 0
        actions = b["action"]
        if m:
            rand = torch.rand(n * m, a_dim, device=x.device) * 2.0 - 1.0
            feats = torch.cat([feats, feats.repeat_interleave(m, dim=1)], dim=1)
            actions = torch.cat([actions, rand])
        q_all = self.critic.head(feats, actions)  # (2, n + n * m)
        q = q_all[:, :n]
        bellman = ((q - y) ** 2).mean(1)
        info = {"critic/bellman": bellman.sum().item(), "critic/q1": q[0].mean().item(),
                "critic/q2": q[1].mean().item(), "critic/target": y.mean().item()}
        loss = bellman.sum()
        if m:
            q_rand = q_all[:, n:].view(2, n, m)
            if c.cql_gap == "density":
                gaps = (torch.logsumexp(q_rand - a_dim * math.log(0.5), dim=-1) - q).mean(1)  # (2,)
                gap = gaps.sum()  # each critic against tau: sum_j (gap_j - tau) = gap - 2 tau
                slack = 2.0 * self.tau
            else:
                gaps = (torch.logsumexp(q_rand, dim=-1) - math.log(m) - q).mean(1)
                gap, slack = gaps.mean(), self.tau
            alpha = self.log_alpha.exp().clamp(max=1e6)
            loss = loss + alpha.detach() * (gap - slack)
            info.update({"cql/gap1": gaps[0].item(), "cql/gap2": gaps[1].item(),
                         "cql/alpha": alpha.item(), "cql/q_random": q_rand.mean().item()})
            self._excess = (gap - slack).detach()
        info["critic/loss"] = loss.item()
        return loss, info

    def alpha_loss(self, excess: torch.Tensor) -> torch.Tensor:
        """The multiplier's loss: minimising it maximises alpha * (gap - tau)."""
        return -(self.log_alpha.exp().clamp(max=1e6) * excess)

    def actor_loss(self, b: dict) -> tuple[torch.Tensor, dict]:
        """-Q_1(s, pi(s, g), g), the critic in evaluation mode: with batch statistics
        its batch norm would subtract the batch's mean action effect, and the actor
        could not learn to shift its actions."""
        x = self.state_input(b)
        a = self.actor(x)
        self.critic.eval()
        with torch.no_grad():  # the features do not depend on the action
            feats = self.critic.encode_first(x)
        q1 = self.critic.head(feats, a)[0]
        self.critic.train(self.training)
        loss = -q1.mean()
        return loss, {"actor/loss": loss.item(), "actor/action_abs": a.abs().mean().item()}

    # --- one update -------------------------------------------------------------
    def critic_step(self, b: dict) -> dict:
        """The critics' gradient step, then the CQL multiplier's."""
        with compute.autocast(self.cfg.precision, self.device):
            loss, info = self.critic_loss(b)
        self.critic_opt.zero_grad(set_to_none=True)
        loss.backward()
        self.critic_opt.step()
        if self.cfg.cql:
            a_loss = self.alpha_loss(self._excess)
            self.alpha_opt.zero_grad(set_to_none=True)
            a_loss.backward()
            self.alpha_opt.step()
        return info

    def update(self, batch: dict) -> dict:
        """One TD3 + CQL update on a batch from ``GoalSampler.batch``."""
        b = to_tensors(batch, self.device)
        info = self.critic_step(b)
        self.updates += 1
        if self.updates % self.cfg.policy_delay == 0:
            with compute.autocast(self.cfg.precision, self.device):
                p_loss, p_info = self.actor_loss(b)
            self.actor_opt.zero_grad(set_to_none=True)
            p_loss.backward()
            self.actor_opt.step()
            info.update(p_info)
            nets.polyak(self.critic_target, self.critic, self.cfg.polyak)
            nets.polyak(self.actor_target, self.actor, self.cfg.polyak)
        return info

    # --- checkpoints -------------------------------------------------------------
    def checkpoint(self) -> dict:
        return {"model": self.state_dict(), "critic_opt": self.critic_opt.state_dict(),
                "actor_opt": self.actor_opt.state_dict(), "alpha_opt": self.alpha_opt.state_dict(),
                "updates": self.updates}

    def restore(self, ckpt: dict) -> None:
        self.load_state_dict(ckpt["model"])
        for name in ("critic_opt", "actor_opt", "alpha_opt"):
            getattr(self, name).load_state_dict(ckpt[name])
        self.updates = ckpt["updates"]

    def weights(self) -> dict:
        """What planning reads: the target critics and actor (``q_value``), not the
        online networks nor the optimisers."""
        return {f"{part}.{k}": v for part in ("critic_target", "actor_target")
                for k, v in getattr(self, part).state_dict().items()}

    def load_weights(self, weights: dict) -> None:
        for part in ("critic_target", "actor_target"):
            getattr(self, part).load_state_dict({k.split(".", 1)[1]: v for k, v in weights.items()
                                                 if k.startswith(part + ".")})

    # --- as a distance ---------------------------------------------------------
    @torch.no_grad()
    def q_value(self, obs, goal, chunk: int = 512) -> torch.Tensor:
        """min_j Q_j(s, pi(s, g), g) for uint8 images ``obs`` (N, 64, 64, 3) and goals
        of the same shape or one goal (64, 64, 3), on the model's device.

        It uses the target networks: their Polyak-averaged weights and batch-norm
        statistics reproduce the values the critics are trained to, whereas the online
        networks' running statistics, averaged over the last few batches only, can
        drift from them (on door sliding they lose the distance's order entirely)."""
        obs = torch.as_tensor(np.asarray(obs), device=self.device)
        goal = torch.as_tensor(np.asarray(goal), device=self.device)
        if goal.dim() == 3:
            goal = goal.expand(len(obs), *goal.shape)
        out = [self.value(self.inputs(obs[i:i + chunk], goal[i:i + chunk]))
               for i in range(0, len(obs), chunk)]
        return torch.cat(out) if out else torch.empty(0, device=self.device)

    @torch.no_grad()
    def value(self, x: torch.Tensor) -> torch.Tensor:
        """V(s, g) = min_j Q'_j(s, pi'(s, g), g) of stacked image pairs."""
        return self.critic_target(x, self.actor_target(x)).min(0).values

    def cost(self, frames, goal) -> torch.Tensor:
        """The planner's cost of final predicted frames for a goal image: -Q."""
        return -self.q_value(frames, goal)

    def distance(self, obs, goal) -> np.ndarray:
        """Predicted distance in steps (float; +inf where Q says never)."""
        c = self.cfg
        return steps(self.q_value(obs, goal).cpu().numpy(), c.gamma, c.r_step, c.r_goal)


def fit(task: str, dataset, cfg: QConfig | None = None, seed: int = 0, kind: type | None = None):
    """The Q-distance of ``cfg`` (a ``kind``, QDistance by default: subclasses such as
    the Q-function policy's share this) trained on the train split of ``dataset``,
    from the cache when it was trained before; returns (learner, training log)."""
    kind = kind or QDistance
    cfg = cfg or kind.config()
    if dataset.task != task:
        raise ValueError(f"qfunction.fit: the dataset is of task {dataset.task!r}, not {task!r}")
    # built at the first batch: a distance kept in the results is read with no data collected
    sampler = functools.cache(lambda: GoalSampler(dataset, "train", p=cfg.p, future=cfg.future_goals,
                                                  negatives=cfg.negatives(task), knn_frames=cfg.knn_frames, seed=seed,
                                                  shared=cfg.negatives_share_transitions))

    def evaluate(learner) -> dict:
        cost = lambda obs, goal: learner.cost(obs, goal).cpu().numpy()  # noqa: E731
        d = diagnostics.summary(cost, dataset, "val", n=cfg.diagnostics_pairs, p=cfg.p, seed=seed)
        return {"diag/spearman": d["spearman"], "diag/auc": d["auc_future_vs_negative"]}

    return train.train(lambda dev: kind(task, cfg, dev), lambda rng: sampler().batch(rng, cfg.batch_size), cfg,
                       dataset, seed, "distances", kind.cache_name, kind.label,
                       evaluate=evaluate if cfg.diagnostics_every else None, evaluate_every=cfg.diagnostics_every)
