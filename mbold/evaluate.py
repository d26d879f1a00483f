"""Run a controller on a task's fixed test goals and record what happened.

A controller has ``reset(env, goal)`` (``goal`` is one test goal: start state,
goal image and the goal's true measurements, which only reference controllers may
read) and ``act(obs, info) -> action``. Every episode starts from the goal's start
state and lasts 30 steps; success compares the final state with the goal state on
Table 4's quantity and threshold.
"""
from __future__ import annotations

import functools
import json
import math
import time
from pathlib import Path

import numpy as np

from mbold.core import cache, context
from mbold.data.testgoals import count, goal
from mbold.envs import goal_distance, is_success, make


def episode_outcome(task: str, final: dict, g: dict) -> dict:
    """Final distance and success of one episode, from final and goal measurements.
    For pushing, ``success`` is the headline criterion (the mean over the boxes) and
    ``success_every_box`` the stricter one (the largest box distance)."""
    dist = float(goal_distance(task, final["ee_pos"], final["obj_pos"], g["goal_ee_pos"], g["goal_obj_pos"]))
    out = {"distance": dist, "success": bool(is_success(task, dist))}
    if task == "push":
        worst = float(goal_distance(task, final["ee_pos"], final["obj_pos"], g["goal_ee_pos"],
                                    g["goal_obj_pos"], reduce="max"))
        out.update(max_object_distance=worst, success_every_box=bool(is_success(task, worst)))
    return out


def evaluate(task: str, controller, goals: dict, steps: int = 30, env=None,
             gif_dir: Path | None = None, gifs: int = 0,
             limit: int | None = None, resume: Path | str | None = None,
             timing: dict | None = None) -> list[dict]:
    """Per-goal outcomes of ``controller`` on ``goals`` (the first ``limit`` of them
    if given); writes the first ``gifs`` episodes (real frames beside the goal
    image) to ``gif_dir``.

    ``reset`` gets each goal with its ``index``: a controller that draws seeds its
    generator from its own seed and that index, so an episode's outcome does not
    depend on the episodes before it. With ``resume`` (a file), every finished
    goal's row is kept there, written atomically as it ends, and a call given the
    same file again goes on after the last kept goal: a stopped run loses at most
    the episode it was in; with a deadline in the run context, it starts no goal
    that would not end before it (``context.ensure_time``, the longest episode so far
    the estimate; ``context.OutOfTime`` stops it). With a machine in the run context,
    each row names it (the machine and compute path that played the goal). ``timing``, if given, is filled with each goal's
    ``episode_seconds`` and ``plan_seconds`` (the controller's ``plan_seconds`` that
    the episode added, where it keeps them), the kept goals' included. A progress
    bar counts the goals where the run shows progress (``mbold.core.context``)."""
    env = env or make(task)
    n = count(goals) if limit is None else min(limit, count(goals))
    replay = context.current().replay
    if replay is not None:  # a replay (verify, requalify) plays the first goals alone
        n = min(n, replay["goals"])
    kept = Kept(resume, {"task": task, "controller": getattr(controller, "name", type(controller).__name__),
                         "steps": steps})
    indices = range(len(kept.entries), n)
    if context.current().progress:
        from tqdm.auto import tqdm

        indices = tqdm(indices, desc=f"evaluate {getattr(controller, 'name', 'controller')} on {task}",
                       initial=len(kept.entries), total=n)
    ctx = context.current()
    for i in indices:
        if resume is not None:  # a kept evaluation stops before a goal it cannot finish in time
            context.ensure_time(max((e["episode_seconds"] for e in kept.entries), default=None),
                                f"goal {i} of {kept.what['controller']} on {task}")
        g = {**goal(goals, i), "index": i}
        timed = getattr(controller, "plan_seconds", None)
        before, t0 = len(timed) if timed is not None else 0, time.perf_counter()
        obs, info = env.reset(options={"state": g["start_state"]})
        controller.reset(env, g)
        frames = [obs]
        for _ in range(steps):
            obs, _, _, _, info = env.step(controller.act(obs, info))
            frames.append(obs)
        if gif_dir is not None and i < gifs:
            write_gif(Path(gif_dir) / f"goal{i:03d}.gif", frames, g["goal_image"])
        row = {"goal": i, **episode_outcome(task, info, g), **({"machine": ctx.machine} if ctx.machine else {})}
        kept.add({"row": row, "episode_seconds": time.perf_counter() - t0,
                  "plan_seconds": list(timed[before:]) if timed is not None else []})
    entries = kept.entries[:n]
    if timing is not None:
        timing.update(episode_seconds=[e["episode_seconds"] for e in entries],
                      plan_seconds=[s for e in entries for s in e["plan_seconds"]])
    return [e["row"] for e in entries]


class Kept:
    """The finished goals of one ``evaluate`` call, kept in ``path`` (none: in memory
    only) with what was evaluated (``what``), so that a file of another evaluation
    is refused rather than resumed.

    Each entry carries a check: a digest of the entry, of ``what``, of the file's name
    (which names the models it was played with, ``Session.progress``) and of the run's
    key beside it (``key.json``, the run's fingerprint, where the runner keeps one). A
    file read back is resumed only when its entries are goals 0, 1, 2, ... in order,
    their numbers finite and every check holds: a row edited, duplicated or moved from
    another run by accident is refused, naming the file and the entry. The check is a
    digest, not a signature: whoever recomputes it can forge a row; ``python -m mbold
    verify`` is what replays the goals."""

    def __init__(self, path, what: dict):
        self.path, self.what, self.entries = (Path(path) if path else None), what, []
        if self.path is not None and self.path.exists():
            try:
                saved = json.loads(self.path.read_text())
            except ValueError as e:
                raise ValueError(f"{self.path}: the kept goals of an evaluation cannot be read ({e}); "
                                 f"remove the file to evaluate from the first goal") from e
            if saved.get("what") != what:
                raise ValueError(f"{self.path} keeps the goals of {saved.get('what')}, not of {what}: "
                                 f"one file per evaluation")
            for i, entry in enumerate(saved.get("entries", [])):
                wrong = self._wrong(i, entry)
                if wrong:
                    raise ValueError(f"{self.path}: kept entry {i} {wrong}; nothing was resumed from the file: "
                                     f"remove it to evaluate from the first goal")
                self.entries.append(entry)

    @functools.cached_property
    def _bind(self) -> str:
        """The file's name and the run's key, read once."""
        if self.path is None:
            return ""
        key = self.path.parent / "key.json"
        return self.path.name + (key.read_text() if key.exists() else "")

    def _check(self, entry: dict) -> str:
        return cache.digest({"bind": self._bind, "what": self.what,
                             "entry": {k: v for k, v in entry.items() if k != "check"}})

    def _wrong(self, i: int, entry) -> str | None:
        """What is wrong with ``entry`` as the ``i``-th kept goal, or None."""
        if not isinstance(entry, dict) or not isinstance(entry.get("row"), dict):
            return "is not a goal's row"
        if entry["row"].get("goal") != i:
            return f"is goal {entry['row'].get('goal')!r} where goal {i} comes (the goals are kept in order, each once)"
        bad = [k for k, v in [*entry["row"].items(), ("episode_seconds", entry.get("episode_seconds")),
                              *(("plan_seconds", v) for v in entry.get("plan_seconds", []))]
               if not isinstance(v, (bool, str)) and not (isinstance(v, (int, float)) and math.isfinite(v))]
        if bad:
            return f"(goal {i}) has a value that is not a finite number: {', '.join(sorted(set(bad)))}"
        if entry.get("check") != self._check(entry):
            return f"(goal {i}) does not match its check: it was changed after it was played, or kept for other " \
                   f"models or another run"
        return None

    def add(self, entry: dict) -> None:
        wrong = self._wrong(len(self.entries), {**entry, "check": self._check(entry)})
        if wrong:
            raise ValueError(f"{self.path or 'an evaluation'}: goal {len(self.entries)} {wrong}")
        self.entries.append({**entry, "check": self._check(entry)})
        if self.path is not None:
            cache.atomic_write_json(self.path, {"what": self.what, "entries": self.entries})


def summarise(rows: list[dict]) -> dict:
    """Success rate, goal count and mean final distance of per-goal rows (and, for
    pushing, the success rate by the every-box criterion)."""
    success = np.array([r["success"] for r in rows], dtype=float)
    dist = np.array([r["distance"] for r in rows])
    out = {"success_rate": float(success.mean()) if len(rows) else float("nan"),
           "n_goals": len(rows), "mean_final_distance": float(dist.mean()) if len(rows) else float("nan")}
    if rows and "success_every_box" in rows[0]:
        out["success_rate_every_box"] = float(np.mean([r["success_every_box"] for r in rows]))
    return out


def write_gif(path: Path, frames, goal_image, scale: int = 3) -> None:
    """An episode as a GIF: each real frame beside the goal image, upscaled."""
    import imageio.v3 as iio

    pad = np.full((goal_image.shape[0], 2, 3), 255, np.uint8)
    pics = [np.kron(np.concatenate([f, pad, goal_image], 1), np.ones((scale, scale, 1), np.uint8))
            for f in frames]
    cache.atomic_write_bytes(path, iio.imwrite("<bytes>", np.stack(pics), extension=".gif", duration=100, loop=0))
