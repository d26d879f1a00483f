"""One episode as a planner saw it, from a preset's records and cached models.

``load`` gathers what a preset's a2 run planned with (dataset, test goals, the
Q-distance of a1, the video model, the planner's settings) from the cache, and
never trains: a model that is not cached raises ``NotCached`` naming the command
that makes it. ``replay`` runs one test goal's episode with one method and keeps,
at every replanning step, the cheapest imagined final frames of CEM's last
iteration with their costs, the frame the model imagined after the steps executed
and the real frame reached then; and for every real frame the learned distance to
the goal beside the true one (Table 4's quantity). Methods: ``mbold`` (video
model, Q-distance), ``visual_foresight`` (video model, pixel cost, B.5) and
``simulator`` (the true simulator with the Q-distance: the ladder's second rung).
"""
from __future__ import annotations

import contextlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mbold.core import cache, context, settings
from mbold.data import dataset
from mbold.data.testgoals import GoalConfig, count, goal, load_or_make
from mbold.distances import qfunction
from mbold.envs import goal_distance, make
from mbold.evaluate import episode_outcome
from mbold.learning import train
from mbold.planning import video
from mbold.planning.cem import CEMConfig, CEMPlanner, SimulatorModel, pixel_cost
from mbold.study import records
from mbold.study.runner import Study

METHODS = ("mbold", "visual_foresight", "simulator")


class NotCached(RuntimeError):
    """An artifact the explorer needs is not in the cache (it trains nothing)."""


@contextlib.contextmanager
def _cached_only(command: str):
    """Within: a model that ``mbold.learning.train.loop`` would have to train raises NotCached."""
    fit = train.loop

    def only_cached(learner, batches, iterations, run_dir, *args, **kwargs):
        if not (Path(run_dir) / "model.pt").exists():
            raise NotCached(f"no trained model in {run_dir}; make it with: {command}")
        return fit(learner, batches, iterations, run_dir, *args, **kwargs)

    train.loop = only_cached
    try:
        yield
    finally:
        train.loop = fit


@dataclass
class Setup:
    """What one (preset, task, seed) planned with."""

    preset: str
    task: str
    seed: int
    dataset: object
    goals: dict
    qdist: object
    video: object
    planner: dict
    a2: dict


def load(preset: str, task: str, seed: int = 0, results_dir=None, device: str = "auto") -> Setup:
    """The a2 run's dataset, goals, distance, video model and planner settings, the
    models on ``device``."""
    with context.using(device=device, progress=False):
        return _load(preset, task, seed, results_dir)


def _load(preset: str, task: str, seed: int, results_dir) -> Setup:
    study = Study()
    results_dir = Path(results_dir) if results_dir else study.results / preset
    command = f"python -m mbold run --preset {preset} --notebook a3_environments a1_distance a2_mpc --tasks {task}"
    _, shared, _, _ = study.parameters.study(preset)
    try:
        a2 = records.read_record(results_dir, "a2_mpc", task, seed)
        a1 = records.read_record(results_dir, "a1_distance", task, seed)
    except FileNotFoundError as e:
        raise NotCached(f"{e}; make it with: {command}") from None
    cfg = settings.build(dataset.CollectConfig, {**shared["dataset"], "task": task})
    if not (dataset.dataset_folder(cfg) / "meta.json").exists():
        raise NotCached(f"the {task} dataset of preset {preset!r} is not in the cache ({cache.root()}); "
                        f"make it with: {command}")
    ds = dataset.collect(cfg)
    goals = load_or_make(settings.build(GoalConfig, {**shared["goals"], "task": task}))
    with _cached_only(command):
        qdist, _ = qfunction.fit(task, ds, qfunction.QConfig(**a1["config"]), seed=seed)
        vid = video.from_record(ds, a2)
    return Setup(preset, task, seed, ds, goals, qdist, vid, a2["planner"], a2)


@dataclass
class Plan:
    """One replanning step: the last CEM iteration's cheapest samples."""

    step: int
    elite_frames: np.ndarray  # (k, 64, 64, 3) imagined final frames, cheapest first
    elite_costs: np.ndarray  # (k,)
    executed: int  # steps of this plan carried out
    imagined_reached: np.ndarray | None  # the model's frame after those steps (None for the simulator)
    real_reached: np.ndarray | None = None  # the real frame then


@dataclass
class Episode:
    method: str
    goal_index: int
    goal_image: np.ndarray
    frames: np.ndarray  # (31, 64, 64, 3) real frames
    hand: np.ndarray  # (31, 3) the end effector's position at each frame
    true_distance: np.ndarray  # (31,) Table 4's distance of each real frame's state to the goal's
    learned_steps: np.ndarray  # (31,) the Q-distance's predicted steps from each real frame to the goal image
    outcome: dict
    plans: list[Plan] = field(default_factory=list)


def replay(s: Setup, goal_index: int, method: str = "mbold", elites: int = 5, seed: int | None = None) -> Episode:
    """One episode of ``method`` on test goal ``goal_index``, recorded as above."""
    import torch

    if method not in METHODS:
        raise ValueError(f"explore.replay: method must be one of {METHODS}, got {method!r}")
    if not 0 <= goal_index < count(s.goals):
        raise ValueError(f"explore.replay: goal_index {goal_index} outside the {count(s.goals)} test goals")
    cfg = CEMConfig(**s.planner)
    sim = SimulatorModel(s.task) if method == "simulator" else None
    imagine = sim.imagine if sim else s.video.imagine
    cost = pixel_cost if method == "visual_foresight" else s.qdist.cost
    last: dict = {}

    def recording_cost(frames, goal_image):
        c = cost(frames, goal_image)
        last["frames"] = frames.cpu().numpy() if isinstance(frames, torch.Tensor) else np.asarray(frames)
        last["costs"] = (c.detach().float().cpu().numpy() if isinstance(c, torch.Tensor) else np.asarray(c))
        return c

    planner = CEMPlanner(s.task, imagine, recording_cost, cfg, seed=s.seed if seed is None else seed, name=method,
                         observe=sim.observe if sim else None)
    plans: list[Plan] = []
    plan = planner.plan

    def recorded_plan():
        actions = plan()
        order = np.argsort(last["costs"])[:elites]
        t = len(planner.frames) - 1
        k = min(cfg.execute, len(actions))
        reached = None
        if sim is None:
            context = np.stack(planner.frames[-2:] if len(planner.frames) > 1 else planner.frames * 2)
            reached = np.asarray(s.video.imagine(context, planner.last_action[None], actions[None, :k]))[0]
        plans.append(Plan(t, last["frames"][order], last["costs"][order], k, reached))
        return actions

    planner.plan = recorded_plan
    g = goal(s.goals, goal_index)
    env = make(s.task)
    obs, info = env.reset(options={"state": g["start_state"]})
    planner.reset(env, g)
    frames, true = [obs], [info]
    for _ in range(cfg.episode_steps):
        obs, _, _, _, info = env.step(planner.act(obs, info))
        frames.append(obs), true.append(info)
    env.close()
    frames = np.stack(frames)
    for p in plans:
        p.real_reached = frames[min(p.step + p.executed, len(frames) - 1)]
    dist = np.array([float(goal_distance(s.task, m["ee_pos"], m["obj_pos"], g["goal_ee_pos"], g["goal_obj_pos"]))
                     for m in true])
    learned = s.qdist.distance(frames, g["goal_image"])
    hand = np.stack([m["ee_pos"] for m in true])
    return Episode(method, goal_index, g["goal_image"], frames, hand, dist, learned,
                   episode_outcome(s.task, true[-1], g), plans)


def workspace_map(s: Setup, goal_image: np.ndarray, bins: int = 15, cap: float = 40.0) -> dict:
    """The Q-distance's predicted steps from every validation frame to ``goal_image``,
    averaged over the frames whose hand lies in each cell of a grid over the table
    (reaching: a basin around the goal's hand)."""
    ds = s.dataset
    val = ds.split("val")
    frames = np.asarray(ds.images[val]).reshape(-1, 64, 64, 3)
    hand = np.asarray(ds.ee_pos[val]).reshape(-1, 3)
    d = np.minimum(s.qdist.distance(frames, goal_image), cap)
    edges = (np.linspace(hand[:, 0].min(), hand[:, 0].max(), bins + 1),
             np.linspace(hand[:, 1].min(), hand[:, 1].max(), bins + 1))
    total, _, _ = np.histogram2d(hand[:, 0], hand[:, 1], bins=edges, weights=d)
    n, _, _ = np.histogram2d(hand[:, 0], hand[:, 1], bins=edges)
    return {"mean_steps": np.where(n > 0, total / np.maximum(n, 1), np.nan), "edges": edges}
