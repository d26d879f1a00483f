"""``make lab``: JupyterLab on the study, from the locked environment.

The percent ``.py`` notebooks open as notebooks (jupytext's viewer is made the
default for Python files, in the environment's own JupyterLab settings), and every
kernel starts in the checkout's root, where the notebooks' relative paths
(``results/<preset>``, ``params/``) point, through an IPython profile kept in the
environment. Extra arguments go to ``jupyter lab`` (``make lab LAB_ARGS="--port 8890"``).
"""
from __future__ import annotations

import json
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
VIEWERS = {"@jupyterlab/docmanager-extension:plugin": {"defaultViewers": {"python": "Jupytext Notebook"}}}


def prepare(prefix: Path = Path(sys.prefix)) -> dict:
    """Write the settings into the environment at ``prefix``; returns the variables
    the server needs."""
    settings = prefix / "share" / "jupyter" / "lab" / "settings"
    settings.mkdir(parents=True, exist_ok=True)
    (settings / "overrides.json").write_text(json.dumps(VIEWERS, indent=1) + "\n")
    profile = prefix / "ipython" / "profile_default"
    profile.mkdir(parents=True, exist_ok=True)
    line = f"import os; os.chdir({str(ROOT)!r})"
    (profile / "ipython_kernel_config.py").write_text(f"c.IPKernelApp.exec_lines = [{line!r}]\n")
    return {"IPYTHONDIR": str(prefix / "ipython")}


def main(argv=None) -> None:
    env = {**os.environ, **prepare()}
    args = [sys.executable, "-m", "jupyter", "lab", f"--ServerApp.root_dir={ROOT}", *(argv or sys.argv[1:])]
    if hasattr(os, "geteuid") and os.geteuid() == 0 and "--allow-root" not in args:
        args.append("--allow-root")  # a container's root user: Jupyter refuses to start without it
    os.execve(sys.executable, args, env)


if __name__ == "__main__":
    main()
