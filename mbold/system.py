"""Check that this machine can render MuJoCo scenes offscreen, headless.

    python -m mbold.system
"""
from __future__ import annotations

import ctypes.util
import os
import sys

import mbold  # noqa: F401  (selects the EGL backend)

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


if __name__ == "__main__":
    problem = check()
    if problem:
        print(f"error: {problem}", file=sys.stderr)
        sys.exit(1)
    print(f"offscreen rendering works (MUJOCO_GL={os.environ.get('MUJOCO_GL')})")
