"""Cost of one 64x64 frame: the study's fast path (and the fast path with shadows)
against Meta-World's default quality (4096 shadow map, 4x multisampling,
reflections, full meshes), on the same states, with Mesa's software rasteriser
on one thread. PSNR is measured against the full-quality image of each state.

    python benchmarks/render.py   ->   results/benchmarks/render.json
"""
import os

os.environ.setdefault("LP_NUM_THREADS", "1")

import argparse
from pathlib import Path

import mbold  # noqa: F401
import mujoco
import numpy as np

from mbold.report import bench
from mbold.data.dataset import CollectConfig, random_episode
from mbold.envs import TASKS, make
from mbold.envs.render import Camera
from mbold.envs.sawyer import CAMERA, build_spec


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    mse = np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2)
    return float("inf") if mse == 0 else float(10 * np.log10(255.0 ** 2 / mse))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--states", type=int, default=62, help="states per task (from random episodes)")
    ap.add_argument("--out", default="results/benchmarks/render.json")
    args = ap.parse_args()
    per_task = {}
    for task in TASKS:
        env = make(task)
        cfg = CollectConfig(task=task, seed=123)
        states = np.concatenate([random_episode(env, cfg, i, render=False)["state"]
                                 for i in range(-(-args.states // 31))])[:args.states]
        full_model = build_spec(task).compile()  # same physics, full meshes and settings
        full_data = mujoco.MjData(full_model)
        cams = {"fast": env.camera,
                "shadows": Camera(env.model, CAMERA, env.image_size, "shadows"),
                "full": Camera(full_model, CAMERA, env.image_size, "full")}

        def image(quality, state):
            env.set_state_vector(state)
            if quality != "full":
                return cams[quality](env.data)
            full_data.qpos[:], full_data.qvel[:] = env.data.qpos, env.data.qvel
            full_data.mocap_pos[:], full_data.mocap_quat[:] = env.data.mocap_pos, env.data.mocap_quat
            mujoco.mj_forward(full_model, full_data)
            return cams["full"](full_data)

        reference = [image("full", s) for s in states]
        row = {"mesh_triangles": {"fast": int(env.model.mesh_facenum.sum()),
                                  "full": int(full_model.mesh_facenum.sum())}}
        for quality in ("fast", "shadows", "full"):
            data = full_data if quality == "full" else env.data
            number = 5 if quality == "full" else 40
            row[quality] = {"ms": 1e3 * bench.best_of(lambda: cams[quality](data), 5, number)}
            if quality != "full":
                scores = [psnr(image(quality, s), ref) for s, ref in zip(states, reference)]
                row[quality].update(psnr_db_mean=float(np.mean(scores)), psnr_db_min=float(np.min(scores)))
        per_task[task] = row
        cams["shadows"].close(); cams["full"].close(); env.close()
        print(task, {q: {k: round(v, 2) for k, v in row[q].items()} for q in ("fast", "shadows", "full")})
    mean = lambda q, k: float(np.mean([per_task[t][q][k] for t in TASKS]))
    rec = bench.write(Path(args.out), ours=mean("fast", "ms"), baseline=mean("full", "ms"),
                      unit="ms per 64x64 frame (one render thread)",
                      psnr_db=mean("fast", "psnr_db_mean"),
                      shadows={"ms": mean("shadows", "ms"), "psnr_db": mean("shadows", "psnr_db_mean")},
                      per_task=per_task, states_per_task=args.states)
    print(f"fast {rec['ours']:.2f} ms ({rec['psnr_db']:.1f} dB), shadows {rec['shadows']['ms']:.2f} ms "
          f"({rec['shadows']['psnr_db']:.1f} dB), full {rec['baseline']:.2f} ms; ratio {rec['ratio']:.1f}x")


if __name__ == "__main__":
    main()
