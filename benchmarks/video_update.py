"""What each video-model candidate of ``benchmarks/video_candidates.py`` costs before
it is trained: the seconds of one training update (batch 16, 15-frame windows,
``precision="auto"``) and of one imagination call of the planner (200 sequences of
13 steps, the final frames only), both against the preset's model measured in the
same process, on the same random windows, one thread.

    python benchmarks/video_update.py [--preset cpu]   ->   results/benchmarks/video_update.json
"""
import argparse
import dataclasses
import sys
from pathlib import Path

import mbold  # noqa: F401  (before torch: its thread settings)
import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
SCHEDULE = ("iterations", "sampling_k", "lr")  # fields of the training, not of the network: one timing covers them


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--preset", default="cpu")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", default=str(ROOT / "results/benchmarks/video_update.json"))
    args = ap.parse_args()
    from video_candidates import CANDIDATES

    from mbold.report import bench
    from mbold.core import cache
    from mbold.study.session import Session
    from mbold.planning.video import VideoLearner

    torch.set_num_threads(1)
    base = Session("a2_mpc", "push", 0, args.preset).config("video_model")
    rng = np.random.default_rng(0)
    batch = {"images": rng.integers(0, 256, (base.batch_size, 15, 64, 64, 3)).astype(np.uint8),
             "actions": rng.uniform(-1, 1, (base.batch_size, 14, 4)).astype(np.float32)}
    context, acts = batch["images"][0, :2], rng.uniform(-1, 1, (200, 13, 4)).astype(np.float32)
    rows = {}
    timed = set()
    for name, overrides in CANDIDATES.items():
        net = {k: v for k, v in overrides.items() if k not in SCHEDULE}
        if tuple(sorted(net.items())) in timed:
            continue  # the same network as one timed already (only the training differs)
        timed.add(tuple(sorted(net.items())))
        cfg = dataclasses.replace(base, **net)
        torch.manual_seed(0)
        learner = VideoLearner(cfg)
        learner.update(batch)
        update = bench.best_of(lambda: learner.update(batch), args.repeats)
        imagine = bench.best_of(lambda: learner.imagine(context, batch["actions"][0, :1], acts), args.repeats)
        rows[name] = {"cfg": cfg, "network": net, "update_s": update, "imagine_s": imagine,
                      "parameters": sum(p.numel() for p in learner.model.parameters())}
    first = next(iter(rows.values()))
    for name, r in rows.items():
        r.update(update_ratio=r["update_s"] / first["update_s"], imagine_ratio=r["imagine_s"] / first["imagine_s"])
        print(f"{name}: an update {r['update_s']:.2f} s ({r['update_ratio']:.2f} x the preset's), an imagination "
              f"call {r['imagine_s']:.2f} s ({r['imagine_ratio']:.2f} x), {r['parameters']:,} parameters", flush=True)
        r["cfg"] = dataclasses.asdict(r["cfg"])
    cache.atomic_write_json(args.out, {"machine": bench.machine(), "preset": args.preset, "threads": 1,
                                       "rows": rows})


if __name__ == "__main__":
    main()
