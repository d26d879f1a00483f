"""The study's runs on Dask: one task per (notebook, task, seed) run, handed to the
cluster once the runs it reads (``Study.upstream``) have finished and a worker
thread is free, executed on Dask workers.

- By default a ``LocalCluster`` of ``jobs`` process workers with one thread each;
  each worker's notebooks compute with cores / jobs threads (``OMP_NUM_THREADS``
  in the worker's environment, which papermill's kernel inherits). On a machine with
  GPUs, one worker per GPU instead, each seeing only its own device
  (``CUDA_VISIBLE_DEVICES``) and holding one ``GPU`` resource.
- ``scheduler``: the address of a running Dask scheduler (a SLURM cluster started
  with ``dask-jobqueue``, or ``dask scheduler`` and ``dask worker`` by hand). Every
  worker must see the checkout, the results folder and the cache (``MBOLD_CACHE``)
  at the same paths.
- A run that trains on a device (the plan says which) asks for one ``GPU`` resource
  where the cluster's workers have one, so two such runs never share a GPU; the
  others go to any worker.
- Two runs never collect the same dataset at once: where a task's dataset is not in
  the cache (a new machine), the first of its runs to start collects it and the
  others of that task wait until it is there, while runs of other tasks go on.
- Among the runs ready, the one of highest priority starts first: the run on the
  longest remaining path of work through the runs that read it, in the seconds the
  runner expects of each (``fill``).
- Runs carry no Dask dependencies: Dask places a task next to its dependencies'
  results, so an hours-long run would hold every run that reads the same upstream
  in its worker's queue while the other workers idle (its work stealing does not
  move them: tasks of unknown duration look short).
- The scheduler is given the plan (the runs, what each waits for, their expected
  seconds, the dataset each reads that is not collected yet, the task a worker
  runs) and knows nothing else of the study.
- A worker that dies mid-run (killed, out of memory, its machine lost) is replaced
  and the scheduler gives the run to another worker (up to Dask's
  ``distributed.scheduler.allowed-failures`` times, 3 by default); the run starts
  again and its training resumes from the last checkpoint in the cache. A record
  is written only by a run that finished, to one path per run, so nothing is
  recorded twice.
- A failed run's dependants do not run; the other chains go on, and the first
  error is raised at the end.
- With a ``deadline``, no run starts within ``START_SECONDS`` of it; a run that
  stopped at it (its task returns ``{"stopped": why}``) is not an error, and what
  reads it waits for the next invocation.
- Dask's own logs (its scheduler, nannies and workers) are kept at warning level, so
  that what a run prints is the study's; ``MBOLD_DASK_LOG=info`` (or any level
  name) shows them.
"""
from __future__ import annotations

import contextlib
import importlib.util
import logging
import os
import sys
import time


TICK = 5.0  # seconds between looks at what the cluster is doing
LOOPBACK = "127.0.0.1"  # where a local cluster listens (scheduler, workers, dashboard)
CONNECT_SECONDS = 30.0  # how long a given scheduler has to answer
WORKER_SECONDS = 60.0  # and then to have a worker
START_SECONDS = 120.0  # no run starts closer than this to a deadline: its kernel, data and models take that to load
# Dask's settings for the runner's clusters (``client`` says why)
CONFIG = {"distributed.scheduler.worker-saturation": 1.0, "distributed.nanny.pre-spawn-environ": {},
          "distributed.worker.profile.enabled": False, "distributed.admin.tick.interval": "1s"}


class NoCluster(ValueError):
    """A scheduler that is not there, or has no worker (the runner prints it as one line)."""


@contextlib.contextmanager
def _remote(Client, address: str):
    """A client of the scheduler at ``address``; a ``NoCluster`` in one line when none
    answers there within ``CONNECT_SECONDS``, or when it has no worker after ``WORKER_SECONDS``."""
    try:
        c = Client(address, timeout=CONNECT_SECONDS)
    except Exception as e:  # noqa: BLE001 (whatever answers there is not a scheduler: it fails in many ways)
        raise NoCluster(f"no Dask scheduler answers at {address} within {CONNECT_SECONDS:.0f} s ({type(e).__name__}): "
                         f"give the address the scheduler prints as 'Scheduler at:' (tcp://host:8786 by default), "
                         f"not its dashboard's") from None
    try:
        try:
            c.wait_for_workers(1, timeout=WORKER_SECONDS)
        except TimeoutError:
            raise NoCluster(f"the Dask scheduler at {address} has no worker after {WORKER_SECONDS:.0f} s: start "
                             f"workers with `dask worker {address}` (docs/running.md)") from None
        yield c
    finally:
        c.close()


def _executing(c) -> dict:
    """Keys the workers are computing now, each with its worker's name
    (``Client.processing`` also lists the ones queued on a worker)."""
    def keys(dask_worker):
        return [(ts.key, str(dask_worker.name)) for ts in dask_worker.state.executing]

    return {k: w for ks in c.run(keys, on_error="ignore").values() if isinstance(ks, list) for k, w in ks}


def gpus() -> int:
    """GPUs on this machine (0 without CUDA)."""
    try:
        import torch

        return torch.cuda.device_count()
    except Exception:  # noqa: BLE001 (no torch, no driver: no GPU)
        return 0


@contextlib.contextmanager
def client(jobs: int, scheduler: str | None = None):
    """A Dask client: on ``scheduler`` when given, else on a local cluster of
    ``jobs`` one-thread process workers (one per GPU where there are GPUs)."""
    import dask
    from distributed import Client, LocalCluster, Nanny, SpecCluster

    # a worker holds no more runs than it has threads, so that the scheduler, not a
    # worker's queue, picks by priority; the workers' environment is ours alone (Dask's
    # MALLOC_TRIM_THRESHOLD_, inherited by the kernels, has training spend its time in
    # page faults); Dask's profiler and fast event-loop ticks take CPU from the runs
    # (benchmarks/dask_overhead.py measures both)
    dask.config.set(CONFIG)
    _quiet_dask()
    if scheduler:
        with _remote(Client, scheduler) as c:
            yield c
        return
    # every listener on loopback, on a free port: the scheduler serves its HTTP routes
    # (and, with bokeh, the dashboard) even without a dashboard, Dask binds them to every
    # interface unless told a host, and two studies on one machine must not collide
    host, dashboard = LOOPBACK, f"{LOOPBACK}:0"
    n_gpus = gpus()
    if n_gpus:
        workers = {f"gpu{i}": {"cls": Nanny, "options": {
            "nthreads": 1, "memory_limit": 0, "resources": {"GPU": 1}, "host": host,
            "env": {"CUDA_VISIBLE_DEVICES": str(i), "OMP_NUM_THREADS": _threads(n_gpus)}}}
            for i in range(n_gpus)}
        from distributed import Scheduler

        cluster = SpecCluster(workers=workers, scheduler={"cls": Scheduler, "options": {
            "host": host, "dashboard_address": dashboard, "dashboard": importlib.util.find_spec("bokeh") is not None}}, silence_logs=50)
    else:
        cluster = LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True, memory_limit=0,
                               host=host, dashboard_address=dashboard, silence_logs=50,
                               env={"OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS") or _threads(jobs)})
    with cluster, Client(cluster) as c:
        yield c


def _quiet_dask() -> None:
    """Dask's loggers, those it configured on import included, at ``MBOLD_DASK_LOG``'s
    level (warning unless asked for)."""
    level = os.environ.get("MBOLD_DASK_LOG", "warning").upper()
    if not isinstance(logging.getLevelName(level), int):
        raise ValueError(f"MBOLD_DASK_LOG must be a logging level (debug, info, warning, error), got {level.lower()!r}")
    for name in ["distributed", *logging.root.manager.loggerDict]:
        if name == "distributed" or name.startswith("distributed."):
            logging.getLogger(name).setLevel(level)


def _threads(workers: int) -> str:
    """Threads for each of ``workers`` workers sharing this machine's cores."""
    return str(max(1, (os.cpu_count() or 1) // workers))


def has_gpu_workers(c) -> bool:
    return any("GPU" in (w.get("resources") or {}) for w in c.scheduler_info()["workers"].values())


def fill(expected: dict, todo: list) -> dict:
    """Seconds for every run of ``todo``: ``expected``'s where known, else the mean of
    its notebook's known ones (another task or seed), else of every known one, else
    one second (nothing known: each run counts the same)."""
    known: dict[str, list[float]] = {}
    for run in todo:
        if expected.get(run.stem):
            known.setdefault(run.notebook, []).append(expected[run.stem])
    every = [t for times in known.values() for t in times]
    default = sum(every) / len(every) if every else 1.0
    return {run.stem: expected.get(run.stem) or (sum(known[run.notebook]) / len(known[run.notebook])
                                                 if run.notebook in known else default) for run in todo}


def priorities(todo: list, expected: dict, ups: dict) -> dict:
    """Each run's priority: the longest path of work from it to the end of the plan
    through the runs that read it (``ups``: each run's upstream runs, by stem), in the
    seconds ``expected`` gives each run (``fill``). The run on the longest
    remaining path goes first, so that a long run that nothing waits for still starts
    early."""
    readers: dict[str, list] = {run.stem: [] for run in todo}
    for run in todo:
        for u in ups[run.stem]:
            readers[u.stem].append(run)
    out: dict[str, float] = {}
    for run in reversed(todo):  # plan order puts a run after every run it reads
        out[run.stem] = expected[run.stem] + max((out[r.stem] for r in readers[run.stem]), default=0.0)
    return out


def time_left(todo: list, done: set, took: dict, jobs: int, started: dict | None = None,
              now: float | None = None) -> str:
    """The time the runs of ``todo`` not ``done`` should take over ``jobs`` workers,
    in words: each run's seconds in ``took`` (expected, or its wall time once it
    ended), else its notebook's mean of them, else every run's (``fill``), less what a
    run in flight has run since it began (``started``: its ``time.time()`` then; none
    below zero), naming how many runs are of notebooks that no run has timed yet."""
    pending, seconds = [r for r in todo if r.stem not in done], fill(took, todo)
    now, started = time.time() if now is None else now, started or {}
    left = sum(max(0.0, seconds[r.stem] - (now - started.get(r.stem, now))) for r in pending) \
        / max(1, min(jobs, len(pending)))
    timed = {r.notebook for r in todo if took.get(r.stem)}
    guessed = sum(r.notebook not in timed for r in pending)
    return f"about {left / 60:.0f} min left" + (
        f" ({guessed} of the {len(pending)} runs to go are of notebooks not timed yet, counted at the mean run)"
        if guessed else "")


def _threads_now(c) -> int:
    """Worker threads the cluster has now (workers may come and go)."""
    return sum(w.get("nthreads", 1) for w in c.scheduler_info()["workers"].values())


def to_start(waiting: list, done: set, ups: dict, prio: dict, free: int, collects=None, collecting=()) -> list:
    """The runs to hand to the cluster now: of those ``waiting`` whose upstream runs
    (``ups``, by stem) are all ``done``, the ``free`` of highest priority. ``collects(stem)``:
    the dataset folder a run would collect first (None when its dataset is there); a
    run waits while another run collects the same dataset (``collecting``, the
    folders of the runs in flight) or is started beside it now."""
    ready = sorted((r for r in waiting if all(u.stem in done for u in ups[r.stem])), key=lambda r: -prio[r.stem])
    chosen, busy = [], set(collecting)
    for run in ready:
        if len(chosen) >= free:
            break
        folder = collects(run.stem) if collects else None
        if folder is not None:
            if folder in busy:
                continue
            busy.add(folder)
        chosen.append(run)
    return chosen


def run_graph(todo: list, ups: dict, task, jobs: int, expected: dict, log, scheduler: str | None = None,
              status_every: float = 600.0, on_device: set = frozenset(), deadline: float | None = None,
              datasets: dict | None = None) -> list[dict]:
    """Execute ``todo`` (runs in plan order) on Dask; returns the records of the runs
    that finished, in the order they finished. ``ups``: each run's upstream runs
    within ``todo``, by stem; ``task(run)``: what a worker does with a run (picklable),
    returning its record; ``expected``: each run's seconds where known (None where
    not: ``fill`` gives it its notebook's mean); ``log``: the invocation's ``RunnerLog``
    (``done(stem, seconds)``, ``beat()``, ``stopped(stem, seconds)`` where it has it);
    ``on_device``: the stems of the runs that compute on a device;
    ``deadline`` (``time.time()`` seconds): no run starts within ``START_SECONDS`` of it;
    ``datasets``: by stem, the folder of each run's dataset not collected at the plan.
    A run goes to Dask once the runs it reads have finished and a worker thread is
    free, the ready run of highest priority first (no Dask dependencies: see above)."""
    from distributed import wait

    records, failed, done, halted = [], {}, set(), {}
    collects = _to_collect(datasets or {})
    took = dict(expected)  # the expected seconds, each replaced by the wall time once its run ends
    with client(jobs, scheduler) as c:
        if c.dashboard_link and (scheduler or importlib.util.find_spec("bokeh")):
            print(f"Dask dashboard: {c.dashboard_link}", flush=True)
        gpu = has_gpu_workers(c)
        prio = priorities(todo, fill(expected, todo), ups)
        waiting, futures, by_key = list(todo), {}, {}
        started, shown, beat = {}, time.time(), time.time()
        while len(done) < len(todo):
            _drop_behind_failures(waiting, ups, failed, done, halted)
            waiting = _unless_late(waiting, deadline, done, halted)
            in_flight = sum(stem not in done for stem in futures)
            collecting = {collects(stem) for stem in futures if stem not in done} - {None}
            ready = to_start(waiting, done, ups, prio, _threads_now(c) - in_flight, collects, collecting)
            for run in ready:
                waiting.remove(run)
                fut = c.submit(task, run, key=f"{run.stem}-{time.time_ns()}", pure=False, priority=prio[run.stem],
                               resources={"GPU": 1} if gpu and run.stem in on_device else None)
                futures[run.stem], by_key[fut.key] = fut, run
            _note_started(c, by_key, started, len(todo))
            finished = [r for r in todo if r.stem in futures and r.stem not in done and futures[r.stem].done()]
            for run in finished:
                done.add(run.stem)
                _collect(run, futures[run.stem], records, failed, log, took, halted, started)
                if run.stem not in failed and run.stem not in halted:
                    print(f"[{len(records)}/{len(todo)}] {run.stem} done in {took[run.stem]:.0f} s; "
                          f"{time_left(todo, done, took, jobs, started)}", flush=True)
            running = [f for stem, f in futures.items() if stem not in done]
            if not finished and running:
                with contextlib.suppress(TimeoutError):  # wakes at the first run to end
                    wait(running, timeout=TICK, return_when="FIRST_COMPLETED")
            elif not finished and waiting and not ready:
                time.sleep(TICK)  # nothing running and nothing ready: a worker is being replaced
            beat, shown = _periodically(log, started, done, beat, shown, status_every)
    first = [e for stem, e in failed.items() if not any(u.stem in failed for u in ups[stem])]
    if first:
        raise first[0]
    return records


def _periodically(log, started: dict, done: set, beat: float, shown: float, status_every: float):
    """The log's heartbeat once a minute, what is running every ``status_every``
    seconds; the times of the last of each."""
    now = time.time()
    if now - beat >= 60:
        beat = now
        log.beat()
    if now - shown >= status_every:
        shown = now
        _show_running(started, done)
    return beat, shown


def _to_collect(datasets: dict):
    """``to_start``'s ``collects``: the folder of ``datasets`` (by stem) a run would
    collect, until its dataset is there."""
    def collects(stem):
        folder = datasets.get(stem)
        return folder if folder is not None and not (folder / "meta.json").exists() else None
    return collects


def _unless_late(waiting: list, deadline: float | None, done: set, halted: dict) -> list:
    """``waiting``, or none of it within ``START_SECONDS`` of the ``deadline``: each
    counted done and ``halted``, not started."""
    if deadline is None or time.time() <= deadline - START_SECONDS:
        return waiting
    for run in waiting:
        done.add(run.stem)
        halted[run.stem] = "not started: the time is spent"
    return []


def _note_started(c, by_key: dict, started: dict, total: int) -> None:
    """Say each run a worker has begun computing since the last look, once, and when."""
    for key, worker in _executing(c).items():
        run = by_key.get(key)
        if run is not None and run.stem not in started:
            started[run.stem] = time.time()
            print(f"[{len(started)}/{total}] {run.stem} ... on worker {worker}", flush=True)


def _show_running(started: dict, done: set) -> None:
    now = time.time()
    going = [s for s in started if s not in done]
    if going:
        print("running: " + ", ".join(f"{s} ({(now - started[s]) / 60:.0f} min)" for s in going), flush=True)


def _drop_behind_failures(waiting: list, ups: dict, failed: dict, done: set, halted: dict) -> None:
    """Take the runs of ``waiting`` whose upstream run failed off it, each counted done
    and failed with a line saying why: they are not run. Those whose upstream run
    stopped at the deadline (``halted``) are not run either, and are no error."""
    for run in [r for r in waiting if any(u.stem in failed or u.stem in halted for u in ups[r.stem])]:
        waiting.remove(run)
        done.add(run.stem)
        because = next(u.stem for u in ups[run.stem] if u.stem in failed or u.stem in halted)
        if because in halted:
            halted[run.stem] = f"not started: {because} stopped at the deadline"
            continue
        failed[run.stem] = RuntimeError(f"{run.stem} not run: {because} failed")
        print(f"{run.stem} not run: {because} failed", file=sys.stderr, flush=True)


def _collect(run, fut, records: list, failed: dict, log, took: dict, halted: dict, started: dict) -> None:
    """The outcome of ``run``'s finished future: its record appended to ``records`` (its
    wall time logged and put in ``took``), its error in ``failed``, or why it stopped
    at the deadline in ``halted``, said, and the seconds it ran since it ``started``
    logged where the log keeps stopped runs (``stopped``)."""
    if fut.status != "finished":
        failed[run.stem] = fut.exception() if fut.status == "error" else RuntimeError(f"{run.stem}: {fut.status}")
        print(f"{run.stem} failed: {failed[run.stem]}", file=sys.stderr, flush=True)
        return
    rec = fut.result()
    if "stopped" in rec:
        halted[run.stem] = rec["stopped"]
        print(rec["stopped"], flush=True)
        if run.stem in started and hasattr(log, "stopped"):
            log.stopped(run.stem, time.time() - started[run.stem])
        return
    records.append(rec)
    log.done(run.stem, rec["wall_seconds"])
    took[run.stem] = rec["wall_seconds"]
