"""A.2: model-predictive control with the cross-entropy method (CEM).

Every ``execute`` steps the planner imagines, with the video model, the frames that
``samples`` action sequences of length ``horizon`` lead to from the last two real
frames, scores each sequence by a cost of its final imagined frame and the goal
image, refits a Gaussian to the ``elites`` cheapest, and repeats for
``iterations`` rounds; it then executes the first ``execute`` actions of the final
mean. Samples are the filtered noise of Nagabandi et al. (2020) around the mean:

    a_t = mu_t + e_t,  e_t = beta * n_t + (1 - beta) * e_{t-1},  n_t ~ N(0, diag(sigma_t^2)),

clipped to [-1, 1]. The filter shrinks the noise: e_t's stationary std is
sqrt(beta / (2 - beta)) * sigma. CEM's Gaussian is kept in terms of the samples'
own spread, s = sqrt(beta / (2 - beta)) * sigma: samples draw white noise of std
s / sqrt(beta / (2 - beta)), and the std refitted to the elites is s again.
Without this each refit would shrink the next samples by the filter's factor on
top of the elite selection, and CEM would stop short of the optimum. s starts at
the data-collection value, sqrt(beta / (2 - beta)) times Table 4's std, so the
first samples are distributed as the random policy's actions.
Table 3: 200 samples, 3 iterations, 10 elites, horizon 13, execute 6.

The cost is any callable ``cost(final_frames (N, 64, 64, 3) uint8, goal (64, 64, 3))
-> (N,)``, lower is better: MBOLD's is minus the Q-distance, Visual Foresight's
the pixel distance, the ablations' their own.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

import numpy as np
import torch

from mbold.data import filtered_noise
from mbold.envs import SPECS


@dataclass
class CEMConfig:
    """Table 3 of the appendix."""

    samples: int = 200  # action sequences per CEM iteration
    iterations: int = 3  # CEM iterations per replanning step
    elites: int = 10  # sequences the Gaussian is refitted to (5% of 200)
    horizon: int = 13  # planned (and imagined) steps
    execute: int = 6  # actions executed before replanning
    beta: float = 0.5  # filtered-noise coefficient (A.3)


def filter_shrink(beta: float) -> float:
    """Stationary std of the filtered noise per unit of white-noise std."""
    return float(np.sqrt(beta / (2.0 - beta)))


def cem(score: Callable[[np.ndarray], np.ndarray], mean: np.ndarray, std: np.ndarray, cfg: CEMConfig,
        rng: np.random.Generator) -> tuple[np.ndarray, dict]:
    """Minimise ``score(actions (N, H, A)) -> (N,)`` by CEM from (H, A) ``mean``/``std``;
    returns the final mean and per-iteration statistics."""
    stats, shrink = [], filter_shrink(cfg.beta)
    for _ in range(cfg.iterations):
        acts = np.clip(filtered_noise(rng, cfg.horizon, std / shrink, cfg.beta, mean=mean,
                                      shape=(cfg.samples,)), -1.0, 1.0)
        costs = np.asarray(score(acts), dtype=np.float64)
        elite = acts[np.argsort(costs)[:cfg.elites]]
        mean, std = elite.mean(0), elite.std(0)
        stats.append({"best": float(costs.min()), "mean": float(costs.mean())})
    return mean, {"iterations": stats}


class CEMPlanner:
    """A controller (``reset(env, goal)``, ``act(obs, info)``) planning with a model's
    ``imagine(context, context_actions, actions)``, the final imagined frame (N, 64,
    64, 3) of each of N action sequences, and a cost of those frames and the goal
    image; ``observe(info)``, if given, sees the true measurements of every step
    (only the simulator oracle uses it)."""

    name = "cem"

    def __init__(self, task: str, imagine, cost, cfg: CEMConfig | None = None, seed: int = 0,
                 name: str | None = None, observe=None):
        self.task, self.imagine, self.cost, self.observe = task, imagine, cost, observe
        self.cfg = cfg or CEMConfig()
        self.std0 = np.asarray(SPECS[task].noise_std, dtype=np.float64) * filter_shrink(self.cfg.beta)
        self.rng = np.random.default_rng(seed)
        self.plan_seconds: list[float] = []  # wall time of every plan, over all episodes
        if name:
            self.name = name

    def reset(self, env, goal: dict) -> None:
        self.goal_image = goal["goal_image"]
        self.frames, self.last_action, self.queue = [], np.zeros(len(self.std0)), []
        self.plans, self.log = 0, []

    def plan(self) -> np.ndarray:
        context = np.stack(self.frames[-2:] if len(self.frames) > 1 else self.frames * 2)
        context_actions = self.last_action[None]

        def score(acts):
            final = self.imagine(context, context_actions, acts)
            c = self.cost(final, self.goal_image)
            return c.detach().float().cpu().numpy() if isinstance(c, torch.Tensor) else np.asarray(c)

        h, t0 = self.cfg.horizon, time.perf_counter()
        mean, info = cem(score, np.zeros((h, len(self.std0))), np.tile(self.std0, (h, 1)), self.cfg, self.rng)
        self.plans += 1
        self.log.append(info)
        self.plan_seconds.append(time.perf_counter() - t0)
        return np.clip(mean, -1.0, 1.0)

    def act(self, obs, info) -> np.ndarray:
        self.frames.append(obs)
        if self.observe is not None:
            self.observe(info)
        if not self.queue:
            self.queue = list(self.plan()[:self.cfg.execute])
        self.last_action = self.queue.pop(0)
        return self.last_action


class SimulatorModel:
    """The true simulator in place of the video model, to tell a planning failure's
    causes apart (model, distance or planner): each sequence is replayed from the
    real current state and only its final frame is rendered. Use it as
    ``CEMPlanner(task, sim.imagine, cost, observe=sim.observe)``."""

    def __init__(self, task: str):
        from mbold.envs import make

        self.env, self.state = make(task), None

    def observe(self, info: dict) -> None:
        self.state = info["state"]

    def imagine(self, context, context_actions, actions) -> np.ndarray:
        """(N, 64, 64, 3): the final frame of each of the N action sequences."""
        if self.state is None:
            raise RuntimeError("SimulatorModel.imagine before observe: the planner must pass observe")
        finals = []
        for seq in np.asarray(actions):
            self.env.set_state_vector(self.state)
            for a in seq:
                self.env.simulate(a)
            finals.append(self.env.render())
        return np.stack(finals)


def pixel_cost(frames, goal) -> np.ndarray:
    """Visual Foresight's cost (B.5): l2 distance between images in [0, 1]."""
    f = np.asarray(frames, dtype=np.float32) / 255.0
    g = np.asarray(goal, dtype=np.float32) / 255.0
    return np.sqrt(((f - g) ** 2).reshape(len(f), -1).sum(1))


def run_on_goals(task: str, imagine, cost, goals: dict, cfg: CEMConfig, seed: int = 0, name: str = "cem",
                 limit: int | None = None, gifs: int = 0, gif_dir=None, env=None, observe=None) -> dict:
    """A ``CEMPlanner`` of ``imagine`` and ``cost`` evaluated on the test goals (the
    first ``limit``): the summary, the planner's settings and timing, per-goal rows."""
    from mbold.evaluate import evaluate, summarise

    planner = CEMPlanner(task, imagine, cost, cfg, seed=seed, name=name, observe=observe)
    t0 = time.perf_counter()
    rows = evaluate(task, planner, goals, env=env, progress=True, gifs=gifs, gif_dir=gif_dir, limit=limit)
    return {**summarise(rows), "execute": cfg.execute, "seconds": time.perf_counter() - t0,
            "seconds_per_plan": float(np.mean(planner.plan_seconds)), "per_goal": rows}
