"""The study's runner: presets of parameter files, executed notebooks, records.

    python -m mbold run --preset cpu [--notebook NAME ...] [--tasks T ...] [--seeds S ...] [--force]
                        [--jobs N | --scheduler ADDRESS] [--results DIR] [--yes] [--for 2h20m]
    python -m mbold plan --preset cpu [--results DIR]
    python -m mbold verify --preset cpu [--goals 3] [--notebook NAME ...] [--results DIR]   (mbold.study.verify)
    python -m mbold requalify --preset cpu [--goals 2] [--rows 2] [--for 1h]            (mbold.study.requalify)

For each run of a preset (``mbold.study.presets``: one per notebook, task and seed) the
runner executes ``notebooks/<name>.py`` with papermill (``mbold.study.execution``) and writes

    results/<preset>/notebooks/<name>-<task>-s<seed>.ipynb   the executed notebook
    results/<preset>/records/<name>-<task>-s<seed>.json      its result record

A run that is up to date (``mbold.study.records``) is skipped; ``plan`` lists each run with
the reason it is not. Before any run starts, the runner checks that the results
folder and the cache can be written to and estimates what the runs need
(``mbold.study.budget``). The runs execute on Dask (``mbold.study.scheduler``), each once the
runs it reads have finished. One runner at a time works on a results folder and on
a cache (a file lock on each; a second runner waits, saying which lock it waits for).
Large artifacts live in the cache (``mbold.core.cache``), so a rerun reuses what earlier
runs computed; what outlives the machine lives in the results: the trained models
(``results/<preset>/models``) and a stopped run's finished goals
(``results/<preset>/progress``), from which any machine goes on.

``--for 2h20m`` bounds an invocation: no run starts in its last two minutes, no kept
goal and no stretch of training that would not end in time starts (``mbold.core.context``),
a training stopped by it leaves its checkpoint in the results; the runner then says
what it kept and what is left, and exits with ``EXIT_MORE`` (75) until an invocation
finds the selection done (0). The same command, run again here or on another machine
with the same results, goes on.
"""
from __future__ import annotations

import argparse
import contextlib
import functools
import logging
import os
import re
import sys
import tempfile
import time
from pathlib import Path

from mbold.core import cache
from mbold.envs import TASKS
from mbold.study import budget, scheduler as dask_runs
from mbold.study.scheduler import NoCluster
from mbold.study.execution import Stopped, execute
from mbold.study.presets import NOTEBOOK, NOTEBOOKS, Presets, Run, StudyError
from mbold.study.records import VERIFIED, Records, RunnerLog, unverified

ROOT = Path(__file__).resolve().parents[2]
STATUS_EVERY = 600  # seconds between the parallel runner's lines on what is running
EXIT_MORE = 75  # sysexits' EX_TEMPFAIL: a bounded invocation stopped with runs left to do; run it again


class Study:
    """The checkout at ``root`` (its notebooks and presets) with the results folder
    ``results`` (default: the checkout's ``results/``), made absolute once."""

    def __init__(self, root: Path = ROOT, results: Path | None = None):
        self.root = Path(root)
        # absolute once: the kernels run in the checkout, the runner wherever it was started
        self.results = Path(results).expanduser().resolve() if results else self.root / "results"
        self.parameters = Presets(self.root)
        self.records = Records(self.results, self.root)
        self.left: list[Run] = []  # the runs of the selection a bounded invocation left to do
        self.estimate: budget.Estimate | None = None  # what the last invocation estimated before it ran

    # --- presets (mbold.study.presets) and records (mbold.study.records) -------------------------
    def presets(self) -> list[str]:
        return self.parameters.presets()

    def notebook_defaults(self, name: str) -> dict:
        return self.parameters.notebook_defaults(name)

    def plan(self, preset: str, notebooks=None, tasks=None, seeds=None) -> list[Run]:
        return self.parameters.plan(preset, notebooks, tasks, seeds)

    upstream = staticmethod(Presets.upstream)

    def paths(self, run: Run) -> tuple[Path, Path]:
        return self.records.paths(run)

    def status(self, runs: list[Run]) -> dict[str, str]:
        return self.records.status(runs)

    def execute(self, run: Run, progress: bool = True, upstream: list[Run] = ()) -> dict:
        return execute(self.records, run, progress, upstream)

    # --- running ------------------------------------------------------------------
    def run(self, preset: str, notebooks=None, tasks=None, seeds=None, force: bool = False,
            progress: bool = True, jobs: int = 1, scheduler: str | None = None, yes: bool = False,
            seconds: float | None = None) -> list[dict]:
        """Execute the selection's runs that are not up to date on Dask
        (``mbold.study.scheduler``): a local cluster of ``jobs`` workers, or the cluster of
        ``scheduler``. A run starts once the runs it reads (``READS``) of its task and
        seed have finished (a study-wide run, once all others have); among the runs
        ready, the one on the longest remaining path of work goes first. Each
        of ``jobs`` local workers computes with ``cores // jobs`` threads. A failed
        run's dependants do not run; the others do, then the first error is raised.
        Before any run starts, what the runs to do need is estimated (``mbold.study.budget``):
        more disk or memory than there is is refused, more than ``budget.MAX_HOURS``
        needs ``yes`` unless the invocation is bounded by ``seconds`` (``--for``).
        """
        if type(jobs) is not int or jobs < 1:
            raise StudyError(f"jobs must be a positive integer, got {jobs!r}")
        if seconds is not None and seconds <= dask_runs.START_SECONDS:
            raise StudyError(f"--for must be longer than {dask_runs.START_SECONDS:.0f} s, got {seconds!r} seconds: no "
                             f"run starts in an invocation's last {dask_runs.START_SECONDS:.0f} s, so a shorter bound "
                             f"would start none and exit {EXIT_MORE} every time")
        deadline = time.time() + seconds if seconds is not None else None
        runs = self.plan(preset, notebooks, tasks, seeds)
        self.check_folders(preset)
        with self.locks(preset):
            return self._run(preset, runs, force, progress, jobs, scheduler, yes, deadline)

    def _run(self, preset: str, runs: list, force: bool, progress: bool, jobs: int,
             scheduler: str | None, yes: bool = False, deadline: float | None = None) -> list[dict]:
        full = self.plan(preset)
        state = self.status(full)
        todo = [r for r in runs if force or state[r.stem]]
        RunnerLog.load(self.results / preset / "runner.json")  # an unreadable log is named even with nothing to do
        if not todo:
            print(f"preset {preset}: all {len(runs)} runs are up to date; replay a few goals of each from the "
                  f"models in the results with `python -m mbold verify --preset {preset}`, or make them again from "
                  f"nothing with `python -m mbold run --preset {preset} --results <another folder>`", flush=True)
            return []
        self.check_base(todo)
        changed = [r for r in todo if state[r.stem].startswith("code changed")]
        if changed and not force:
            print(f"preset {preset}: {len(changed)} of the runs to do changed in code alone; `python -m mbold "
                  f"requalify --preset {preset}` replays them instead, and seals again those that compute as "
                  f"recorded", flush=True)
        print(f"preset {preset}: {len(runs)} runs, {len(runs) - len(todo)} up to date, {len(todo)} to run"
              + (f", {jobs} at a time" if jobs > 1 and len(todo) > 1 else ""), flush=True)
        est = self.estimate = budget.check(self, todo, jobs, confirmed=yes or deadline is not None)
        ups = {r.stem: self.upstream(r, todo) for r in todo}  # what each run waits for
        # whose fingerprints its record keeps: its preset's runs it reads, and its base preset's
        reads = {r.stem: [*self.upstream(r, full), *self.parameters.base_upstream(r)] for r in todo}
        task = functools.partial(_execute, self.root, self.results, progress and jobs == 1, reads, deadline, force)
        log = InvocationLog(self.results / preset / "runner.json", jobs, local=scheduler is None)
        try:
            done = dask_runs.run_graph(todo, ups, task, jobs, est.expected, log, scheduler, STATUS_EVERY,
                                       on_device={r.stem for r in todo if NOTEBOOK[r.notebook].device},
                                       deadline=deadline, datasets=budget.missing_datasets(todo))
        finally:
            log.beat()
        if deadline is not None:
            self.left = self.report_left(preset, runs, jobs)
        return done

    def check_base(self, todo: list) -> None:
        """A ``StudyError`` naming the first run of ``todo`` that reads a base preset's run
        (``Presets.base_upstream``) that is not up to date, and why: that preset's runs are
        made by its own invocations, never by this one's."""
        states: dict = {}
        for run in todo:
            for u in self.parameters.base_upstream(run):
                if u.preset not in states:
                    states[u.preset] = self.status(self.parameters.whole_plan(u.preset))
                if states[u.preset][u.stem]:
                    raise StudyError(f"{run.stem} reads {u.preset}/{u.stem}, which is not up to date "
                                     f"({states[u.preset][u.stem]}): `python -m mbold plan --preset {u.preset}` says "
                                     f"what to do first")

    def report_left(self, preset: str, runs: list, jobs: int) -> list[Run]:
        """What a bounded invocation leaves of ``runs``, said: the runs to do, what each
        stopped one kept, the time they should take, and how to go on."""
        state = self.status(self.plan(preset))
        left = [r for r in runs if state[r.stem]]
        if not left:
            print(f"preset {preset}: every run of the selection is done", flush=True)
            return []
        est = budget.estimate(self, left, jobs)
        kept = [f"  {r.stem}: {k}" for r in left
                if (k := "; ".join(filter(None, (self.records.kept(r), est.resuming(r.stem)))))]
        print(f"preset {preset}: stopped at the time bound with {len(left)} runs to do; {est.line()}", *kept,
              "run the same command again, here or on any machine with these results, to go on", sep="\n", flush=True)
        return left

    def check_folders(self, preset: str) -> None:
        """The results folder and the cache are folders this process can write to."""
        for folder, what in ((self.results / preset, "the results folder (--results)"),
                             (cache.root(), "the cache (MBOLD_CACHE)")):
            above = next((p for p in [folder, *folder.parents] if p.exists()), None)
            if above is not None and not above.is_dir():
                raise StudyError(f"{what} {folder}: {above} is a file, not a folder")
            try:
                folder.mkdir(parents=True, exist_ok=True)
                with tempfile.TemporaryFile(dir=folder):
                    pass
            except OSError as e:
                raise StudyError(f"{what} {folder}: cannot be written to ({e.strerror or e})") from e

    def locks(self, preset: str):
        """The results folder's and the cache's locks, held for a whole invocation; a
        second runner says which one it waits for, and waits."""

        from filelock import FileLock, Timeout

        stack = contextlib.ExitStack()
        for folder in (self.results / preset, cache.root()):
            folder.mkdir(parents=True, exist_ok=True)
            lock = FileLock(str(folder / ".runner.lock"))
            try:
                lock.acquire(timeout=0)
            except Timeout:
                print(f"another runner holds {folder / '.runner.lock'}; waiting for it to finish", flush=True)
                lock.acquire()
            stack.callback(lock.release)
        return stack


def _execute(root: Path, results: Path, progress: bool, reads: dict, deadline: float | None, force: bool,
             run: Run) -> dict:
    """A Dask worker's task: one run, its output streamed when ``progress`` (``force``: its
    models made again, ``execution.execute``); a run stopped at the ``deadline`` returns
    ``{"stopped": why}``."""
    if progress:

        logging.basicConfig(level=logging.INFO, format="%(message)s")
        for noisy in ("traitlets", "asyncio", "distributed"):
            logging.getLogger(noisy).setLevel(logging.ERROR)
    try:
        return execute(Records(results, root), run, progress, reads[run.stem], deadline, force)
    except Stopped as e:
        return {"stopped": str(e)}


class InvocationLog(RunnerLog):
    """The runner's log of this invocation, with the runs its bound stopped and the
    seconds each ran before it did (``stopped``: a run's time over every invocation
    is its record's wall time and these), and, where it runs them on a local
    cluster, the machine and compute path they ran on (``machine``: the CPU, the
    device, ATen's kernels and what ``"auto"`` precision means there), so that the
    study's time can be told per kind of machine, and ``label``: the same with each
    run's threads (its cores over the jobs), as its kept goals' rows name it."""

    def __init__(self, path: Path, jobs: int, local: bool = True):
        super().__init__(path, jobs)
        if local:
            from mbold.study import machine

            here = machine.machine()
            self.entry["machine"] = budget.machine_kind(here)
            self.entry["label"] = machine.label({**here, "torch_threads": max(1, (os.cpu_count() or 1) // jobs)})
            self.beat()

    def stopped(self, stem: str, seconds: float) -> None:
        self.entry.setdefault("stopped", {})[stem] = round(seconds, 1)
        self.beat()


def duration(text: str) -> float:
    """Seconds of a duration such as ``2h20m``, ``90m``, ``1h``, ``45s`` or ``3600``."""

    m = re.fullmatch(r"\s*(?:(\d+(?:\.\d+)?)h)?\s*(?:(\d+(?:\.\d+)?)m)?\s*(?:(\d+(?:\.\d+)?)s?)?\s*", text)
    if not text.strip() or m is None or not any(m.groups()):
        raise argparse.ArgumentTypeError(f"not a duration: {text!r} (write it as 2h20m, 90m, 45s or 3600)")
    h, mins, secs = (float(g) if g else 0.0 for g in m.groups())
    return h * 3600 + mins * 60 + secs


def plan(study: Study, preset: str) -> int:
    """``python -m mbold plan``: each run of ``preset``, done or to do and why, with what
    a stopped run kept, and the time the runs to do should take."""
    from mbold.study import requalify

    runs = study.plan(preset)
    state = study.status(runs)
    waiting = {r.stem for r in requalify.candidates(study, runs, state)}
    lines = []
    for run in runs:
        why = state[run.stem]
        refused = requalify.refusal(study.results, run) if run.stem in waiting else ""
        if refused:
            waiting.discard(run.stem)
            why += f"; its requalification found {refused}"
        lines.append((run, why))
    todo = [r for r in runs if state[r.stem] and r.stem not in waiting]
    est = budget.estimate(study, todo, jobs=1) if todo else budget.Estimate()
    for run, why in lines:
        kept = "; ".join(filter(None, (study.records.kept(run), est.resuming(run.stem))))
        label = "done " if not why else "requalify" if run.stem in waiting else "todo "
        print(f"{label} {run.stem}" + (f"  ({why}{'; ' + kept if kept else ''})" if why else ""))
    if waiting:
        print(f"{len(waiting)} runs changed in code alone: python -m mbold requalify --preset {preset} replays them "
              f"instead of running them again")
        print(*requalify.outlook(study, [r for r in runs if r.stem in waiting], runs), sep="\n")
    if todo:
        print(est.line() + " (one run at a time)", *est.per_notebook(), sep="\n")
        if est.collections:
            print(f"this machine's cache ({cache.root()}) lacks {len(est.collections)} dataset(s):",
                  *est.collecting(), sep="\n")
        fresh = budget.fresh_collections(study, todo, jobs=1)
        if fresh:
            print("a machine with an empty cache would collect, before the runs that read them:", *fresh, sep="\n")
    recorded = [r.stem for r in runs if r.task is not None and not state[r.stem]]
    never = unverified(study.results / preset, recorded)
    if never:
        print(f"{len(never)} of the {len(recorded)} records up to date are not vouched for by this checkout's "
              f"verify report ({study.results / preset / VERIFIED}: never replayed, replayed as another record, or "
              f"found to differ): python -m mbold verify --preset {preset}")
    return 0


def parser() -> argparse.ArgumentParser:
    """The command line of ``python -m mbold``: run, plan, verify, requalify."""
    ap = argparse.ArgumentParser(prog="python -m mbold", description="Run the MBOLD study's notebooks.")
    sub = ap.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="execute the notebooks of a preset")
    r.add_argument("--preset", default="cpu", help="folder of params/ (smoke, cpu, paper)")
    r.add_argument("--notebook", nargs="+", help=f"only these notebooks, of {list(NOTEBOOKS)}")
    r.add_argument("--tasks", nargs="+", help=f"only these tasks, of {list(TASKS)}")
    r.add_argument("--seeds", nargs="+", type=int, help="only these seeds")
    r.add_argument("--force", action="store_true", help="rerun runs that are up to date")
    r.add_argument("--results", help="results folder (default: results/ of the checkout)")
    r.add_argument("--jobs", type=int, default=1,
                   help="Dask workers of the local cluster, each running one run at a time with cores/jobs threads "
                        "(default 1; the cpu preset is timed with 2; with GPUs: one worker per GPU)")
    r.add_argument("--scheduler", help="address of a running Dask scheduler to use instead of a local cluster "
                                       "(every worker must see this checkout, --results and MBOLD_CACHE)")
    r.add_argument("--yes", action="store_true",
                   help="go on when the runs to do should take longer than the runner's limit (mbold.study.budget)")
    r.add_argument("--for", dest="bound", type=duration, metavar="TIME",
                   help="stop starting goals, training and runs so as to end within TIME (2h20m, 90m): what "
                        f"is finished is kept in the results; exits {EXIT_MORE} while runs are left, so that the "
                        "same command, run again anywhere with these results, goes on")
    p = sub.add_parser("plan", help="list the runs of a preset, whether they are up to date, and why not")
    p.add_argument("--preset", default="cpu")
    p.add_argument("--results", help="results folder (default: results/ of the checkout)")
    v = sub.add_parser("verify", help="play the first goals of every recorded run again, its notebook reading the "
                                      "models in the results, and compare each outcome with its record")
    v.add_argument("--preset", default="cpu")
    v.add_argument("--goals", type=int, default=3, help="goals replayed per evaluation (default 3)")
    v.add_argument("--notebook", nargs="+", help="only these notebooks (default: every one it can replay)")
    v.add_argument("--tasks", nargs="+", help=f"only these tasks, of {list(TASKS)} (one process per task runs "
                                               "them side by side)")
    v.add_argument("--seeds", nargs="+", type=int, help="only these seeds")
    v.add_argument("--results", help="results folder (default: results/ of the checkout)")
    q = sub.add_parser("requalify", help="replay the runs whose library code alone changed (their first goals and "
                                         "learner updates) and seal again those that compute as recorded")
    q.add_argument("--preset", default="cpu")
    q.add_argument("--goals", type=int, default=2, help="goals replayed per evaluation (default 2)")
    q.add_argument("--rows", type=int, default=2, help="training-log rows replayed per learner (default 2)")
    q.add_argument("--notebook", nargs="+", help=f"only these notebooks, of {list(NOTEBOOKS)}")
    q.add_argument("--tasks", nargs="+", help=f"only these tasks, of {list(TASKS)}")
    q.add_argument("--seeds", nargs="+", type=int, help="only these seeds")
    q.add_argument("--results", help="results folder (default: results/ of the checkout)")
    q.add_argument("--for", dest="bound", type=duration, metavar="TIME", help="start no replay after TIME less the "
                                                                              "longest replay so far")
    return ap


def main(argv=None) -> int:
    args = parser().parse_args(argv)

    logging.basicConfig(level=logging.INFO, format="%(message)s")
    for noisy in ("traitlets", "asyncio", "distributed", "tornado", "bokeh",
                  *(("papermill",) if args.command in ("requalify", "verify") else ())):
        logging.getLogger(noisy).setLevel(logging.ERROR)
    try:
        if args.command == "verify":
            from mbold.study.verify import verify

            replays = verify(Study(results=args.results), args.preset, args.goals, args.notebook, tasks=args.tasks,
                             seeds=args.seeds)
            return 0 if all(r.ok for r in replays) else 1
        if args.command == "requalify":
            from mbold.study.requalify import requalify

            said = requalify(Study(results=args.results), args.preset, args.goals, args.rows, args.notebook,
                             args.tasks, args.seeds, seconds=args.bound)
            return 1 if any(v.startswith(("refused", "failed")) for v in said.values()) else 0
        if args.command == "plan":
            return plan(Study(results=args.results), args.preset)
        study = Study(results=args.results)
        study.run(args.preset, args.notebook, args.tasks, args.seeds, args.force,
                  jobs=args.jobs, scheduler=args.scheduler, yes=args.yes, seconds=args.bound)
        if study.left:
            return EXIT_MORE
    except (StudyError, NoCluster) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0
