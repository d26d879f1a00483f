"""Seconds per CEM replanning step (A.2, Table 3: 3 iterations x 200 sequences of
13 steps from two context frames, each scored on its final frame), as the study's
runs meet it: one torch thread, with another process busy on the second core.

Three planners, with the cpu preset's model sizes (random weights: the time does
not depend on them):

- ``mbold``: the video model's imagination, scored by the Q-distance;
- ``visual_foresight``: the same imagination, scored by the pixel distance;
- ``simulator``: MuJoCo replaying each sequence from the true state and rendering
  its final frame (rung (ii) of the ladder), scored by the Q-distance.

For each: seconds per plan, split into the model's and the cost's share; the FLOPs
of one plan that torch executes (``torch.utils.flop_counter``: the networks; the
physics, the rendering and the numpy pixel distance are not counted); and the
GFLOP/s the torch part reaches against this core's practical peak (a 2048 x 2048
matrix product, one thread, in the dtype the planner computes in). Each path runs in
its own process: the default one (bfloat16 where the CPU has it) and the
float32/AVX2 one (``MBOLD_FLOAT32_AVX2=1``). Also per path: the paper preset's
model (one CEM iteration, timed and multiplied by 3); the per-sample loop a plain
implementation would run (one model call and one cost call per sequence, timed on
``--loop-samples`` sequences and scaled), the ``baseline`` of the JSON; and the
largest FLOP saving left that does not change the plan: the first imagined step's
encoder, which reads the same frame and state for every sample.

With ``--trained``: the bfloat16 imagination against float32's on the cpu
preset's trained models of each task (their records must exist; the dataset and
models come from the cache, or are rebuilt): per replanning step the 8-bit
differences, the Spearman correlation of the 200 costs and how many of the 10
elites the two dtypes share.

    python benchmarks/plan.py [--trained]   ->   results/benchmarks/plan.json
"""
import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import mbold  # noqa: F401  (before torch: its thread settings and the float32/AVX2 switch)
import numpy as np
import torch
from torch.utils.flop_counter import FlopCounterMode

from mbold.report import bench
from mbold.distances.qfunction import QDistance
from mbold.study.session import ROOT, Session
from mbold.planning.cem import CEMConfig, CEMPlanner, SimulatorModel, pixel_cost
from mbold.learning.train import fast_dtype
from mbold.planning.video import VideoConfig, VideoLearner

PATHS = {"default": "0", "float32_avx2": "1"}  # path -> MBOLD_FLOAT32_AVX2
BUSY = "import torch\ntorch.set_num_threads(1)\na = torch.rand(1024, 1024)\nwhile True:\n    a @ a\n"


def preset_model(preset: str) -> dict:
    """The video model's size in a preset's a2 settings."""
    cfg = Session("a2_mpc", "reach", 0, preset).config("video_model")
    return {"width": cfg.width, "cdna_kernels": cfg.cdna_kernels}


class Timed:
    """A callable that adds its wall time to ``seconds``."""

    def __init__(self, fn):
        self.fn, self.seconds = fn, 0.0

    def __call__(self, *args):
        t = time.perf_counter()
        out = self.fn(*args)
        self.seconds += time.perf_counter() - t
        return out


def planner(kind: str, model: dict, cfg: CEMConfig, dtype=None):
    """A CEM planner of ``kind`` from two random context frames of reach, with its
    model and cost wrapped in ``Timed``."""
    torch.manual_seed(0)
    q = QDistance("reach").eval()
    if kind == "simulator":
        sim = SimulatorModel("reach")
        frame, info = sim.env.reset(seed=0)
        sim.observe(info)
        imagine, frames = sim.imagine, [frame, frame]
    else:
        imagine = VideoLearner(VideoConfig(**model), inference_dtype=dtype).imagine
        frames = list(np.random.default_rng(0).integers(0, 256, (2, 64, 64, 3), dtype=np.uint8))
    imagine, cost = Timed(imagine), Timed(pixel_cost if kind == "visual_foresight" else q.cost)
    p = CEMPlanner("reach", imagine, cost, cfg)
    p.reset(None, {"goal_image": np.random.default_rng(1).integers(0, 256, (64, 64, 3), dtype=np.uint8)})
    p.frames = frames
    return p, imagine, cost


def measure(kind: str, model: dict, cfg: CEMConfig, repeats: int, peak: float, scale: int = 1) -> dict:
    """Seconds per plan (the median of ``repeats`` after one warm-up plan), the model's
    and the cost's share, the torch FLOPs of one plan and their rate; ``scale``
    multiplies a shortened plan (fewer CEM iterations) up to a full one."""
    p, imagine, cost = planner(kind, model, cfg)
    with torch.no_grad(), FlopCounterMode(display=False) as counter:
        p.plan()  # also the warm-up
    seconds, shares = [], []
    for _ in range(repeats):
        imagine.seconds = cost.seconds = 0.0
        t = time.perf_counter()
        p.plan()
        seconds.append(time.perf_counter() - t)
        shares.append((imagine.seconds, cost.seconds))
    i = int(np.argsort(seconds)[len(seconds) // 2])
    s, (s_model, s_cost) = scale * seconds[i], (scale * x for x in shares[i])
    torch_s = s_cost if kind == "simulator" else s_model + (0.0 if kind == "visual_foresight" else s_cost)
    flops = scale * counter.get_total_flops()
    return {"s": s, "model_s": s_model, "cost_s": s_cost, "gflop": flops / 1e9,
            "gflops": flops / torch_s / 1e9, "of_peak": flops / torch_s / 1e9 / peak}


def time_loop(model: dict, cfg: CEMConfig, n: int) -> float:
    """One replanning step with a per-sample loop, from ``n`` samples per iteration."""
    p, _, _ = planner("mbold", model, cfg)
    context, acts = np.stack(p.frames[-2:]), np.zeros((n, cfg.horizon, 4))
    p.imagine(context, p.last_action[None], acts[:1])  # warm up
    t = time.perf_counter()
    for a in acts:
        p.cost(p.imagine(context, p.last_action[None], a[None]), p.goal_image)
    return (time.perf_counter() - t) / n * cfg.samples * cfg.iterations


def first_step_share(model: dict, cfg: CEMConfig, plan_gflop: float) -> float:
    """The share of a plan's FLOPs in the first imagined step's encoder (e1, e2, l2,
    e3), computed once per iteration instead of once per sample."""
    vid = VideoLearner(VideoConfig(**model), inference_dtype=torch.float32)
    m, x = vid.model, torch.rand(cfg.samples, 3, 64, 64)
    with torch.no_grad(), FlopCounterMode(display=False) as counter:
        m.l2(m.e2(m.e1(x)), None)
        m.e3(torch.rand(cfg.samples, m.l2.ch, 16, 16))
    return (1 - 1 / cfg.samples) * cfg.iterations * counter.get_total_flops() / 1e9 / plan_gflop


def fidelity(model: dict, cfg: CEMConfig) -> dict:
    """8-bit differences between the planner's imagination and the float32 one, over
    all 13 imagined frames of 200 random sequences."""
    vid = VideoLearner(VideoConfig(**model))
    rng = np.random.default_rng(1)
    ctx, acts = rng.integers(0, 256, (2, 64, 64, 3), dtype=np.uint8), rng.uniform(-1, 1, (cfg.samples, cfg.horizon, 4))
    return levels(*both_dtypes(vid, ctx, np.zeros((1, 4), np.float32), acts, final_only=False))


def both_dtypes(vid: VideoLearner, ctx, ctx_actions, acts, final_only: bool = True):
    """The frames ``vid`` imagines in its inference dtype and in float32, as int tensors."""
    fast = vid.inference_dtype
    out = vid.predict(ctx, ctx_actions, acts, final_only=final_only).int()
    vid.inference_dtype = torch.float32
    exact = vid.predict(ctx, ctx_actions, acts, final_only=final_only).int()
    vid.inference_dtype = fast
    return out, exact


def levels(fast: torch.Tensor, exact: torch.Tensor) -> dict:
    diff = (fast - exact).abs().float()
    return {"mean_levels": float(diff.mean()), "max_levels": float(diff.max())}


def trained_fidelity(task: str, steps: int = 5) -> dict:
    """The inference dtype against float32 on the cpu preset's trained models of ``task``."""
    from scipy.stats import spearmanr

    from mbold.study import records
    from mbold.planning import video
    from mbold.data.dataset import collect
    from mbold.distances import qfunction

    a2 = records.read_record(ROOT / "results" / "cpu", "a2_mpc", task, 0)
    a1 = records.read_record(ROOT / "results" / "cpu", "a1_distance", task, 0)
    ds = collect(Session("a2_mpc", task, 0, "cpu").dataset)
    vid = video.from_record(ds, a2)
    q, _ = qfunction.fit(task, ds, qfunction.QConfig(**a1["config"]), seed=0)
    rng, val = np.random.default_rng(0), ds.split("val")
    out = {"mean_levels": [], "max_levels": [], "cost_spearman": [], "shared_elites": []}
    for _ in range(steps):
        traj, t = rng.choice(val), int(rng.integers(0, ds.images.shape[1] - 2))
        ctx, ca = ds.images[traj, t:t + 2], np.asarray(ds.actions[traj, t:t + 1], np.float32)
        goal = ds.images[rng.choice(val), int(rng.integers(0, ds.images.shape[1]))]
        finals = both_dtypes(vid, ctx, ca, np.clip(rng.normal(0, 1, (200, 13, 4)), -1, 1))
        costs = [q.cost(f.to(torch.uint8), goal).float().numpy() for f in finals]
        for k, v in levels(*finals).items():
            out[k].append(v)
        out["cost_spearman"].append(float(spearmanr(costs[0], costs[1])[0]))
        out["shared_elites"].append(len(set(np.argsort(costs[0])[:10]) & set(np.argsort(costs[1])[:10])))
    return out


def child(args) -> dict:
    """Everything measured on this process's precision path."""
    torch.set_num_threads(1)
    cfg, dtype = CEMConfig(), fast_dtype(torch.device("cpu"))
    peak = bench.peak_gflops(dtype)
    cpu, paper = preset_model("cpu"), preset_model("paper")
    planners = {k: measure(k, cpu, cfg, args.repeats, peak) for k in ("mbold", "visual_foresight", "simulator")}
    one_iteration = CEMConfig(iterations=1)
    out = {"inference_dtype": str(dtype).removeprefix("torch."), "peak_gflops": peak, "planners": planners,
           "paper_model": measure("mbold", paper, one_iteration, 1, peak, scale=cfg.iterations),
           "loop_s": time_loop(cpu, cfg, args.loop_samples),
           "first_step_encoder_share": first_step_share(cpu, cfg, planners["mbold"]["gflop"])}
    if dtype != torch.float32:
        out["fidelity"] = fidelity(cpu, cfg)
        if args.trained:
            out["trained_fidelity"] = {t: trained_fidelity(t) for t in ("reach", "push", "door")}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--loop-samples", type=int, default=20)
    ap.add_argument("--trained", action="store_true",
                    help="also compare the dtypes on the cpu preset's trained models of every task")
    ap.add_argument("--out", default="results/benchmarks/plan.json")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        print(json.dumps(child(args)))
        return
    models, paths = {"cpu": preset_model("cpu"), "paper": preset_model("paper")}, {}
    for path, switch in PATHS.items():
        env = {**os.environ, "MBOLD_FLOAT32_AVX2": switch, "OMP_NUM_THREADS": "1"}
        busy = subprocess.Popen([sys.executable, "-c", BUSY], env=env)
        try:
            run = subprocess.run([sys.executable, __file__, "--child", *sys.argv[1:]], env=env, check=True,
                                 stdout=subprocess.PIPE, text=True)
        finally:
            busy.kill()
        paths[path] = json.loads(run.stdout.strip().splitlines()[-1])
    d = paths["default"]
    rec = bench.write(Path(args.out), ours=d["planners"]["mbold"]["s"], baseline=d["loop_s"],
                      unit="s per CEM replanning step of MBOLD (3 x 200 rollouts of 13 steps + Q cost), cpu preset's "
                           "model, one thread beside a busy one; baseline: a per-sample loop",
                      models=models,
                      loop_samples=args.loop_samples, paths=paths)
    print(f"{rec['machine']['cpu']}, one thread beside a busy one")
    for path, r in paths.items():
        print(f"{path} path ({r['inference_dtype']}, peak {r['peak_gflops']:.0f} GFLOP/s):")
        for name, m in {**r["planners"], "mbold, paper model": r["paper_model"]}.items():
            print(f"  {name:20s} {m['s']:6.2f} s per plan (model {m['model_s']:.2f} s, cost {m['cost_s']:.2f} s), "
                  f"{m['gflop']:6.1f} GFLOP in torch, {m['gflops']:5.1f} GFLOP/s = {m['of_peak']:.0%} of peak")
        print(f"  per-sample loop {r['loop_s']:.2f} s; the first step's shared encoder would save "
              f"{r['first_step_encoder_share']:.1%} of MBOLD's FLOPs")
        if "fidelity" in r:
            print(f"  {r['inference_dtype']} against float32 imagination: {r['fidelity']}")
        for task, f in r.get("trained_fidelity", {}).items():
            print(f"  trained {task} models: {np.mean(f['mean_levels']):.3f} levels on average (largest "
                  f"{max(f['max_levels']):.0f}), cost Spearman {min(f['cost_spearman']):.4f} or more, "
                  f"{min(f['shared_elites'])} to {max(f['shared_elites'])} of 10 elites shared")


if __name__ == "__main__":
    main()
