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


def pytest_collection_modifyitems(config, items):
    """Under pytest-xdist (``--dist loadgroup``): the smoke study is the suite's longest
    path, so its tests form one group that is handed out first, and one test process
    starts it at once while the other takes the rest; each nbval notebook's cells form
    a group of their own (they share one kernel)."""
    for item in items:
        if "smoke" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.xdist_group("smoke"))
        elif item.path.suffix == ".ipynb":
            item.add_marker(pytest.mark.xdist_group(item.path.name))
    items.sort(key=lambda item: "smoke" not in getattr(item, "fixturenames", ()))
