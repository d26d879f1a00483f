"""``make lab``: JupyterLab on the study, from the locked environment.

The percent ``.py`` notebooks open as notebooks (jupytext's viewer is made the
default for Python files) and every kernel starts in the checkout's root, where the
notebooks' relative paths (``results/<preset>``, ``params/``) point. Both settings
belong to the checkout: they are written under its ``.lab/`` folder (JupyterLab's
user settings and workspaces, an IPython profile) and the server is pointed there,
so that checkouts sharing one environment each open their own. Extra arguments go
to ``jupyter lab`` (``make lab LAB_ARGS="--port 8890"``).
"""
from __future__ import annotations

import json
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
VIEWERS = {"@jupyterlab/docmanager-extension": {"plugin": {"defaultViewers": {"python": "Jupytext Notebook"}}}}


def prepare(root: Path = ROOT) -> dict:
    """Write the checkout's settings under ``root/.lab``; returns the variables that
    point JupyterLab and its kernels there."""
    folder = Path(root) / ".lab"
    settings = folder / "user-settings"
    for extension, plugins in VIEWERS.items():
        for plugin, values in plugins.items():
            path = settings / extension / f"{plugin}.jupyterlab-settings"
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(json.dumps(values, indent=1) + "\n")
    profile = folder / "ipython" / "profile_default"
    profile.mkdir(parents=True, exist_ok=True)
    line = f"import os; os.chdir({str(Path(root).resolve())!r})"
    (profile / "ipython_kernel_config.py").write_text(f"c.IPKernelApp.exec_lines = [{line!r}]\n")
    return {"JUPYTERLAB_SETTINGS_DIR": str(settings), "JUPYTERLAB_WORKSPACES_DIR": str(folder / "workspaces"),
            "IPYTHONDIR": str(folder / "ipython")}


def main(argv=None) -> None:
    env = {**os.environ, **prepare()}
    args = [sys.executable, "-m", "jupyter", "lab", f"--ServerApp.root_dir={ROOT}", *(argv or sys.argv[1:])]
    if hasattr(os, "geteuid") and os.geteuid() == 0 and "--allow-root" not in args:
        args.append("--allow-root")  # a container's root user: Jupyter refuses to start without it
    os.execve(sys.executable, args, env)


if __name__ == "__main__":
    main()
