"""Replaying committed goals: do the committed models, planning again here, give the
outcomes the records hold?

    python -m mbold verify --preset cpu --goals 3 [--results DIR]

For each record of the results folder whose runs ``REPLAYS`` can rebuild (a2's MBOLD
and its replanning ablation, b5's Visual Foresight, a3's reference controllers, b3's
GCBC, C.1's and C.2's distances planned with, C.3's Q-policy and MBOLD's actor, the
Q-distance variants of a1_ablations planned with, each told by what trained it, and
RIG's policy acting on its VAE's latents), the
controllers are built again from the record and the models it lists, read from
``results/<preset>/models`` and checked by their SHA-256 (no dataset is read and
nothing is trained), and play the record's first ``goals`` test goals with the
torch threads the record's rows name. A goal whose row names this machine's compute
path (``mbold.study.machine.label``: device, kernels, precision, threads) must give
its row exactly, or with its floats no further from the record's than ``ROUNDING``
(two CPU models that name the same path can differ in the last bits of MuJoCo's and
numpy's arithmetic, and the line says by how much); a goal played on another path,
or on one its row does not name, counts towards an agreement rate of the outcomes
(success or not). Not replayed: Dreamer (b2: its model is not kept) and SoRB (b4: its graph is drawn from the dataset).
"""
from __future__ import annotations

import logging
import re
from dataclasses import dataclass, field
from pathlib import Path

from mbold.study import records as records_
from mbold.study.presets import StudyError


ROUNDING = 1e-9
"""The relative difference allowed between a float of a goal's row and the same float played
again on the same compute path: on an AMD EPYC of CPU family 26, a3's scripted pushing
controller gave a final distance of 0.009359784220956933 where the record, made on another
AMD EPYC with AVX-512 BF16 and so of the same label, holds 0.009359784220956827 (1.1e-14
apart); anything a change of code or model makes is many orders larger."""


def rounding(recorded: dict, played: dict) -> float | None:
    """The largest relative difference of the floats of two rows that differ in floats only
    and by at most ``ROUNDING`` (0.0 for equal rows); None where they differ otherwise."""
    a, b = _outcome(recorded), _outcome(played)
    if a.keys() != b.keys():
        return None
    worst = 0.0
    for k, x in a.items():
        y = b[k]
        if x == y:
            continue
        if type(x) is not float or type(y) is not float:
            return None
        d = abs(x - y) / max(abs(x), abs(y))
        if not d <= ROUNDING:  # a NaN, or an infinity against a number, is a difference too
            return None
        worst = max(worst, d)
    return worst


@dataclass
class Replayed:
    """One evaluation of one run replayed: its goals' rows as recorded and as played here."""

    run: str
    evaluation: str
    recorded: list
    played: list = field(default_factory=list)
    here: str = ""

    def same_path(self, row: dict) -> bool:
        return path_of(row.get("machine", "")) == path_of(self.here)

    def exact(self) -> tuple[int, int]:
        """(goals whose row is given exactly, goals on this machine's path)."""
        pairs = self._on_path()
        return sum(_outcome(r) == _outcome(p) for r, p in pairs), len(pairs)

    def _on_path(self) -> list[tuple[dict, dict]]:
        """(recorded, played) of each goal whose row names this machine's path."""
        return [(r, p) for r, p in zip(self.recorded, self.played) if self.same_path(r)]

    def rounded(self) -> list[float]:
        """The relative differences of the goals on this machine's path given to within
        ``ROUNDING`` but not exactly."""
        return [d for r, p in self._on_path() if (d := rounding(r, p))]

    @property
    def ok(self) -> bool:
        """Whether every goal on this machine's path gave its row, exactly or to rounding."""
        return all(rounding(r, p) is not None for r, p in self._on_path())

    def agree(self) -> tuple[int, int]:
        """(goals of another path with the recorded success, goals of another path)."""
        pairs = [(r, p) for r, p in zip(self.recorded, self.played) if not self.same_path(r)]
        return sum(r["success"] == p["success"] for r, p in pairs), len(pairs)

    def line(self) -> str:
        (same, on), (agreed, off), near = self.exact(), self.agree(), self.rounded()
        rounded = (f" and {len(near)} to rounding (floats within {max(near):.1e} of the record's, relative)"
                   if near else "")
        parts = ([f"{same}/{on} goals exactly as recorded on this path{rounded}"] if on else []) + (
            [f"success as recorded on {agreed}/{off} goals of {_paths(self.recorded[:len(self.played)], self)}"]
            if off else [])
        head = f"{'ok  ' if self.ok else 'DIFF'}  {self.run} {self.evaluation}: "
        return head + "; ".join(parts + self.first_difference())

    def first_difference(self) -> list[str]:
        """Where the first goal on this path that gave neither its row nor its row to rounding
        differs: each value recorded, then as played here."""
        for r, p in self._on_path():
            if rounding(r, p) is None:
                a, b = _outcome(r), _outcome(p)
                said = [f"{k} {a.get(k)!r} recorded, {b.get(k)!r} here" for k in sorted(a.keys() | b.keys())
                        if a.get(k) != b.get(k)]
                return [f"goal {r.get('goal')}: " + ", ".join(said)]
        return []


def path_of(label: str) -> str:
    """The compute path of a machine's label: what its parentheses hold."""
    m = re.search(r"\((.*)\)\s*$", label or "")
    return m.group(1) if m else ""


def _paths(rows: list, replay: Replayed) -> str:
    seen = sorted({path_of(r.get("machine", "")) or "a path not named" for r in rows if not replay.same_path(r)})
    return "another path (" + "; ".join(seen) + ")"


def _outcome(row: dict) -> dict:
    return {k: v for k, v in row.items() if k != "machine"}


def _threads(rows: list) -> int | None:
    """The torch threads the rows' compute path names, where they all name the same."""
    seen = {m.group(1) for r in rows if (m := re.search(r"(\d+) threads?\)\s*$", r.get("machine", "")))}
    return int(seen.pop()) if len(seen) == 1 else None


class Models:
    """The models a preset's records list, read from its results folder by their SHA-256."""

    def __init__(self, results: Path, preset: str):
        self.folder, self.preset = Path(results) / preset, preset

    def record(self, notebook: str, task: str, seed: int) -> dict:
        return records_.read_record(self.folder, notebook, task, seed)

    def read(self, record: dict, prefix: str, learner, cfg):
        """``learner`` with the weights of the model under ``prefix`` that ``record`` lists."""
        from mbold.learning import train

        listed = [m for m in record.get("models", ()) if m["path"].startswith(prefix)]
        if len(listed) != 1:
            raise StudyError(f"{records_.of(record)}: its record lists {len(listed)} models under {prefix}, not one; "
                             f"a record of older code (before models were kept) cannot be replayed: run it again")
        records_.check_models(self.folder, {**record, "models": listed})
        quiet = [(lg, lg.level) for lg in (train.COSTS, train.MODELS)]  # what was read is said by the replay's lines
        for lg, _ in quiet:
            lg.setLevel(logging.WARNING)
        try:
            train.read_kept(learner, self.folder / listed[0]["path"], Path(listed[0]["path"]).stem, cfg)
        finally:
            for lg, level in quiet:
                lg.setLevel(level)
        return learner.eval()

    def video(self, a2: dict):
        from mbold.planning import video

        cfg = video.VideoConfig(**a2["video"]["config"])
        return self.read(a2, "models/video/", video.VideoLearner(cfg, _device()), cfg)

    def qdistance(self, record: dict, a1: dict):
        from mbold.distances import qfunction

        cfg = qfunction.QConfig(**a1["config"])
        return self.read(record, f"models/distances/q-{record['task']}-",
                         qfunction.QDistance(record["task"], cfg, _device()), cfg)

    def planner(self, rec: dict, cost, name: str, rows: list | None = None) -> dict:
        """A learned ``cost`` planned with as ``Session.plan`` plans it: MBOLD's video model
        and planner (the a2 record of the task and seed), the run's seed; its recorded
        ``rows`` (the record's ``per_goal`` unless given)."""
        from mbold.planning.cem import CEMConfig, CEMPlanner

        a2 = self.record("a2_mpc", rec["task"], rec["seed"])
        vid = self.video(a2)
        return {name: (lambda: CEMPlanner(rec["task"], vid.imagine, cost, CEMConfig(**a2["planner"]), seed=rec["seed"],
                                          name=name), rec["per_goal"] if rows is None else rows)}

    def kept_as(self, rec: dict, kind: str, name: str, cfg, module: str) -> str:
        """The path in the results of the model that ``mbold.learning.train.train``
        keeps for ``cfg`` in ``rec``'s run (its task, seed and dataset's settings): where
        a run finds it, so that a record's models are told apart by what trained them."""
        from types import SimpleNamespace

        from mbold.core import cache
        from mbold.data import dataset
        from mbold.learning import train
        from mbold.study.budget import collect_config

        data = collect_config(rec["params"]["study"], rec["task"])
        # the key dataset.collect writes in its meta.json
        stand_in = SimpleNamespace(task=rec["task"], meta={"key": {**data.key(), "code": cache.code_digest(dataset.__name__)}})
        run_dir = train.folder(kind, name, cfg, stand_in, rec["seed"], module, make=False, portable=True)
        return f"models/{run_dir.parent.name}/{run_dir.name}.safetensors"


def _device():
    from mbold.learning import train

    return train.device()


def _a2(models: Models, rec: dict) -> dict:
    from mbold.planning.cem import CEMConfig, CEMPlanner

    vid = models.video(rec)
    q = models.qdistance(rec, models.record("a1_distance", rec["task"], rec["seed"]))
    return {label: ((lambda cfg=CEMConfig(**run["planner"]): CEMPlanner(rec["task"], vid.imagine, q.cost, cfg,
                                                                         seed=rec["seed"], name="mbold")),
                    run["per_goal"]) for label, run in rec["runs"].items()}


def _b5(models: Models, rec: dict) -> dict:
    from mbold.planning.cem import pixel_cost

    return models.planner(rec, pixel_cost, "visual_foresight")


def _c1(models: Models, rec: dict) -> dict:
    from mbold.distances import vae

    cfg = vae.VAEConfig(**rec["config"])
    return models.planner(rec, models.read(rec, "models/distances/vae-", vae.VAE(cfg, _device()), cfg).cost,
                          "vae_distance")


def _c2(models: Models, rec: dict) -> dict:
    from mbold.distances import temporal

    cfg = temporal.TemporalConfig(**rec["config"])
    model = models.read(rec, "models/distances/temporal-", temporal.TemporalDistance(cfg, _device()), cfg)
    return models.planner(rec, model.cost, "temporal_distance")


def _b3(models: Models, rec: dict) -> dict:
    from mbold.policies import gcbc

    cfg = gcbc.GCBCConfig(**rec["config"])
    policy = models.read(rec, "models/policies/gcbc-", gcbc.GCBC(cfg, _device()), cfg)
    return {"gcbc": (lambda: policy, rec["per_goal"])}


def _b1(models: Models, rec: dict) -> dict:
    import math

    from mbold.distances import vae
    from mbold.learning.sb3 import SB3Learner
    from mbold.policies import rig

    vae_cfg, cfg, task = rig.VAEConfig(**rec["vae_config"]), rig.RIGConfig(**rec["config"]), rec["task"]
    encoder = models.read(rec, "models/distances/vae-", vae.VAE(vae_cfg, _device()), vae_cfg)
    chunk = math.gcd(cfg.eval_every, cfg.checkpoint_every)  # as rig.fit builds it: only the actor is read
    learner = SB3Learner(rig._sac(cfg, rig.LatentGoalEnv(task, encoder), rec["seed"], _device()), cfg.env_steps, chunk)
    models.read(rec, "models/policies/rig-", learner, cfg)
    return {"rig": (lambda: rig.RIG(learner.model, encoder), rec["per_goal"])}


def _c3(models: Models, rec: dict) -> dict:
    from mbold.policies import qpolicy

    task, cfg = rec["task"], qpolicy.QShooting.config(**rec["config"])
    q = models.read(rec, "models/distances/q-shooting-", qpolicy.QShooting(task, cfg, _device()), cfg)
    actor = models.qdistance(rec, models.record("a1_distance", task, rec["seed"]))
    return {"q_policy": (lambda: qpolicy.QPolicy(q, seed=rec["seed"]), rec["runs"]["q_policy"]["per_goal"]),
            "mbold_actor": (lambda: qpolicy.ActorPolicy(actor), rec["runs"]["mbold_actor"]["per_goal"])}


def _a3(models: Models, rec: dict) -> dict:
    from mbold.policies.scripted import NoOp, Scripted

    made = {"noop": NoOp, "scripted": Scripted}
    return {name: (made[name], o["per_goal"]) for name, o in rec["controllers"].items()}


def _a1_ablations(models: Models, rec: dict) -> dict:
    from mbold.distances import qfunction

    a1, out = models.record("a1_distance", rec["task"], rec["seed"]), {}
    for name, run in rec["runs"].items():
        cfg = qfunction.QConfig(**{**a1["config"], **qfunction.ABLATIONS[name]})
        path = models.kept_as(rec, "distances", qfunction.QDistance.cache_name, cfg, qfunction.__name__)
        q = models.read(rec, path, qfunction.QDistance(rec["task"], cfg, _device()), cfg)
        out.update(models.planner(rec, q.cost, f"mbold_{name}", run["per_goal"]))
    return out


REPLAYS = {"a2_mpc": _a2, "a1_ablations": _a1_ablations, "b1_rig": _b1, "b5_visual_foresight": _b5, "a3_environments": _a3, "b3_gcbc": _b3,
           "c1_vae_distance": _c1, "c2_temporal_distance": _c2, "c3_q_policy": _c3}


def verify(study, preset: str, goals: int = 3, notebooks=None, out=print, tasks=None, seeds=None) -> list[Replayed]:
    """Every replayable run of ``preset`` (of ``notebooks``, ``tasks`` and ``seeds``, if given)
    with a record in ``study``'s results, its first ``goals`` goals played again
    (``Replayed``), a line said for each. Each task's runs can be replayed by a
    process of its own, beside the others."""
    import torch

    from mbold.core import context
    from mbold.data.testgoals import GoalConfig, load_or_make
    from mbold.evaluate import evaluate
    from mbold.study.machine import label, machine

    if type(goals) is not int or goals < 1:
        raise StudyError(f"verify: --goals must be a positive number of goals, got {goals!r}")
    models, done, threads = Models(study.results, preset), [], torch.get_num_threads()
    unknown = sorted(set(notebooks or ()) - set(REPLAYS))
    if unknown:
        raise StudyError(f"verify: {unknown} cannot be replayed; the notebooks it replays are {sorted(REPLAYS)}")
    every = study.plan(preset)
    known = {r.task for r in every}
    if set(tasks or ()) - known:
        raise StudyError(f"verify: no task {sorted(set(tasks) - known)} in preset {preset!r}; its tasks are "
                         f"{sorted(t for t in known if t)}")
    known_seeds = {r.seed for r in every if r.seed is not None}
    if set(seeds or ()) - known_seeds:
        raise StudyError(f"verify: no seed {sorted(set(seeds) - known_seeds)} in preset {preset!r}; "
                         f"its seeds are {sorted(known_seeds)}")
    runs = [r for r in every if r.notebook in (notebooks or REPLAYS) and (not tasks or r.task in tasks)
            and (not seeds or r.seed in seeds) and study.paths(r)[1].exists()]
    if not runs:
        raise StudyError(f"verify: no record of {sorted(REPLAYS)} in {study.results / preset}: nothing to replay")
    state = study.status(every)
    for run in runs:
        try:  # the record checked (its seal, its run), the models it lists read
            rec = models.record(run.notebook, run.task, run.seed)
            study_params = rec["params"]["study"]
            with context.using(device=study_params.get("device", "auto")):
                replays = REPLAYS[run.notebook](models, rec)
        except (StudyError, OSError, KeyError, ValueError) as e:
            out(f"skip  {run.stem}: {e}")
            continue
        test_goals = load_or_make(GoalConfig(**{**study_params["goals"], "task": run.task}))
        with context.using(device=study_params.get("device", "auto"), progress=False):
            for name, (make, rows) in replays.items():
                torch.set_num_threads(_threads(rows[:goals]) or threads)
                replay = Replayed(run.stem, name, rows[:goals], here=label(machine()))
                replay.played = evaluate(run.task, make(), test_goals, limit=min(goals, len(rows)))
                done.append(replay)
                out(replay.line() + (f"  (the record is not up to date: {state[run.stem]})" if state[run.stem] else ""))
    torch.set_num_threads(threads)
    return done
