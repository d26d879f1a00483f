"""MBOLD study: helper library behind the notebooks in ``notebooks/``.

Importing the package selects MuJoCo's headless EGL backend unless the user
chose a backend already (``MUJOCO_GL``), so that every module can render, and
makes OpenMP's idle threads sleep rather than spin (``OMP_WAIT_POLICY=PASSIVE``)
unless the user set a policy: with the default, spinning threads of a process
whose cores are busy with anything else hold those cores and training slows
many times over (``benchmarks/threads.py``). Import mbold before torch.

``MBOLD_FLOAT32_AVX2=1`` makes any machine compute as a CPU without native
bfloat16 does: every ``precision="auto"`` learner and the planner's imagination
in float32 (``mbold.learning.compute.fast_dtype``), and torch's own kernels, oneDNN's and
MKL's limited to AVX2 (``ATEN_CPU_CAPABILITY``, ``ONEDNN_MAX_CPU_ISA``,
``MKL_ENABLE_INSTRUCTIONS``, each unless the user set it). It must be set before
torch is imported.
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

FLOAT32_AVX2 = os.environ.get("MBOLD_FLOAT32_AVX2", "0").lower() not in ("", "0", "false", "no")
if FLOAT32_AVX2:
    if "torch" in sys.modules:
        warnings.warn("MBOLD_FLOAT32_AVX2 is set but torch was imported before mbold: torch may already "
                      "have chosen kernels beyond AVX2; import mbold first", stacklevel=2)
    for name, value in (("ATEN_CPU_CAPABILITY", "avx2"), ("ONEDNN_MAX_CPU_ISA", "AVX2"),
                        ("MKL_ENABLE_INSTRUCTIONS", "AVX2")):
        os.environ.setdefault(name, value)

__version__ = "0.1.0"
