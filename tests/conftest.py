import os
import tempfile

import pytest

# Tests never touch the user's cache: one fresh cache per test session.
os.environ["MBOLD_CACHE"] = tempfile.mkdtemp(prefix="mbold-test-cache-")

import mbold  # noqa: E402,F401  (selects the EGL backend before mujoco is imported)


@pytest.fixture(scope="session")
def envs():
    from mbold.envs import TASKS, make

    made = {t: make(t) for t in TASKS}
    yield made
    for e in made.values():
        e.close()
