import os
import tempfile

import pytest

# Tests never touch the user's cache: one fresh cache per test session.
os.environ["MBOLD_CACHE"] = tempfile.mkdtemp(prefix="mbold-test-cache-")

import mbold  # noqa: E402,F401  (selects the EGL backend before mujoco is imported)


ORDER = {"test_smoke.py": 0, "test_smoke_bounded.py": 2, "test_smoke_scale.py": 2, "test_smoke_replays.py": 2}  # any other file: 1


def pytest_collection_modifyitems(config, items):
    """The file that makes the smoke study first, the others in the order collected,
    the files that replay it last: with ``--dist loadfile --no-loadscope-reorder``
    (``make test``) one worker makes the study from the start while the other takes the
    rest, and the replays go to whichever is free once it is made."""
    items.sort(key=lambda item: ORDER.get(item.path.name, 1))


@pytest.fixture(autouse=True)
def quiet_cpu():
    """Every test computes on the CPU and draws no progress bars (``mbold.core.context``)."""
    from mbold.core import context

    with context.using(device="cpu", progress=False):
        yield


@pytest.fixture
def root(tmp_path):
    """A copy of the checkout's notebooks and parameter files to break."""
    import shutil

    from mbold.study.runner import ROOT

    for d in ("notebooks", "params"):
        shutil.copytree(ROOT / d, tmp_path / d)
    return tmp_path


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    """The session's smoke study (``tests/smoke_study.py``), for a test file that reads
    it: its ``Study``, its records of seed 0 by (notebook, task) (``SmokeRecords``; the
    seed-1 runs' are in ``records/``) and its results folder. While the file's tests
    run, ``MBOLD_CACHE`` is the cache the study filled. A test that runs a smoke run
    again does so on a copy of the results."""
    import smoke_study

    made = smoke_study.made(tmp_path_factory)
    with pytest.MonkeyPatch.context() as env:
        env.setenv("MBOLD_CACHE", str(made.cache))
        yield made.study, smoke_study.SmokeRecords(made.records), made.results


@pytest.fixture(scope="session")
def envs():
    from mbold.envs import TASKS, make

    made = {t: make(t) for t in TASKS}
    yield made
    for e in made.values():
        e.close()


@pytest.fixture
def tmpfs(tmp_path):
    """``tmpfs(size, readonly=False)``: a fresh folder on its own tmpfs of ``size``
    bytes (a small or read-only disk), unmounted after the test; the test is skipped
    where this process cannot mount (not root, or a container without the right)."""
    import subprocess

    mounted = []

    def make(size: int, readonly: bool = False):
        if not hasattr(os, "geteuid") or os.geteuid() != 0:
            pytest.skip("mounting a tmpfs needs root")
        folder = tmp_path / f"tmpfs{len(mounted)}"
        folder.mkdir()
        options = f"size={size}" + (",ro" if readonly else "")
        done = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(folder)], capture_output=True,
                              text=True)
        if done.returncode:
            pytest.skip(f"cannot mount a tmpfs here: {done.stderr.strip()}")
        mounted.append(folder)
        return folder

    yield make
    for folder in mounted:
        subprocess.run(["umount", "-l", str(folder)], check=False)
