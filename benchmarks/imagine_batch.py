"""Whether planning several goals at once would pay: the cpu preset's video model
imagining 13-step sequences from one context in batches of 200 (one goal's CEM
iteration, Table 3: the baseline) and of 200 x k (k goals' iterations in one
call), one torch thread, in the planner's inference dtype. Milliseconds per
imagined sequence; a batch that imagines more sequences per second than 200 would
make batched multi-goal planning worth building.

    python benchmarks/imagine_batch.py   ->   results/benchmarks/imagine_batch.json
"""
import argparse
from pathlib import Path

import mbold  # noqa: F401  (before torch: its thread settings)
import numpy as np
import torch

from mbold.report import bench
from mbold.study.session import Session
from mbold.planning.video import VideoConfig, VideoLearner

SAMPLES = 200  # Table 3: sequences per CEM iteration


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--goals", type=int, nargs="+", default=[1, 2, 3, 6])
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--out", default=str(Path(__file__).resolve().parents[1] / "results/benchmarks/imagine_batch.json"))
    args = p.parse_args()
    torch.set_num_threads(1)
    cfg = Session("a2_mpc", "push", 0, "cpu").config("video_model")
    vid = VideoLearner(VideoConfig(width=cfg.width, cdna_kernels=cfg.cdna_kernels))
    rng = np.random.default_rng(0)
    ctx, ctx_actions = rng.integers(0, 256, (2, 64, 64, 3), dtype=np.uint8), np.zeros((1, 4), np.float32)
    ms = {}
    with torch.no_grad():
        for k in args.goals:
            acts = rng.uniform(-1, 1, (SAMPLES * k, 13, 4))
            vid.imagine(ctx, ctx_actions, acts[:SAMPLES])  # warm-up
            ms[k] = 1e3 * bench.best_of(lambda: vid.imagine(ctx, ctx_actions, acts), args.repeats) / len(acts)
            print(f"{k} goal(s) at once, batch {SAMPLES * k}: {ms[k]:.2f} ms per sequence")
    best = min(ms, key=ms.get)
    rec = bench.write(Path(args.out), ours=ms[best], baseline=ms[1], unit="ms per imagined 13-step sequence",
                      per_goals={str(k): v for k, v in ms.items()}, best_goals=best, samples=SAMPLES,
                      inference_dtype=str(vid.inference_dtype).removeprefix("torch."),
                      model={"width": cfg.width, "cdna_kernels": cfg.cdna_kernels})
    print(f"best: {best} goal(s) at once, {rec['ratio']:.2f}x the throughput of one")


if __name__ == "__main__":
    main()
