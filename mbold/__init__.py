"""MBOLD study: helper library behind the notebooks in ``notebooks/``.

Importing the package selects MuJoCo's headless EGL backend unless the user
chose a backend already (``MUJOCO_GL``), so that every module can render, and
makes OpenMP's idle threads sleep rather than spin (``OMP_WAIT_POLICY=PASSIVE``)
unless the user set a policy: with the default, spinning threads of a process
whose cores are busy with anything else hold those cores and training slows
many times over (``benchmarks/threads.py``). Import mbold before torch.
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
if "torch" in sys.modules and "OMP_WAIT_POLICY" not in os.environ:
    warnings.warn("torch was imported before mbold: OpenMP's threads keep spinning while idle, which "
                  "stalls training on a busy machine; import mbold first or set OMP_WAIT_POLICY=PASSIVE",
                  stacklevel=2)
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

__version__ = "0.1.0"
