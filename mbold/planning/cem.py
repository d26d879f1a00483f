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

The cost scores the frame the episode ends on when fewer than ``horizon`` steps
remain: a plan made at step t of a 30-step episode imagines min(13, 30 - t)
steps (the authors' release does the same; scoring a frame past the episode's end
lets the hand pass through the goal). Where A.2 is silent the release made other
choices, and ``CEMConfig``'s defaults follow it (measured by benchmarks/planner_options.py, docs/methods.md; ``CLASSIC``
gives textbook CEM): it executes the single cheapest sample of the last iteration
rather than the mean, keeps the initial std instead of refitting it, weights the
elites by exp(-(cost - min cost)) for the new mean, and executes a zero action at
t = 0 so that planning starts with two real context frames.

The cost is any callable ``cost(final_frames (N, 64, 64, 3) uint8, goal (64, 64, 3))
-> (N,)``, lower is better: MBOLD's is minus the Q-distance, Visual Foresight's
the pixel distance, the ablations' their own.
"""
from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from typing import Callable

import numpy as np
import torch

from mbold.core import settings
from mbold.data.dataset import filtered_noise
from mbold.data.testgoals import goal
from mbold.envs import SPECS, goal_distance, make
from mbold.evaluate import episode_outcome, evaluate, summarise
from mbold.planning.video import HORIZON


@dataclass
class CEMConfig:
    """Table 3 of the appendix."""

    samples: int = settings.count(200)  # action sequences per CEM iteration
    iterations: int = settings.count(3)  # CEM iterations per replanning step
    elites: int = settings.count(10)  # sequences the Gaussian is refitted to (5% of 200)
    horizon: int = settings.count(HORIZON)  # planned (and imagined) steps
    execute: int = settings.count(6)  # actions executed before replanning
    beta: float = settings.unit(0.5)  # filtered-noise coefficient (A.3)
    # where A.2 is silent (the release's choice in brackets)
    episode_steps: int = settings.count(30)  # the episode's length: no plan imagines past its last step (release: the same)
    clip_to_episode: bool = True  # False: always imagine ``horizon`` steps, even past the episode's end
    executed: str = settings.one_of(settings.CEM_EXECUTED, "best")  # what is executed: the "best" sample of the last iteration (release) or the "mean"
    refit_std: bool = False  # refit the std to the elites (release: no, every iteration samples with the initial std)
    elite_weights: str = settings.one_of(settings.CEM_ELITE_WEIGHTS, "exp")  # the new mean: elites weighted by "exp" of minus the cost (release) or "uniform"
    zero_first_action: bool = True  # a zero action at t = 0, then plans from two real frames (release)

    def __post_init__(self):
        settings.check(self)
        if self.elites > self.samples:
            raise ValueError(f"CEMConfig.elites ({self.elites}) exceeds samples ({self.samples})")


RELEASE = {k: getattr(CEMConfig(), k) for k in ("executed", "refit_std", "elite_weights", "zero_first_action")}
"""The authors' release's CEM choices where A.2 is silent: ``CEMConfig``'s defaults."""
CLASSIC = {"executed": "mean", "refit_std": True, "elite_weights": "uniform", "zero_first_action": False}
"""Textbook CEM instead: refit mean and std to the elites, execute the mean."""


def filter_shrink(beta: float) -> float:
    """Stationary std of the filtered noise per unit of white-noise std."""
    return float(np.sqrt(beta / (2.0 - beta)))


def cem(score: Callable[[np.ndarray], np.ndarray], mean: np.ndarray, std: np.ndarray, cfg: CEMConfig,
        rng: np.random.Generator) -> tuple[np.ndarray, dict]:
    """Minimise ``score(actions (N, H, A)) -> (N,)`` by CEM from (H, A) ``mean``/``std``;
    returns the plan (the final mean, or the cheapest sample of the last iteration,
    as ``cfg.executed`` says) and per-iteration statistics."""
    stats, shrink, std0 = [], filter_shrink(cfg.beta), std
    for _ in range(cfg.iterations):
        acts = np.clip(filtered_noise(rng, len(mean), std / shrink, cfg.beta, mean=mean,
                                      shape=(cfg.samples,)), -1.0, 1.0)
        costs = np.asarray(score(acts), dtype=np.float64)
        order = np.argsort(costs)[:cfg.elites]
        elite = acts[order]
        if cfg.elite_weights == "exp":
            w = np.exp(-(costs[order] - costs[order[0]]))
            mean = np.tensordot(w / w.sum(), elite, axes=1)
        else:
            mean = elite.mean(0)
        std = elite.std(0) if cfg.refit_std else std0
        best = acts[order[0]]
        stats.append({"best": float(costs[order[0]]), "mean": float(costs.mean())})
    return (best if cfg.executed == "best" else mean), {"iterations": stats, "horizon": len(mean)}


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
        self.seed, self.rng = seed, np.random.default_rng(seed)
        self.plan_seconds: list[float] = []  # wall time of every plan, over all episodes
        self.episode = -1
        if name:
            self.name = name

    def reset(self, env, goal: dict) -> None:
        self.goal_image = goal["goal_image"]
        if hasattr(self.cost, "reset"):  # a cost of the true state reads the goal's measurements
            self.cost.reset(goal)
        self.frames, self.last_action, self.queue = [], np.zeros(len(self.std0)), []
        self.plans, self.log = 0, []
        # the goal's index (else the episode's among the planner's) and the seed draw the episode's samples
        self.episode = goal.get("index", self.episode + 1)
        self.rng = np.random.default_rng([self.seed, self.episode])

    def plan(self) -> np.ndarray:
        """Actions from the current step on: ``horizon`` of them, or as many as the
        episode has steps left."""
        context = np.stack(self.frames[-2:] if len(self.frames) > 1 else self.frames * 2)
        context_actions = self.last_action[None]
        c, t = self.cfg, len(self.frames) - 1  # steps taken so far
        h = min(c.horizon, max(1, c.episode_steps - t)) if c.clip_to_episode else c.horizon

        def score(acts):
            final = self.imagine(context, context_actions, acts)
            c = self.cost(final, self.goal_image)
            return c.detach().float().cpu().numpy() if isinstance(c, torch.Tensor) else np.asarray(c)

        t0 = time.perf_counter()
        mean, info = cem(score, np.zeros((h, len(self.std0))), np.tile(self.std0, (h, 1)), c, self.rng)
        self.plans += 1
        self.log.append(info)
        self.plan_seconds.append(time.perf_counter() - t0)
        return np.clip(mean, -1.0, 1.0)

    def act(self, obs, info) -> np.ndarray:
        self.frames.append(obs)
        if self.observe is not None:
            self.observe(info)
        if self.cfg.zero_first_action and len(self.frames) == 1:
            self.last_action = np.zeros(len(self.std0))
            return self.last_action
        if not self.queue:
            self.queue = list(self.plan()[:self.cfg.execute])
        self.last_action = self.queue.pop(0)
        return self.last_action


class SimulatorModel:
    """The true simulator in place of the video model, to tell a planning failure's
    causes apart (model, distance or planner): each sequence is replayed from the
    real current state (``rollout`` of the env) and only its final frame is rendered, or with
    ``render=False`` its final measurements are returned (for ``TrueCost``). Use it
    as ``CEMPlanner(task, sim.imagine, cost, observe=sim.observe)``."""

    def __init__(self, task: str, render: bool = True):
        self.env, self.state, self.render = make(task), None, render

    def observe(self, info: dict) -> None:
        self.state = info["state"]

    def imagine(self, context, context_actions, actions):
        """(N, 64, 64, 3): the final frame of each of the N action sequences; without
        rendering, a dict of their final ``ee_pos`` (N, 3) and ``obj_pos`` (N, K, 3)."""
        if self.state is None:
            raise RuntimeError("SimulatorModel.imagine before observe: the planner must pass observe")
        finals = []
        for state in self.env.rollout(self.state, actions):
            self.env.set_state_vector(state)
            finals.append(self.env.render() if self.render else self.env.measurements())
        if self.render:
            return np.stack(finals)
        return {k: np.stack([f[k] for f in finals]) for k in ("ee_pos", "obj_pos")}


class TrueCost:
    """The success check's own distance (Table 4) between the final true state and
    the goal's: with ``SimulatorModel(render=False)`` it gives the planner's ceiling,
    what CEM achieves with a perfect model and a perfect cost."""

    def __init__(self, task: str):
        self.task, self.goal = task, None

    def reset(self, goal: dict) -> None:
        self.goal = goal

    def __call__(self, finals: dict, goal_image=None) -> np.ndarray:
        return goal_distance(self.task, finals["ee_pos"], finals["obj_pos"], self.goal["goal_ee_pos"],
                             self.goal["goal_obj_pos"])


def ranking_agreement(task: str, imagine, costs: dict, dataset, cfg: CEMConfig, starts: int = 8,
                      seed: int = 0) -> dict:
    """How far planning can trust the model: whether it ranks the planner's own
    samples as the simulator does. From ``starts`` validation start states (two real
    frames of a validation trajectory, the goal its frame ``cfg.horizon`` steps after
    the second), the ``cfg.samples`` sequences CEM's first iteration draws are
    imagined with ``imagine`` and replayed in the true simulator. Per start and per
    cost of ``costs`` (name -> cost): the Spearman correlation between the costs of
    the imagined and of the real final frames, and whether the sequence the model
    scores best is among the simulator's ``cfg.elites`` best (10 of 200 in Table 3:
    5% by chance). Returns, per cost, the lists over the starts and their means."""
    from scipy.stats import spearmanr

    rng, sim, top = np.random.default_rng(seed), SimulatorModel(task), cfg.elites
    val, frames = dataset.split("val"), dataset.images.shape[1]
    h = min(cfg.horizon, frames - 2)
    std = np.tile(np.asarray(SPECS[task].noise_std, dtype=np.float64), (h, 1))  # the samples' spread (CEM's s / shrink)
    out = {name: {"spearman": [], "best_in_top": []} for name in costs}
    for _ in range(starts):
        traj, t = int(rng.choice(val)), int(rng.integers(0, frames - 1 - h))
        ctx, goal = dataset.images[traj, t:t + 2], dataset.images[traj, t + 1 + h]
        acts = np.clip(filtered_noise(rng, h, std, cfg.beta, mean=np.zeros((h, std.shape[1])),
                                      shape=(cfg.samples,)), -1.0, 1.0)
        imagined = imagine(ctx, np.asarray(dataset.actions[traj, t:t + 1], np.float32), acts)
        sim.observe({"state": dataset.state[traj, t + 1]})
        real = sim.imagine(None, None, acts)
        for name, cost in costs.items():
            model_c, real_c = (np.asarray(torch.as_tensor(cost(f, goal)).float().cpu()) for f in (imagined, real))
            out[name]["spearman"].append(float(spearmanr(model_c, real_c)[0]))
            out[name]["best_in_top"].append(bool(np.argmin(model_c) in np.argsort(real_c)[:top]))
    for r in out.values():
        r.update(mean_spearman=float(np.mean(r["spearman"])), best_in_top_rate=float(np.mean(r["best_in_top"])),
                 starts=starts, top=top)
    return out


class Audit:
    """A model's ``imagine`` that, on every call the planner makes, also replays the
    same samples in the true simulator from the real current state and scores both
    final frames with the planner's cost: whether the model ranks the planner's own
    samples (every CEM iteration, every replanning step of its own episodes, on the
    test goals) as the simulator would. It returns the model's frames, so a planner
    of ``audit.imagine`` acts exactly as one of ``imagine``. Use it as
    ``audit.attach(CEMPlanner(task, audit.imagine, cost, cfg, observe=audit.observe))``;
    ``rows`` gains one row per call: the goal, the step, the iteration, the Spearman
    correlation of the two costs, whether the model's cheapest sample is among the
    simulator's ``cfg.elites`` cheapest, that sample's rank under the simulator and
    its regret (its real cost minus the real cheapest)."""

    def __init__(self, task: str, imagine, cost, cfg: CEMConfig):
        self.sim, self.model_imagine, self.cost, self.cfg = SimulatorModel(task), imagine, cost, cfg
        self.planner, self.rows, self._last = None, [], None

    def attach(self, planner: "CEMPlanner") -> "CEMPlanner":
        self.planner = planner
        return planner

    def observe(self, info: dict) -> None:
        self.sim.observe(info)

    def imagine(self, context, context_actions, actions):
        from scipy.stats import spearmanr

        final = self.model_imagine(context, context_actions, actions)
        real = self.sim.imagine(None, None, actions)
        goal = self.planner.goal_image
        model_c, real_c = (np.asarray(torch.as_tensor(self.cost(f, goal)).float().cpu(), np.float64)
                           for f in (final, real))
        step, goal_index = len(self.planner.frames) - 1, self.planner.episode
        key = (goal_index, step)
        iteration = self._last[1] + 1 if self._last is not None and self._last[0] == key else 0
        self._last = (key, iteration)
        pick, order = int(np.argmin(model_c)), np.argsort(real_c, kind="stable")
        rank = int(np.flatnonzero(order == pick)[0])
        self.rows.append({"goal": goal_index, "step": step, "iteration": iteration,
                          "spearman": float(spearmanr(model_c, real_c)[0]), "best_in_top": rank < self.cfg.elites,
                          "rank": rank, "regret": float(real_c[pick] - real_c.min())})
        return final


def audit_on_goals(task: str, imagine, cost, goals: dict, cfg: CEMConfig, seed: int = 0, limit: int | None = None,
                   env=None, observe=None) -> dict:
    """``run_on_goals``'s episodes of ``imagine`` and ``cost`` (the same outcomes, the
    planner's generator untouched), audited by ``Audit``: the per-goal rows, the
    audit's rows, and their means per CEM iteration, per replanning step and by the
    episode's outcome.
    ``observe``, if given, also sees every step's true measurements (a model that
    reads the true state)."""
    audit = Audit(task, imagine, cost, cfg)

    def seen(info):
        audit.observe(info)
        if observe is not None:
            observe(info)

    planner = audit.attach(CEMPlanner(task, audit.imagine, cost, cfg, seed=seed, name="audited", observe=seen))
    rows = evaluate(task, planner, goals, env=env, limit=limit)
    success = {r["goal"]: bool(r["success"]) for r in rows}

    def means(sel):
        sel = list(sel)
        return {"calls": len(sel), "mean_spearman": float(np.mean([r["spearman"] for r in sel])),
                "best_in_top_rate": float(np.mean([r["best_in_top"] for r in sel])),
                "median_rank": float(np.median([r["rank"] for r in sel])),
                "mean_regret": float(np.mean([r["regret"] for r in sel]))} if sel else {"calls": 0}

    a = audit.rows
    return {**summarise(rows), "per_goal": rows, "audit": a, "top": cfg.elites, "samples": cfg.samples,
            "by_iteration": {str(i): means(r for r in a if r["iteration"] == i) for i in range(cfg.iterations)},
            "by_step": {str(t): means(r for r in a if r["step"] == t) for t in sorted({r["step"] for r in a})},
            "by_outcome": {k: means(r for r in a if success[r["goal"]] is v) for k, v in (("reached", True),
                                                                                          ("missed", False))},
            "all": means(a)}


def pixel_cost(frames, goal) -> np.ndarray:
    """Visual Foresight's cost (B.5): l2 distance between images in [0, 1]."""
    f = np.asarray(frames, dtype=np.float32) / 255.0
    g = np.asarray(goal, dtype=np.float32) / 255.0
    return np.sqrt(((f - g) ** 2).reshape(len(f), -1).sum(1))


def ceiling_path(task: str, goals: dict, index: int, cfg: CEMConfig, seed: int = 0, env=None) -> dict:
    """The planner's ceiling (the true simulator and the true-state cost, ``SimulatorModel``
    without rendering and ``TrueCost``) on test goal ``index`` again, as ``run_on_goals`` plays
    it (its samples drawn from ``seed`` and the goal's index): the episode's real frames
    (``cfg.episode_steps`` + 1), the goal image and the outcome."""
    env = env or make(task)
    sim = SimulatorModel(task, render=False)
    planner = CEMPlanner(task, sim.imagine, TrueCost(task), cfg, seed=seed, name="ceiling", observe=sim.observe)
    g = {**goal(goals, index), "index": index}
    obs, info = env.reset(options={"state": g["start_state"]})
    planner.reset(env, g)
    frames = [obs]
    for _ in range(cfg.episode_steps):
        obs, _, _, _, info = env.step(planner.act(obs, info))
        frames.append(obs)
    return {"frames": np.stack(frames), "goal_image": g["goal_image"], **episode_outcome(task, info, g)}


def run_on_goals(task: str, imagine, cost, goals: dict, cfg: CEMConfig, seed: int = 0, name: str = "cem",
                 limit: int | None = None, gifs: int = 0, gif_dir=None, env=None, observe=None,
                 resume=None) -> dict:
    """A ``CEMPlanner`` of ``imagine`` and ``cost`` evaluated on the test goals (the
    first ``limit``): the summary, the planner's settings and timing, per-goal rows.
    ``resume``: the file that keeps the finished goals (``mbold.evaluate.evaluate``)."""
    planner = CEMPlanner(task, imagine, cost, cfg, seed=seed, name=name, observe=observe)
    timing: dict = {}
    rows = evaluate(task, planner, goals, env=env, gifs=gifs, gif_dir=gif_dir, limit=limit,
                    resume=resume, timing=timing)
    return {**summarise(rows), "execute": cfg.execute, "planner": asdict(cfg),
            "seconds": float(sum(timing["episode_seconds"])),
            "seconds_per_plan": float(np.mean(timing["plan_seconds"])), "per_goal": rows}
