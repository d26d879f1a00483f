"""Seconds per CEM replanning step (A.2, Table 3: 3 iterations x 200 imagined
13-step rollouts from two context frames, each scored by MBOLD's Q-distance on its
final frame), for the cpu-preset video model and the paper-size one.

Ours: ``CEMPlanner.plan``, all 200 samples of an iteration imagined in one batched
call and scored in one batched call. Baseline, measured in the same run: the same
CEM with a straightforward per-sample loop (one model call and one cost call per
sequence), timed on ``--loop-samples`` sequences and scaled to 200.

    python benchmarks/plan.py   ->   results/benchmarks/plan.json
"""
import argparse
import time
from pathlib import Path

import numpy as np
import torch
import yaml

from mbold import bench
from mbold.distances.qfunction import QDistance
from mbold.planning import CEMConfig, CEMPlanner
from mbold.study import ROOT
from mbold.video import VideoConfig, VideoLearner


def preset_model(preset: str) -> dict:
    """The video model's size in a preset's a2 parameters (the notebook's defaults otherwise)."""
    p = yaml.safe_load((ROOT / "params" / preset / "a2_mpc.yaml").read_text())
    return {"width": p["video_width"], "cdna_kernels": p.get("cdna_kernels", VideoConfig.cdna_kernels)}


def planner(model: dict, cfg: CEMConfig) -> CEMPlanner:
    torch.manual_seed(0)
    vid = VideoLearner(VideoConfig(**model))
    q = QDistance("reach").eval()
    p = CEMPlanner("reach", vid.imagine, q.cost, cfg)
    rng = np.random.default_rng(0)
    p.reset(None, {"goal_image": rng.integers(0, 256, (64, 64, 3), dtype=np.uint8)})
    p.frames = list(rng.integers(0, 256, (2, 64, 64, 3), dtype=np.uint8))
    return p


def time_plan(model: dict, cfg: CEMConfig, repeats: int) -> float:
    p = planner(model, cfg)
    p.plan()  # warm up
    return bench.best_of(p.plan, repeats)


def time_loop(model: dict, cfg: CEMConfig, n: int) -> float:
    """One replanning step with a per-sample loop, from ``n`` samples per iteration."""
    p = planner(model, cfg)
    context = np.stack(p.frames[-2:])
    acts = np.zeros((n, cfg.horizon, 4))
    p.imagine(context, p.last_action[None], acts[:1])  # warm up
    t = time.perf_counter()
    for a in acts:
        final = p.imagine(context, p.last_action[None], a[None])
        p.cost(final, p.goal_image)
    return (time.perf_counter() - t) / n * cfg.samples * cfg.iterations


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--loop-samples", type=int, default=20)
    ap.add_argument("--out", default="results/benchmarks/plan.json")
    args = ap.parse_args()
    cfg = CEMConfig()
    models = {"cpu": preset_model("cpu"), "paper": preset_model("paper")}
    ours = {k: time_plan(m, cfg, args.repeats) for k, m in models.items()}
    loop = time_loop(models["cpu"], cfg, args.loop_samples)
    rec = bench.write(Path(args.out), ours=ours["cpu"], baseline=loop,
                      unit="s per CEM replanning step (3 x 200 rollouts of 13 steps + Q cost), cpu-preset model",
                      paper_model_s=ours["paper"], models=models, loop_samples=args.loop_samples,
                      torch_threads=torch.get_num_threads())
    print(f"cpu model {models['cpu']}: {ours['cpu']:.2f} s per replanning step, per-sample loop "
          f"{loop:.2f} s (x{rec['ratio']:.1f}); paper model {models['paper']}: {ours['paper']:.2f} s")


if __name__ == "__main__":
    main()
