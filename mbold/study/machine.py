"""What this machine is, and whether it can render MuJoCo scenes offscreen, headless.

    python -m mbold.system

``machine()`` is what the runner writes into every record: the CPU, the kernels
torch dispatches to, the precision ``"auto"`` takes here and the versions that
computed the run.
"""
from __future__ import annotations

import ctypes.util
import os
import platform
import re
import sys

import mbold  # selects the EGL backend; knows the MBOLD_FLOAT32_AVX2 switch

PACKAGES = "libegl1 libegl-mesa0 libgl1-mesa-dri libgl1"


def check() -> str | None:
    """None if a 64x64 frame renders, else what is wrong and how to fix it."""
    backend = os.environ.get("MUJOCO_GL")
    if backend == "egl" and ctypes.util.find_library("EGL") is None:
        return (f"MUJOCO_GL=egl but libEGL was not found. On Debian or Ubuntu: "
                f"apt-get install {PACKAGES}")
    try:
        import mujoco

        model = mujoco.MjModel.from_xml_string("<mujoco><worldbody><geom size='1'/></worldbody></mujoco>")
        with mujoco.Renderer(model, 8, 8) as renderer:
            renderer.update_scene(mujoco.MjData(model))
            renderer.render()
    except Exception as e:  # noqa: BLE001  (any failure here means no rendering)
        return (f"offscreen rendering with MUJOCO_GL={backend} failed: {type(e).__name__}: {e}. "
                f"Headless rendering needs Mesa's EGL (Debian/Ubuntu: apt-get install {PACKAGES}), "
                f"or set MUJOCO_GL=osmesa with libosmesa6 installed.")
    return None


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo``), else what ``platform`` knows."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith(("model name", "Model", "Hardware")) and ":" in line:
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine() -> dict:
    """What computes a run here: the CPU and its core count, the threads torch uses,
    ATen's CPU capability, whether the CPU has native bfloat16, the precision that
    ``precision="auto"`` resolves to (``mbold.learning.compute.resolve``; it is also what the
    planner imagines in), the device ``"auto"`` picks, the ``MBOLD_FLOAT32_AVX2``
    switch, and the versions of Python, torch, MuJoCo and NumPy."""
    import mujoco
    import numpy
    import torch

    from mbold.learning import compute  # torch loads only when a machine is asked for

    dev = compute.device("auto")
    return {"cpu": cpu_model(), "cores": os.cpu_count(), "torch_threads": torch.get_num_threads(),
            "aten_capability": torch.backends.cpu.get_cpu_capability(),
            "native_bfloat16": compute.native_cpu_bfloat16(),
            "float32_avx2": mbold.FLOAT32_AVX2, "device": torch.cuda.get_device_name(dev) if dev.type == "cuda" else "cpu",
            "auto_precision": compute.resolve("auto", dev), "python": platform.python_version(),
            "torch": torch.__version__, "mujoco": mujoco.__version__, "numpy": numpy.__version__}


def label(m: dict) -> str:
    """A machine and its compute path in a few words, as a kept goal's row names
    them: ``AMD EPYC 9R14 (cpu, AVX512, bfloat16, 1 thread)``."""
    n = m["torch_threads"]
    return f"{m['cpu']} ({m['device']}, {m['aten_capability']}, {m['auto_precision']}, {n} thread{'s' * (n != 1)})"


def path_of(label: str) -> str:
    """The compute path a ``label`` names: what its parentheses hold."""
    m = re.search(r"\((.*)\)\s*$", label or "")
    return m.group(1) if m else ""


def main() -> int:
    """``python -m mbold.system``: whether offscreen rendering works, and ``machine()``."""
    problem = check()
    if problem:
        print(f"error: {problem}", file=sys.stderr)
        return 1
    print(f"offscreen rendering works (MUJOCO_GL={os.environ.get('MUJOCO_GL')})")
    print(", ".join(f"{k}: {v}" for k, v in machine().items()))
    return 0
