"""Seconds per CEM replanning step (A.2, Table 3: 3 iterations x 200 imagined
13-step rollouts from two context frames, each scored by MBOLD's Q-distance on its
final frame), for the cpu-preset video model and the paper-size one.

Ours: ``CEMPlanner.plan``, all 200 samples of an iteration imagined in one batched
call and scored in one batched call, the video network in the dtype the planner uses
(bfloat16 where the hardware has it; ``mbold.train.fast_dtype``). Baseline, measured
in the same run: the same CEM in float32 with a straightforward per-sample loop (one
model call and one cost call per sequence), timed on ``--loop-samples`` sequences and
scaled to 200. Also reported: the batched planner in float32, and how far the
bfloat16 imagination is from the float32 one (mean and largest difference in 8-bit
levels, over 200 random sequences). With ``--trained``, the same comparison on the
cpu preset's trained video model and Q-distance of each task (their records must
exist; the dataset and models come from the cache, or are rebuilt): from validation
frames, per replanning step the 8-bit differences, the Spearman correlation of the
200 costs, how many of the 10 elites the two dtypes share, and the seconds per
replanning step with these models and real frames.

    python benchmarks/plan.py [--trained]   ->   results/benchmarks/plan.json
"""
import argparse
import time
from pathlib import Path

import mbold  # noqa: F401  (before torch: its thread settings)
import numpy as np
import torch

from mbold import bench
from mbold.distances.qfunction import QDistance
from mbold.planning import CEMConfig, CEMPlanner
from mbold.notebook import ROOT, Session
from mbold.train import fast_dtype
from mbold.video import VideoConfig, VideoLearner


def preset_model(preset: str) -> dict:
    """The video model's size in a preset's a2 settings (``VideoConfig``'s defaults otherwise)."""
    cfg = Session("a2_mpc", "reach", 0, preset).config("video_model")
    return {"width": cfg.width, "cdna_kernels": cfg.cdna_kernels}


def planner(model: dict, cfg: CEMConfig, dtype=None) -> CEMPlanner:
    torch.manual_seed(0)
    vid = VideoLearner(VideoConfig(**model), inference_dtype=dtype)
    q = QDistance("reach").eval()
    p = CEMPlanner("reach", vid.imagine, q.cost, cfg)
    rng = np.random.default_rng(0)
    p.reset(None, {"goal_image": rng.integers(0, 256, (64, 64, 3), dtype=np.uint8)})
    p.frames = list(rng.integers(0, 256, (2, 64, 64, 3), dtype=np.uint8))
    return p


def time_plan(model: dict, cfg: CEMConfig, repeats: int, dtype=None) -> float:
    p = planner(model, cfg, dtype)
    p.plan()  # warm up
    return bench.best_of(p.plan, repeats)


def time_loop(model: dict, cfg: CEMConfig, n: int) -> float:
    """One replanning step with a per-sample loop, from ``n`` samples per iteration."""
    p = planner(model, cfg, torch.float32)
    context = np.stack(p.frames[-2:])
    acts = np.zeros((n, cfg.horizon, 4))
    p.imagine(context, p.last_action[None], acts[:1])  # warm up
    t = time.perf_counter()
    for a in acts:
        final = p.imagine(context, p.last_action[None], a[None])
        p.cost(final, p.goal_image)
    return (time.perf_counter() - t) / n * cfg.samples * cfg.iterations


def both_dtypes(vid: VideoLearner, ctx, ctx_actions, acts, final_only: bool = True):
    """The frames ``vid`` imagines (the final ones, or all 13) in its inference dtype
    and in float32, as int tensors."""
    fast_dtype = vid.inference_dtype
    fast = vid.predict(ctx, ctx_actions, acts, final_only=final_only).int()
    vid.inference_dtype = torch.float32
    exact = vid.predict(ctx, ctx_actions, acts, final_only=final_only).int()
    vid.inference_dtype = fast_dtype
    return fast, exact


def levels(fast: torch.Tensor, exact: torch.Tensor) -> dict:
    diff = (fast - exact).abs().float()
    return {"mean_levels": float(diff.mean()), "max_levels": float(diff.max())}


def fidelity(model: dict, cfg: CEMConfig) -> dict:
    """8-bit differences between the planner's imagination and the float32 one, over
    all 13 imagined frames."""
    p = planner(model, cfg)
    acts = np.random.default_rng(1).uniform(-1, 1, (cfg.samples, cfg.horizon, 4))
    return levels(*both_dtypes(p.imagine.__self__, np.stack(p.frames), p.last_action[None], acts, final_only=False))


def trained_fidelity(task: str, steps: int = 5) -> dict:
    """bfloat16 against float32 on the cpu preset's trained models of ``task``."""
    from scipy.stats import spearmanr

    from mbold import results, video
    from mbold.data import collect
    from mbold.distances import qfunction

    a2 = results.read_record(ROOT / "results" / "cpu", "a2_mpc", task, 0)
    a1 = results.read_record(ROOT / "results" / "cpu", "a1_distance", task, 0)
    ds = collect(Session("a2_mpc", task, 0, "cpu").config("dataset"))
    vid = video.from_record(ds, a2)
    q, _ = qfunction.fit(task, ds, qfunction.QConfig(**a1["config"]), seed=0)
    rng, val = np.random.default_rng(0), ds.split("val")
    out = {"mean_levels": [], "max_levels": [], "cost_spearman": [], "shared_elites": []}
    for _ in range(steps):
        traj, t = rng.choice(val), int(rng.integers(0, ds.images.shape[1] - 2))
        ctx, ca = ds.images[traj, t:t + 2], np.asarray(ds.actions[traj, t:t + 1], np.float32)
        goal = ds.images[rng.choice(val), int(rng.integers(0, ds.images.shape[1]))]
        acts = np.clip(rng.normal(0, 1, (200, 13, 4)), -1, 1)
        finals = both_dtypes(vid, ctx, ca, acts)
        costs = [q.cost(f.to(torch.uint8), goal).float().numpy() for f in finals]
        for k, v in levels(*finals).items():
            out[k].append(v)
        out["cost_spearman"].append(float(spearmanr(costs[0], costs[1])[0]))
        out["shared_elites"].append(len(set(np.argsort(costs[0])[:10]) & set(np.argsort(costs[1])[:10])))
    p = CEMPlanner(task, vid.imagine, q.cost, CEMConfig())  # the trained models on real frames
    p.reset(None, {"goal_image": goal})
    p.frames = list(ctx)
    p.plan()
    out["plan_s"] = bench.best_of(p.plan, 3)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--loop-samples", type=int, default=20)
    ap.add_argument("--trained", action="store_true",
                    help="also compare the dtypes on the cpu preset's trained models of every task")
    ap.add_argument("--out", default="results/benchmarks/plan.json")
    args = ap.parse_args()
    cfg = CEMConfig()
    models = {"cpu": preset_model("cpu"), "paper": preset_model("paper")}
    dtype = fast_dtype(torch.device("cpu"))
    ours = {k: time_plan(m, cfg, args.repeats) for k, m in models.items()}
    float32 = time_plan(models["cpu"], cfg, args.repeats, torch.float32)
    loop = time_loop(models["cpu"], cfg, args.loop_samples)
    rec = bench.write(Path(args.out), ours=ours["cpu"], baseline=loop,
                      unit="s per CEM replanning step (3 x 200 rollouts of 13 steps + Q cost), cpu-preset model",
                      inference_dtype=str(dtype).removeprefix("torch."), float32_batched_s=float32,
                      paper_model_s=ours["paper"], models=models, loop_samples=args.loop_samples,
                      fidelity=fidelity(models["cpu"], cfg), torch_threads=torch.get_num_threads(),
                      trained_fidelity={t: trained_fidelity(t) for t in ("reach", "push", "door")}
                      if args.trained else None)
    print(f"cpu model {models['cpu']}: {ours['cpu']:.2f} s per replanning step ({rec['inference_dtype']}), "
          f"batched float32 {float32:.2f} s, per-sample loop {loop:.2f} s (x{rec['ratio']:.1f}); "
          f"paper model {models['paper']}: {ours['paper']:.2f} s; {rec['inference_dtype']} against float32: "
          f"{rec['fidelity']}")
    for task, f in (rec["trained_fidelity"] or {}).items():
        print(f"trained {task} models: {np.mean(f['mean_levels']):.3f} levels on average (largest "
              f"{max(f['max_levels']):.0f}), cost Spearman {min(f['cost_spearman']):.4f} or more, "
              f"{min(f['shared_elites'])} to {max(f['shared_elites'])} of 10 elites shared; "
              f"{f['plan_s']:.2f} s per replanning step")


if __name__ == "__main__":
    main()
