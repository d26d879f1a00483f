"""What the runs to do will need, estimated before any notebook starts: disk in the
cache, memory, time. ``check`` refuses a plan that needs more disk or memory than the
machine has, and one whose time estimate passes ``MAX_HOURS`` unless confirmed
(``python -m mbold run --yes``).

The estimates, and what they rest on:

- disk: a dataset not yet collected (``dataset.disk_needed``: the shards still to write
  and the joined arrays, at their peak, of ``dataset.episode_bytes`` each); the other
  artifacts (checkpoints, test goals, figures) are megabytes and are not counted;
- memory: a collection's workers each hold a shard twice (its episodes and their
  stacked arrays); every other run may build the k-NN table of negative goals over
  its dataset (``goals.KnnIndex``: 16 int64 neighbours per train frame, built by
  concatenation, and its float32 queries); the largest ``jobs`` of these run at once;
- time: a run's previous wall time where a record of it (this results folder's, else
  the checkout's) has one, else, for a collection, its frames at the rate the
  task's last collection recorded per worker; a run with neither is counted as unknown.
"""
from __future__ import annotations

import os
import shutil
from dataclasses import dataclass, field

from mbold.core import cache, settings
from mbold.data import dataset
from mbold.study.presets import StudyError

MAX_HOURS = 48.0  # past this the runner asks for --yes
KNN_BYTES_PER_FRAME = 16 * 8 * 2 + 7 * 4  # goals.KnnIndex: the neighbour table twice, the queries once
TRAIN_SHARE = 0.9  # Table 2: the train split's share of trajectories


@dataclass
class Estimate:
    disk: int = 0  # bytes to be written to the cache
    memory: int = 0  # bytes at once, the ``jobs`` largest runs together
    seconds: float = 0.0  # of the runs whose time is known, over the jobs in parallel
    unknown: list = field(default_factory=list)  # runs whose time is not known
    expected: dict = field(default_factory=dict)  # stem -> seconds, or None where not known
    datasets: dict = field(default_factory=dict)  # a3 stem -> (the file setting its size, episodes, bytes)

    def line(self) -> str:
        text = (f"estimate: {cache.size(self.disk)} to write to the cache, {cache.size(self.memory)} of memory at once, "
                f"{self.seconds / 3600:.1f} h")
        if self.unknown:
            text += f" and {len(self.unknown)} runs whose time is not known yet"
        return text


def estimate(study, todo: list, jobs: int) -> Estimate:
    """What the runs ``todo`` of ``study`` need."""
    est, memory = Estimate(), []
    cores = os.cpu_count() or 1
    for run in todo:
        shared = run.params.get("study", {})
        cfg = settings.build(dataset.CollectConfig, {**shared["dataset"], "task": run.task}) if "dataset" in shared \
            else None
        seconds = study.previous_wall_seconds(run)
        if run.notebook == "a3_environments":
            episodes, folder = cfg.episodes, dataset.dataset_folder(cfg)
            workers = run.params.get("evaluation", {}).get("workers") or max(1, cores // jobs)
            if not (folder / "meta.json").exists():
                need = dataset.disk_needed(cfg, folder)
                est.disk += need
                est.datasets[run.stem] = (run.params_file.with_name("study.yaml"), episodes, need)
                memory.append(workers * 2 * min(cfg.shard_size, episodes) * dataset.episode_bytes(run.task))
                rate = _collect_rate(study, run)
                if rate:  # the collection's time, whatever an earlier run of another size took
                    seconds = episodes * (dataset.EPISODE_STEPS + 1) / (rate * workers)
        elif cfg is not None:
            memory.append(int(TRAIN_SHARE * cfg.episodes * (dataset.EPISODE_STEPS + 1) * KNN_BYTES_PER_FRAME))
        est.expected[run.stem] = seconds
        if seconds is None:
            est.unknown.append(run.stem)
        else:
            est.seconds += seconds / max(1, min(jobs, len(todo)))
    est.memory = sum(sorted(memory, reverse=True)[:max(1, jobs)])
    return est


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
