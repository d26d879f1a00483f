"""What the runs to do will need, estimated before any notebook starts: disk in the
cache, memory, time. ``check`` refuses a plan that needs more disk or memory than the
machine has, and one whose time estimate passes ``MAX_HOURS`` unless confirmed
(``python -m mbold run --yes``).

The estimates, and what they rest on:

- disk: a dataset not yet collected, once, at the first run of its task in the plan
  (a3, or on a machine whose results hold a3's record, whichever run reads it first;
  ``dataset.disk_needed``: the shards still to write
  and the joined arrays, at their peak, of ``dataset.episode_bytes`` each); the other
  artifacts (checkpoints, test goals, figures) are megabytes and are not counted;
- memory: the peak resident memory the run's earlier record measured
  (``resources.peak_host_mb``), else what its parts hold: a collection's workers
  each hold a shard twice (its episodes and their stacked arrays); every other run
  may build the k-NN table of negative goals over its dataset (``goals.KnnIndex``: 16
  int64 neighbours per train frame, built by concatenation, and its float32
  queries); the largest ``jobs`` of these run at once;
- time: a run's earlier record (this results folder's, else the checkout's; else of
  another seed of its notebook and task) scaled to the run's own sizes (``Scale``:
  the one cost model, which the tables' projection of the paper preset uses too),
  else, for a collection, its frames at the rate the task's last collection recorded
  per worker; a run with neither is counted as unknown. A record of a run that was
  stopped and resumed keeps its last part's wall time; its evaluation's seconds count
  every goal, so a run's whole time is at least its learners' and its goals' together.
  A run stopped part way (its finished goals kept in ``progress/``) is counted without
  its learners (they were trained before its first goal) and less the seconds its
  kept goals took; one stopped in a learner's training (its checkpoint kept in the
  results, ``stopped_training``) less that learner's updates done, at their rate.
"""
from __future__ import annotations

import os
import re
import shutil
from dataclasses import dataclass, field, replace
from pathlib import Path

from mbold.core import cache, settings
from mbold.data import dataset
from mbold.study import presets
from mbold.study.manifest import NOTEBOOK
from mbold.study.presets import StudyError
from mbold.study.records import kept_goals, of, progress_dir, read_json

MAX_HOURS = 48.0  # past this the runner asks for --yes
KNN_BYTES_PER_FRAME = 16 * 8 * 2 + 7 * 4  # goals.KnnIndex: the neighbour table twice, the queries once
TRAIN_SHARE = 0.9  # Table 2: the train split's share of trajectories


def machine_kind(m: dict) -> str:
    """A kind of machine as the runner's log names it and the costs are told by: a
    ``machine.machine()`` block's CPU, device, ATen's kernels and what ``"auto"``
    precision means there (``AMD EPYC (cpu, AVX2, float32)``)."""
    return f"{m.get('cpu', '?')} ({m.get('device', '?')}, {m.get('aten_capability', '?')}, {m.get('auto_precision', '?')})"


@dataclass
class Estimate:
    disk: int = 0  # bytes to be written to the cache
    memory: int = 0  # bytes at once, the ``jobs`` largest runs together
    seconds: float = 0.0  # of the runs whose time is known, over the jobs in parallel
    unknown: list = field(default_factory=list)  # runs whose time is not known
    expected: dict = field(default_factory=dict)  # stem -> seconds, or None where not known
    datasets: dict = field(default_factory=dict)  # a3 stem -> (the file setting its size, episodes, bytes)
    measured: dict = field(default_factory=dict)  # stem -> (the CPU, the threads) of the record its time is from
    collections: dict = field(default_factory=dict)  # stem -> (task, episodes, bytes, workers, seconds or None): what it collects first
    resumes: dict = field(default_factory=dict)  # stem -> (learner, updates done, updates in all): training it goes on with

    def per_notebook(self) -> list[str]:
        """Per notebook, the runs to do, their hours one after the other and their
        core-hours (each run's hours times the threads its record ran with), and the
        CPU those records ran on."""
        rows: dict = {}
        for stem, seconds in self.expected.items():
            row = rows.setdefault(stem.split("-")[0], {"runs": 0, "unknown": 0, "s": 0.0, "core_s": 0.0, "on": set()})
            row["runs"] += 1
            if seconds is None:
                row["unknown"] += 1
                continue
            cpu, threads = self.measured.get(stem, ("this machine's rate of collection", os.cpu_count() or 1))
            row["s"] += seconds
            row["core_s"] += seconds * threads
            row["on"].add(cpu)
        return [f"  {nb}: {r['runs']} runs, {r['s'] / 3600:.1f} h, {r['core_s'] / 3600:.1f} core-hours"
                + (f" ({r['unknown']} not known yet)" if r["unknown"] else "")
                + (f", measured on {'; '.join(sorted(r['on']))}" if r["on"] else "") for nb, r in rows.items()]

    def collecting(self) -> list[str]:
        """Per dataset this machine's cache lacks: the run that collects it first, its size and time."""
        return [f"  {stem} collects the {task} dataset first: {episodes:,} episodes, {cache.size(need)}, "
                + (f"about {took / 60:.0f} min on {workers} worker{'s' * (workers != 1)}" if took is not None
                   else "its time not known yet")
                for stem, (task, episodes, need, workers, took) in self.collections.items()]

    def resuming(self, stem: str) -> str:
        """The training the stopped run ``stem`` goes on with (``resumes``), in words; "" where none."""
        if stem not in self.resumes:
            return ""
        learner, done, full = self.resumes[stem]
        return f"{learner} resumes from its checkpoint in the results, {done:,} of {full:,} updates done"

    def line(self) -> str:
        text = (f"estimate: {cache.size(self.disk)} to write to the cache, {cache.size(self.memory)} of memory at once, "
                f"{self.seconds / 3600:.1f} h")
        if self.unknown:
            text += f" and {len(self.unknown)} runs whose time is not known yet"
        return text


def collect_config(shared: dict, task: str | None) -> "dataset.CollectConfig | None":
    """The dataset a run of ``task`` reads by its study settings ``shared`` (its preset's
    ``study.yaml``, as a run's and a record's params keep them), or None for a study-wide run."""
    return settings.build(dataset.CollectConfig, {**shared["dataset"], "task": task}) if "dataset" in shared \
        else None


def read_data(run) -> "dataset.CollectConfig | None":
    """The dataset whose data ``run`` reads (``collect_config``), or None where it reads none: a
    study-wide run, or one whose notebook reads only its dataset's key (``Notebook.reads_data``)."""
    return collect_config(run.params.get("study", {}), run.task) if NOTEBOOK[run.notebook].reads_data else None


def missing_datasets(todo: list) -> dict:
    """The dataset folder of each run of ``todo`` (by stem) whose dataset is not collected yet."""
    configs = {r.stem: read_data(r) for r in todo}
    folders = {stem: dataset.dataset_folder(cfg) for stem, cfg in configs.items() if cfg is not None}
    return {stem: f for stem, f in folders.items() if not (f / "meta.json").exists()}


def estimate(study, todo: list, jobs: int) -> Estimate:
    """What the runs ``todo`` of ``study`` need."""
    est, memory, scales, shared_by_seeds = Estimate(), [], {}, set()
    cores, collected = os.cpu_count() or 1, set()
    missing = missing_datasets(todo)
    for run in todo:
        cfg = read_data(run)
        costs: dict = {}
        seconds = expected_seconds(study, run, scales, shared_by_seeds, est.measured, costs)
        results = study.records.results / run.preset
        spent = kept_seconds(results, run.stem)
        if seconds is not None and spent:  # resumed after its learners, with some goals played
            seconds = max(0.0, seconds - (costs[run.stem].trained if run.stem in costs else 0.0) - spent)
        stop = stopped_training(results, run.stem)
        row = next((r for r in costs[run.stem].learners if _unseeded(r["learner"]) == _unseeded(stop[0])), None) \
            if stop and run.stem in costs else None
        if seconds is not None and row is not None:  # goes on from its checkpoint: the updates done cost nothing
            full = row[f"{run.preset} updates"]
            done = min(stop[1], full)
            seconds = max(0.0, seconds - row["s per update"] * done)
            est.resumes[run.stem] = (stop[0], done, full)
        folder, held = missing.get(run.stem), [peak_bytes(study, run)]  # what it measured, its collection's, its k-NN table's
        if folder is not None and folder not in collected:  # the first run of the task collects it (plan order)
            collected.add(folder)
            episodes = cfg.episodes
            workers = (run.params.get("evaluation", {}).get("workers") if run.notebook == "a3_environments"
                       else None) or max(1, cores // jobs)
            need = dataset.disk_needed(cfg, folder)
            est.disk += need
            est.datasets[run.stem] = (run.params_file.with_name("study.yaml"), episodes, need)
            held.append(workers * 2 * min(cfg.shard_size, episodes) * dataset.episode_bytes(run.task))
            rate, took = _collect_rate(study, replace(run, notebook="a3_environments")), None
            if rate:  # the collection's time, whatever an earlier run of another size took
                took = episodes * (dataset.EPISODE_STEPS + 1) / (rate * workers)
                # a3's own time is its collection's; another run collects before its own work
                seconds = took if run.notebook == "a3_environments" else (None if seconds is None else seconds + took)
            est.collections[run.stem] = (run.task, episodes, need, workers, took)
        if cfg is not None and run.notebook != "a3_environments":
            held.append(int(TRAIN_SHARE * cfg.episodes * (dataset.EPISODE_STEPS + 1) * KNN_BYTES_PER_FRAME))
        memory.append(max(held))
        est.expected[run.stem] = seconds
        if seconds is None:
            est.unknown.append(run.stem)
        else:
            est.seconds += seconds / max(1, min(jobs, len(todo)))
    est.seconds = max(est.seconds, _longest_chain(todo, est.expected))  # the jobs wait for what they read
    est.memory = sum(sorted(memory, reverse=True)[:max(1, jobs)])
    return est


def _longest_chain(todo: list, expected: dict) -> float:
    """The seconds of the longest chain of runs of ``todo`` that read each other
    (``Presets.upstream``): however many jobs, the invocation takes at least that."""
    done: dict = {}
    for run in todo:  # plan order: a run after the runs it reads
        before = [done.get(u.stem, 0.0) for u in presets.Presets.upstream(run, todo)]
        done[run.stem] = (expected.get(run.stem) or 0.0) + max(before, default=0.0)
    return max(done.values(), default=0.0)


def fresh_collections(study, todo: list, jobs: int) -> list[str]:
    """What a machine with an empty cache would collect for the runs ``todo`` (``collections``)
    with the workers such a run has: ``cores // jobs``, this machine's cores; a3's own ``workers``."""
    cores = os.cpu_count() or 1
    return collections(study, todo, lambda run: max(1, cores // jobs))


def collections(study, todo: list, workers_of, missing_only: bool = False) -> list[str]:
    """Each dataset the runs ``todo`` read, once, at the first run that reads it (plan order):
    its episodes, its bytes at their peak and its time at the task's recorded rate per worker
    with the workers that run collects with (a3's own ``workers``, else ``workers_of(run)``).
    ``missing_only``: the datasets alone that this machine's cache lacks."""
    seen, out = set(), []
    for run in todo:
        cfg = read_data(run)
        if cfg is None or dataset.dataset_folder(cfg) in seen:
            continue
        seen.add(dataset.dataset_folder(cfg))
        if missing_only and (dataset.dataset_folder(cfg) / "meta.json").exists():
            continue
        workers = (run.params.get("evaluation", {}).get("workers") if run.notebook == "a3_environments"
                   else None) or workers_of(run)
        rate = _collect_rate(study, replace(run, notebook="a3_environments"))
        took = (f"about {cfg.episodes * (dataset.EPISODE_STEPS + 1) / (rate * workers) / 60:.0f} min on {workers} "
                f"worker{'s' * (workers != 1)}" if rate else "its time not known yet")
        out.append(f"  {run.stem}: the {run.task} dataset, {cfg.episodes:,} episodes, "
                   f"{cache.size(dataset.disk_needed(cfg))}, {took}")
    return out


def kept_learners(results: Path, rec: dict, shared_only: bool = False) -> set[str]:
    """The learners of a record whose models ``results`` keeps as the record lists them
    (the sidecar beside each names its learner): a run reads those rather than train them.
    ``shared_only``: those alone that the seeds of a task share (``PER_TASK``), for a run told
    from another seed's record, which trains its own of the others."""
    out = set()
    for m in rec.get("models") or []:
        side = read_json((Path(results) / m.get("path", "")).with_suffix(".json")) if m.get("path") else None
        if isinstance(side, dict) and side.get("sha256") == m.get("sha256") and side.get("learner") \
                and (not shared_only or side.get("config") in PER_TASK):
            out.add(side["learner"])
    return out


def kept_seconds(results: Path, stem: str) -> float:
    """The seconds the goals a stopped run kept (its ``progress/``) took to play."""
    return float(sum(e.get("episode_seconds") or 0.0 for entries in kept_goals(progress_dir(results, stem)).values()
                     for e in entries))


TRAINING_STOPPED = re.compile(r"(?P<learner>.+?): updates? (?P<next>\d+)\b")  # train.loop's OutOfTime


def stopped_training(results: Path, stem: str) -> tuple[str, int] | None:
    """The learner a run stopped at its deadline was training and the updates its
    checkpoint in the results holds, read from the run's stopped notebook
    (``progress/<stem>/stopped.ipynb``): ``mbold.learning.train``'s ``OutOfTime`` names
    the learner and the first update that did not start, after checkpointing the one
    before. None where the run stopped elsewhere (between goals) or kept no notebook."""
    nb = read_json(progress_dir(results, stem) / "stopped.ipynb")
    said = [o.get("evalue") or "" for c in (nb or {}).get("cells", []) if isinstance(c, dict)
            for o in c.get("outputs", []) if isinstance(o, dict) and o.get("ename") == "OutOfTime"]
    m = TRAINING_STOPPED.match(said[-1]) if said else None
    return (m["learner"], int(m["next"]) - 1) if m else None


def _unseeded(learner: str) -> str:
    """A learner's name without its seed (``Q-distance push s1``: ``Q-distance push``): a
    run's cost may be told from another seed's record."""
    return re.sub(r" s\d+$", "", learner)


def measured_records(study, run):
    """The records ``run``'s costs are told from (``records.earlier``: its own, else another
    seed's), of its own preset, then of the preset it derives from (``base``: a derived preset's
    run before it has a record of its own, told at its own sizes by ``Scale``)."""
    base = study.parameters.base(run.preset)
    found = [rec for rec in study.records.earlier(run, any_seed=True) if rec.get("notebook") == run.notebook]
    for preset in (run.preset, base):
        yield from (rec for rec in found if preset is not None and rec.get("preset", run.preset) == preset)


def peak_bytes(study, run) -> int:
    """The peak resident memory of the run's earlier record (``measured_records``), in bytes; 0 without one."""
    for rec in measured_records(study, run):
        peak = (rec.get("resources") or {}).get("peak_host_mb")
        if isinstance(peak, (int, float)):
            return int(peak * 2**20)
    return 0


def earlier_parts(folders: list, stem: str) -> float:
    """The seconds run ``stem`` ran before the invocation that last finished its record, which
    its record's wall time leaves out: by the runner's log (``runner.json``) of the first of
    ``folders`` where it finished, the invocations whose bound stopped it since its previous
    finish (the parts ``mbold.report.tables.run_times`` counts); 0 where no log says."""
    for folder in folders:
        log = read_json(Path(folder) / "runner.json")
        parts, before, finished = 0.0, 0.0, False
        for inv in log.get("invocations", []) if isinstance(log, dict) else []:
            parts += float((inv.get("stopped") or {}).get(stem, 0.0))
            if stem in (inv.get("runs") or {}):
                before, parts, finished = parts, 0.0, True
        if finished:
            return before
    return 0.0


def expected_seconds(study, run, scales: dict, shared_by_seeds: set, measured: dict | None = None,
                     costs: dict | None = None) -> float | None:
    """The run's time from its first record found of this preset (``records.earlier``:
    its own, else another seed's), scaled to the run's sizes (``Scale``: the preset's
    goals may have changed since); a learner shared by the
    seeds of a task counts once per (notebook, task) in ``shared_by_seeds``. A record's wall
    time counts its earlier parts (``earlier_parts``: a run resumed across invocations). A record
    without what scaling reads gives that time as it was; None without a record.
    ``measured`` gets the CPU and the threads of the record used, by the run's stem,
    ``costs`` its ``Cost`` (``trained``: the seconds of the learners it trains, shared ones included)."""
    for rec in measured_records(study, run):
        if not isinstance(rec.get("wall_seconds"), (int, float)):
            continue
        preset = rec.get("preset", run.preset)
        earlier = earlier_parts([study.records.results / preset, study.root / "results" / preset], of(rec))
        rec = {**rec, "wall_seconds": rec["wall_seconds"] + earlier}  # a resumed run: its parts before the last
        if measured is not None:
            where = rec.get("machine") or {}
            measured[run.stem] = (where.get("cpu", "an unknown CPU"), int(where.get("torch_threads") or 1))
        try:
            scale = scales.setdefault(run.preset, Scale(study.root, run.preset))
            other_seed = (rec.get("notebook"), rec.get("task"), rec.get("seed")) != (run.notebook, run.task, run.seed)
            cost = scale.cost(rec, kept=kept_learners(study.records.results / run.preset, rec, shared_only=other_seed))
        except (KeyError, TypeError, ValueError, StudyError):  # an older record, or one of a preset now gone
            return float(rec["wall_seconds"])
        once = (run.notebook, run.task) not in shared_by_seeds
        shared_by_seeds.add((run.notebook, run.task))
        if costs is not None:
            costs[run.stem] = replace(cost, trained=cost.trained + (cost.per_task if once else 0.0))
        return cost.per_run + (cost.per_task if once else 0.0)
    return None


def check(study, todo: list, jobs: int, confirmed: bool = False) -> Estimate:
    """The estimate of ``todo``, printed; a ``StudyError`` naming the parameter file
    when it needs more disk or memory than there is, or more than ``MAX_HOURS``
    without ``confirmed``."""
    est = estimate(study, todo, jobs)
    print(est.line(), flush=True)
    where = cache.root()  # the runner has made it (Study.check_folders)
    free = shutil.disk_usage(where).free
    if est.disk > free:
        stem, (path, episodes, need) = max(est.datasets.items(), key=lambda kv: kv[1][2])
        raise StudyError(f"{path}: dataset.episodes = {episodes}: the datasets to collect need {cache.size(est.disk)} in the cache "
                         f"({where}), and {cache.size(free)} are free ({stem} alone needs {cache.size(need)})")
    total = _memory()
    if total and est.memory > total:
        raise StudyError(f"the runs to do need about {cache.size(est.memory)} of memory at once, and this machine has "
                         f"{cache.size(total)}; fewer episodes or --jobs 1")
    if est.seconds > MAX_HOURS * 3600 and not confirmed:
        raise StudyError(f"the runs to do should take about {est.seconds / 3600:.0f} h here, past {MAX_HOURS:.0f} h; "
                         f"run again with --yes to go on")
    return est


def _collect_rate(study, run) -> float | None:
    """Frames per second per worker of the task's last collection on record."""
    for rec in study.records.earlier(run, any_seed=True):
        try:
            ds = rec["dataset"]
            return float(ds["collect_fps"]) / max(1, int(ds["collect_workers"]))
        except (KeyError, TypeError, ValueError):
            continue
    return None


def _memory() -> int | None:
    try:
        import psutil

        return int(psutil.virtual_memory().total)
    except Exception:  # noqa: BLE001 (no psutil: no memory check)
        return None


PER_TASK = ("VideoConfig",)  # learners trained once per task and shared by the seeds (A.2's video model)


def evaluation_seconds(r: dict) -> float:
    """The seconds a record says its run spent on the test goals: its
    ``eval_seconds``, else the sum of its planners' ``seconds`` (``runs``), else its
    planner's own (``seconds`` beside ``seconds_per_plan``), else 0."""
    if "eval_seconds" in r:
        return r["eval_seconds"]
    runs = [v["seconds"] for v in (r.get("runs") or {}).values() if isinstance(v, dict) and "seconds" in v]
    if runs:
        return float(sum(runs))
    return r.get("seconds", 0.0) if "seconds_per_plan" in r else 0.0


@dataclass
class Cost:
    """A run's time at another preset's sizes: ``per_run`` seconds (its own learners
    and the rest of its work), ``per_task`` (learners trained once per task and
    shared by the seeds), and a row per learner it trained."""

    per_run: float
    per_task: float
    learners: list
    trained: float = 0.0  # of ``per_run``, the learners' seconds


class Scale:
    """The study's one cost model: a record's wall time in parts, each scaled from the
    sizes of the record's own preset to those of ``target``.

    A learner the run trained: its seconds per update (``resources.learners``) times
    the target's count of the same config field (``iterations``, RIG's ``env_steps``).
    The rest of the wall time: the a3 notebook's all by the target's episodes against
    the record's; the time on test goals (``evaluation_seconds``) by the target's goals
    (``eval_goals`` where the notebook plans on those, else the test goals) against
    the goals the record's run acted on;
    SoRB's search graph by the target's pairs of graph frames against the pairs
    scored; the remainder (loading, diagnostics, a2's ladder and ranking, c3's
    evaluation: times the records do not give apart) as it was."""

    def __init__(self, root, target: str):
        self.presets, self.target = presets.Presets(Path(root)), target
        self.study = self.presets.study(target)
        self._own: dict = {}

    def cost(self, r: dict, kept=()) -> Cost:
        """``r``'s run at the target's sizes; the learners named in ``kept`` (their models in
        the results) are read, not trained, and cost nothing."""
        learners, per_run, per_task = self.learners(r, kept)
        trained = sum(m["seconds"] for m in r["resources"]["learners"] if m["trained_here"])
        whole = max(r["wall_seconds"], trained + evaluation_seconds(r))  # a part no log entry counts (an invocation cut off)
        return Cost(per_run + self.rest(r, max(whole - trained, 0.0)), per_task, learners, trained=per_run)

    def own(self, r: dict) -> dict:
        """The shared settings a record's run read (its ``params``), the others as its
        preset has them now."""
        if r["preset"] not in self._own:
            self._own[r["preset"]] = self.presets.study(r["preset"])[1]
        return {**self._own[r["preset"]], **((r.get("params") or {}).get("study") or {})}

    @staticmethod
    def goals(shared: dict, planned: bool):
        """The test goals a run of these shared settings acts on (``eval_goals`` where it plans on those)."""
        return (shared.get("eval_goals") if planned else None) or shared["goals"].get("n_goals", 100)

    def config(self, nb: str, config: str, task: str):
        """The target's config of class ``config`` from the settings of ``nb`` (or of
        the first notebook with a config of that class: a1_ablations trains with a1's),
        over those of the notebook whose config it extends (C.3's ``QShootingConfig``
        starts from a1's ``QConfig``, as its notebook starts from the a1 record's)."""
        for name in (nb, *NOTEBOOK):
            for group, ref in NOTEBOOK[name].configs().items():
                if ref.endswith(":" + config):
                    cls = presets.config_class(ref)
                    return settings.build(cls, {**self.extended(cls), **self.params(name, group)}, task)
        raise ValueError(f"{nb}: no notebook's settings have a config {config}")

    def params(self, nb: str, group: str) -> dict:
        return self.presets.load_params(self.target, nb, self.study)[1][group] or {}

    def extended(self, cls) -> dict:
        """The target's settings of the config ``cls`` derives from, where a notebook has one."""
        for name, notebook in NOTEBOOK.items():
            for group, ref in notebook.configs().items():
                base = presets.config_class(ref)
                if base is not cls and issubclass(cls, base):
                    return dict(self.params(name, group))
        return {}

    def learners(self, r: dict, kept=()) -> tuple[list, float, float]:
        """Each learner the run ``r`` trained, but those in ``kept``, at the target's count:
        (their rows, the seconds of those trained per run, of those trained once per task)."""
        rows, per_run, per_task = [], 0.0, 0.0
        for m in (m for m in r["resources"]["learners"] if m["trained_here"] and m["learner"] not in kept):
            full = getattr(self.config(r["notebook"], m["config"], r["task"]), m["count"])
            seconds = m["seconds_per_update"] * full
            rows.append({"notebook": r["notebook"], "learner": m["learner"], "parameters": m["parameters"],
                         "s per update": m["seconds_per_update"], f"{self.target} updates": full,
                         f"{self.target} hours": seconds / 3600})
            if m["config"] in PER_TASK:
                per_task += seconds
            else:
                per_run += seconds
        return rows, per_run, per_task

    def rest(self, r: dict, rest: float) -> float:
        """The run's time apart from training, ``rest``, at the target's sizes."""
        nb, own = r["notebook"], self.own(r)
        if nb == "a3_environments":
            return rest * self.study[1]["dataset"]["episodes"] / own["dataset"]["episodes"]
        planned = "eval_goals" in NOTEBOOK[nb].shared
        on_goals = min(evaluation_seconds(r), rest)
        graph = r.get("graph") if isinstance(r.get("graph"), dict) else {}
        search = min(graph.get("distance_seconds", 0.0), rest - on_goals)
        other = rest - on_goals - search
        ran = r.get("n_goals") if isinstance(r.get("n_goals"), int) and r["n_goals"] > 0 else self.goals(own, planned)
        out = other + on_goals * self.goals(self.study[1], planned) / ran
        if search:
            out += search * self.config(nb, "SoRBConfig", r["task"]).graph_size ** 2 / graph["pairs_scored"]
        return out
