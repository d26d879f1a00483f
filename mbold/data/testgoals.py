"""A.3: the 100 fixed test goals of each task, shared by every method.

A test goal is a start state and a goal state (with its rendered image). They are
rejection-sampled so that reaching them needs real motion:

- reach: the goal is the last state of a 30-step random-policy episode whose hand
  moved at least 0.15 m in xy;
- push: the last state of a random-policy episode in which exactly one box moved
  more than ``push_min_move`` and the other two less than 0.01 m, and the hand
  ended at least ``push_hand_clearance`` from the moved box (the release's "hard"
  set: the goal image does not show the hand at the box). The reference notes'
  0.075 m would let a controller that does nothing pass the mean-over-boxes
  criterion (0.05 m) on any goal whose box moved less than 0.15 m; 0.15 m rules
  that out, so success needs the box pushed;
- door: the door moves 0.3 m, from c - 0.15 to c + 0.15 (or back), c ~ U(0.15, 0.45).
  Random episodes almost never slide the door that far, so the goal state is the
  last state of a random episode from the start with the door set to its goal
  position (the hand is where the random policy left it); states in which the
  hand touches the door are rejected. The centre's range differs from the
  reference notes' U(0.10, 0.30) so that both ends stay inside the slide's
  [0, 0.6] m range.
"""
from __future__ import annotations

import logging
from dataclasses import asdict, dataclass

import mujoco
import numpy as np

from mbold.core import cache, settings
from mbold.data.dataset import EPISODE_STEPS, filtered_noise
from mbold.envs import make
from mbold.envs.sawyer import ENV_VERSION, SPECS

MEASURES = ("ee_pos", "arm_qpos", "obj_pos", "state")


@dataclass
class GoalConfig:
    """How a task's test goals are drawn (A.3)."""

    task: str = settings.one_of(SPECS, "reach")  # reach, push or door
    n_goals: int = settings.count(100)  # A.3: 100 test goals per task
    seed: int = settings.natural(2021)  # fixes the goals; independent of the dataset seeds
    max_tries: int = settings.count(200_000)  # random episodes tried before giving up
    push_min_move: float = settings.positive(0.15)  # push: the moved box's displacement (m); reference notes 0.075
    push_hand_clearance: float = settings.positive(0.125)  # push: the hand's final xy distance from the moved box (m, release)

    def __post_init__(self):
        settings.check(self)

    def key(self) -> dict:
        return {**asdict(self), "spec": SPECS[self.task].scene(), "env_version": ENV_VERSION}


def accepts(task: str, start: dict, goal: dict, cfg: GoalConfig | None = None) -> bool:
    """The rejection criterion on the measurements of a start and a goal state."""
    cfg = cfg or GoalConfig(task=task)
    if task == "reach":
        return float(np.linalg.norm(goal["ee_pos"][:2] - start["ee_pos"][:2])) >= 0.15
    if task == "push":
        moved = np.linalg.norm(goal["obj_pos"][:, :2] - start["obj_pos"][:, :2], axis=-1)
        if not (int((moved > cfg.push_min_move).sum()) == 1 and int((moved < 0.01).sum()) == 2):
            return False
        box = goal["obj_pos"][int(np.argmax(moved)), :2]
        return float(np.linalg.norm(goal["ee_pos"][:2] - box)) >= cfg.push_hand_clearance
    if task == "door":
        return abs(float(goal["obj_pos"][0, 0] - start["obj_pos"][0, 0])) >= 0.3 - 1e-6
    raise ValueError(f"unknown task {task!r}")


def _touches(env, bodies: tuple) -> bool:
    ids = {env.model.body(b).id for b in bodies}
    hand = {env.model.body(b).id for b in ("hand", "rightclaw", "leftclaw", "rightpad", "leftpad")}
    for c in env.data.contact[:env.data.ncon]:
        pair = {env.model.geom_bodyid[c.geom1], env.model.geom_bodyid[c.geom2]}
        if pair & ids and pair & hand:
            return True
    return False


def _random_rollout(env, rng) -> dict:
    actions = np.clip(filtered_noise(rng, EPISODE_STEPS, SPECS[env.task.name].noise_std), -1, 1)
    info = None
    for a in actions:
        info = env.simulate(a)
    return info


def _draw(env, rng, task: str, cfg: GoalConfig):
    _, start = env.reset(seed=int(rng.integers(2**31)))
    if task == "door":
        centre = rng.uniform(0.15, 0.45)
        sign = rng.choice([-1.0, 1.0])
        slide = env._obj_qadr[0]
        env.data.qpos[slide] = centre - 0.15 * sign
        mujoco.mj_forward(env.model, env.data)
        if _touches(env, ("door",)):
            return None
        start = env.measurements()
        _random_rollout(env, rng)
        env.data.qpos[slide] = centre + 0.15 * sign
        env.data.qvel[:] = 0.0
        mujoco.mj_forward(env.model, env.data)
        if _touches(env, ("door",)):
            return None
        goal = env.measurements()
    else:
        goal = _random_rollout(env, rng)
    return (start, goal) if accepts(task, start, goal, cfg) else None


def make_goals(cfg: GoalConfig, env=None) -> dict:
    """Draw the test goals of ``cfg``: arrays of start and goal measurements and images."""
    env = env or make(cfg.task)
    rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, sorted(SPECS).index(cfg.task)]))
    pairs, tries = [], 0
    while len(pairs) < cfg.n_goals:
        if tries >= cfg.max_tries:
            raise RuntimeError(f"{cfg.task}: only {len(pairs)} of {cfg.n_goals} test goals "
                               f"accepted in {tries} random episodes")
        tries += 1
        drawn = _draw(env, rng, cfg.task, cfg)
        if drawn is not None:
            pairs.append(drawn)
    out = {"tries": np.array(tries)}
    for which, idx in (("start", 0), ("goal", 1)):
        for k in MEASURES:
            out[f"{which}_{k}"] = np.stack([p[idx][k] for p in pairs])
        out[f"{which}_image"] = np.stack([env.render_state(s) for s in out[f"{which}_state"]])
    return out


def load_or_make(cfg: GoalConfig) -> dict:
    """The test goals of ``cfg``, from the cache or drawn and stored there."""
    if cfg.task not in SPECS:
        raise ValueError(f"GoalConfig.task: unknown task {cfg.task!r}; expected one of {sorted(SPECS)}")
    target = cache.path("testgoals", cfg.task, cfg.key(), code=__name__) / "goals.npz"
    if target.exists():
        try:
            with np.load(target) as f:
                goals = {k: f[k] for k in f.files}
            if count(goals) == cfg.n_goals:
                return goals
            raise ValueError(f"{count(goals)} goals, expected {cfg.n_goals}")
        except Exception as e:  # a truncated or damaged file

            logging.getLogger(__name__).warning("%s cannot be read (%s); moved to %s and drawn again", target, e,
                                                cache.move_aside(target))
    goals = make_goals(cfg)
    cache.atomic_savez(target, **goals)
    return goals


def goal(goals: dict, i: int) -> dict:
    """Test goal ``i`` as a dict: ``start_state``, ``goal_image``, ``goal_ee_pos``, ..."""
    return {k: v[i] for k, v in goals.items() if k != "tries"}


def count(goals: dict) -> int:
    return len(goals["start_state"])


__all__ = ["GoalConfig", "accepts", "make_goals", "load_or_make", "goal", "count"]
