"""The cluster path as a user who outgrows one machine takes it, on the part of the
paper preset's dry run that fits CI's budget: a scheduler and two workers started
with Dask's own command line on loopback, one holding a ``GPU`` resource as the
SLURM recipe gives it (docs/running.md), and the paper-dry preset's a3 and a1 runs
of one task (the appendix's dataset, Q-network and batch sizes, a few updates) run
through ``--scheduler`` with one cache and one results folder for all. Its records
are a local run's, the runs that ask for a device go to the GPU worker, and the
records carry what the projection of the paper preset reads."""
import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

from mbold.study.runner import ROOT

DASK = Path(sys.executable).with_name("dask")
PRESET = "paper-dry"
RUNS = ["--preset", PRESET, "--notebook", "a3_environments", "a1_distance", "--tasks", "reach"]


def runner(args: list, env: dict) -> str:
    out = subprocess.run([sys.executable, "-m", "mbold", "run", *RUNS, *args], env=env, cwd=ROOT, text=True,
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, timeout=900)
    assert out.returncode == 0, out.stdout[-3000:]
    return out.stdout


def records(results: Path) -> tuple[dict, dict]:
    return tuple(json.loads((results / PRESET / "records" / f"{nb}-reach-s0.json").read_text())
                 for nb in ("a3_environments", "a1_distance"))


def compared(results: Path) -> dict:
    """What a run computed, without its timings and provenance."""
    a3, a1 = records(results)
    return {"controllers": a3["controllers"], "dataset_episodes": a3["dataset"]["episodes"],
            "diagnostics": a1["diagnostics"],
            "final_log": {k: v for k, v in a1["final_log"].items() if k != "seconds"}}


def _scheduler_file(path):
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


@pytest.fixture
def cluster(tmp_path):
    """A scheduler and two one-thread workers, ``cpu0`` and ``gpu0`` (``GPU=1``)."""
    env = {**os.environ, "MBOLD_CACHE": str(tmp_path / "shared-cache"), "OMP_NUM_THREADS": "1",
           "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    file = tmp_path / "scheduler.json"
    procs = [subprocess.Popen([DASK, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                               "--scheduler-file", str(file)], env=env, cwd=tmp_path,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        deadline = time.time() + 60
        while time.time() < deadline and "address" not in (_scheduler_file(file) or {}):
            time.sleep(0.2)  # Dask writes the file in place: it can be seen empty, or half written
        address = json.loads(file.read_text())["address"]
        for name, extra in (("cpu0", []), ("gpu0", ["--resources", "GPU=1"])):
            procs.append(subprocess.Popen([DASK, "worker", "--scheduler-file", str(file), "--name", name,
                                           "--nthreads", "1", "--memory-limit", "0", "--no-dashboard", *extra],
                                          env=env, cwd=tmp_path, stdout=subprocess.DEVNULL,
                                          stderr=subprocess.DEVNULL))
        from distributed import Client

        with Client(address, timeout=60) as c:
            c.wait_for_workers(2, timeout=120)
        yield address, env
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            p.wait(timeout=30)


def test_a_run_through_the_cluster_is_a_local_run_with_device_runs_on_the_gpu_worker(cluster, tmp_path):
    address, env = cluster
    log = runner(["--scheduler", address, "--results", str(tmp_path / "shared-results")], env)
    on = dict(re.findall(r"\] (\S+) \.\.\. on worker (\S+)", log))
    assert on["a1_distance-reach-s0"] == "gpu0", log  # it trains: the plan asks for a device
    assert set(on) == {"a3_environments-reach-s0", "a1_distance-reach-s0"}, log
    local_env = {**env, "MBOLD_CACHE": str(tmp_path / "local-cache")}
    runner(["--jobs", "1", "--results", str(tmp_path / "local-results")], local_env)
    assert compared(tmp_path / "shared-results") == compared(tmp_path / "local-results")

    from mbold.report import tables

    a3, a1 = records(tmp_path / "shared-results")
    (q,) = a1["resources"]["learners"]
    assert q["config"] == "QConfig" and q["trained_here"] and q["updates"] == 6 and q["seconds_per_update"] > 0
    assert q["parameters"] == 796_431  # Table 2's critics and actor
    assert a1["resources"]["peak_host_mb"] > 100 and a1["resources"]["peak_device_mb"] is None
    per_learner, per_nb = tables.projection([a3, a1], ROOT, PRESET)
    assert per_learner["paper updates"].tolist() == [93_750]
    hours = per_nb.set_index("notebook")["paper hours"]
    assert hours["a1_distance"] > 15 * 93_750 * q["seconds_per_update"] / 3600 > 0  # 15 runs: 3 tasks x 5 seeds
    assert hours["a3_environments"] > 0


def test_dasks_own_logs_stay_at_warning_unless_asked_for(monkeypatch):
    import logging

    import distributed  # noqa: F401 (configures its loggers on import, at info)

    from mbold.study import scheduler

    monkeypatch.delenv("MBOLD_DASK_LOG", raising=False)
    scheduler._quiet_dask()
    assert logging.getLogger("distributed.scheduler").getEffectiveLevel() == logging.WARNING
    assert not logging.getLogger("distributed.nanny").isEnabledFor(logging.INFO)
    monkeypatch.setenv("MBOLD_DASK_LOG", "info")
    scheduler._quiet_dask()
    assert logging.getLogger("distributed.scheduler").isEnabledFor(logging.INFO)
    monkeypatch.setenv("MBOLD_DASK_LOG", "chatty")
    with pytest.raises(ValueError, match="MBOLD_DASK_LOG must be a logging level"):
        scheduler._quiet_dask()
    monkeypatch.delenv("MBOLD_DASK_LOG")
    scheduler._quiet_dask()


def test_a_scheduler_address_that_is_no_scheduler_or_one_without_workers_is_one_clear_line(monkeypatch):
    import socket
    import threading

    from distributed import LocalCluster

    from mbold.study import scheduler

    monkeypatch.setattr(scheduler, "CONNECT_SECONDS", 3.0)
    monkeypatch.setattr(scheduler, "WORKER_SECONDS", 2.0)
    server = socket.socket()  # a port that answers, but not as Dask does (a dashboard's)
    server.bind(("127.0.0.1", 0))
    server.listen()
    threading.Thread(target=lambda: [server.accept()[0].sendall(b"HTTP/1.1 200 OK\r\n\r\n") for _ in range(5)],
                     daemon=True).start()
    address = f"tcp://127.0.0.1:{server.getsockname()[1]}"
    with pytest.raises(scheduler.NoCluster, match=rf"no Dask scheduler answers at {address} within 3 s .*'Scheduler at:'"):
        with scheduler.client(1, address):
            pass
    server.close()
    with LocalCluster(n_workers=0, host="127.0.0.1", dashboard_address=None) as empty:
        with pytest.raises(scheduler.NoCluster, match=r"has no worker after 2 s: start workers with `dask worker tcp://"):
            with scheduler.client(1, empty.scheduler_address):
                pass
