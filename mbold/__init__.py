"""MBOLD study: helper library behind the notebooks in ``notebooks/``.

Importing the package selects MuJoCo's headless EGL backend unless the user
chose a backend already (``MUJOCO_GL``), so that every module can render.
"""
import os
import sys
import warnings

if "mujoco" in sys.modules and "MUJOCO_GL" not in os.environ:
    warnings.warn("mujoco was imported before mbold without MUJOCO_GL set: offscreen "
                  "rendering may fail; import mbold first or set MUJOCO_GL=egl", stacklevel=2)
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])
# Mesa's software rasteriser: one thread per render is fastest for 64x64 frames and
# leaves the other cores to the other workers.
os.environ.setdefault("LP_NUM_THREADS", "1")

__version__ = "0.1.0"
