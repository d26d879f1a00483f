"""Time of one update of every learner of the study, in float32 and under bfloat16
autocast (``precision``, ``mbold.learning.compute.autocast``), in the same run, on real data
(a 60-episode pushing dataset collected here), at the cpu preset's batch sizes and
network sizes, one thread per process:

- ``alone``: one process on an idle machine;
- ``two_at_a_time``: two processes updating at once, as the runner's two parallel
  jobs on the 2-core machine do (the cpu preset's condition);
- ``batch_alone``: drawing one batch from the dataset (training draws one per
  update; not part of the update's time).

Each learner's faster path is checked against float32: from the same
initialisation and random draws, ``CHECK_UPDATES`` updates on one fixed batch in
each precision; the mean loss over them (the whole curve, which falls by orders of
magnitude as the learner fits the batch) must agree within ``RTOL`` (relative) of
float32's. Times are the best of three rounds of updates in each process. The bfloat16 path is a learner's default (``precision="auto"``) only
where it is faster and passes this check.

    python benchmarks/train_step.py   ->   results/benchmarks/train_step.json
"""
import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

LEARNERS = ("q_distance", "q_shooting", "sorb", "video", "gcbc", "vae", "temporal")
PRECISIONS = ("float32", "bfloat16")
CHECK_UPDATES = 60
RTOL = 0.10
LOSS = {"q_distance": "critic/bellman", "q_shooting": "critic/bellman", "sorb": "critic/cross_entropy",
        "video": "video/l1", "gcbc": "gcbc/mse", "vae": "vae/loss", "temporal": "temporal/mse"}


def make(kind: str, precision: str, data: Path):
    """(learner, batch function) of ``kind`` at the cpu preset's sizes."""
    from mbold.data import goals
    from mbold.planning import video
    from mbold.data.dataset import Dataset
    from mbold.distances import qfunction, temporal, vae
    from mbold.policies import gcbc, qpolicy, sorb
    from mbold.study.session import Session

    ds = Dataset(data)
    if kind == "video":
        size = Session("a2_mpc", "push", 0, "cpu").config("video_model")
        cfg = video.VideoConfig(width=size.width, cdna_kernels=size.cdna_kernels, precision=precision)
        return video.VideoLearner(cfg), lambda rng: video.windows(ds, "train", rng, cfg.batch_size)
    if kind in ("q_distance", "q_shooting", "sorb"):
        cls, conf = {"q_distance": (qfunction.QDistance, qfunction.QConfig),
                     "q_shooting": (qpolicy.QShooting, qpolicy.QShootingConfig),
                     "sorb": (sorb.DistributionalQ, sorb.SoRBConfig)}[kind]
        cfg = conf(precision=precision)
        sampler = goals.GoalSampler(ds, "train", p=cfg.p, future=cfg.future_goals, negatives=cfg.negatives("push"),
                                    knn_frames=cfg.knn_frames, seed=0, shared=cfg.negatives_share_transitions)
        return cls("push", cfg), lambda rng: sampler.batch(rng, cfg.batch_size)
    if kind == "gcbc":
        cfg = gcbc.GCBCConfig(precision=precision)
        return gcbc.GCBC(cfg), lambda rng: goals.uniform_pairs(ds, "train", rng, cfg.batch_size)
    if kind == "vae":
        cfg = vae.VAEConfig(precision=precision)
        return vae.VAE(cfg), lambda rng: vae.frames(ds, "train", rng, cfg.batch_size)
    cfg = temporal.TemporalConfig(precision=precision)
    return temporal.TemporalDistance(cfg), lambda rng: temporal.batch(ds, "train", rng, cfg)


def worker(kind: str, precision: str, data: Path, mode: str) -> dict:
    """``time``: seconds per update over fresh batches; ``check``: the loss after
    ``CHECK_UPDATES`` updates on one fixed batch."""
    import mbold  # noqa: F401  (before torch: its thread settings)
    import numpy as np
    import torch

    torch.set_num_threads(1)
    torch.manual_seed(0)
    learner, batches = make(kind, precision, data)
    rng = np.random.default_rng(0)
    if mode == "check":
        b = batches(rng)
        losses = [learner.update(b)[LOSS[kind]] for _ in range(CHECK_UPDATES)]
        return {"first": losses[0], "last": losses[-1], "mean": float(np.mean(losses))}
    n = 6 if kind == "video" else 25
    t = time.perf_counter()
    units = [batches(rng) for _ in range(n + 2)]
    drawing = (time.perf_counter() - t) / len(units)
    for u in units[:2]:  # warm up
        learner.update(u)
    best = float("inf")
    for _ in range(3):
        t = time.perf_counter()
        for u in units[2:]:
            learner.update(u)
        best = min(best, (time.perf_counter() - t) / n)
    return {"seconds": best, "batch_seconds": drawing}


def launch(kind: str, precision: str, data: Path, mode: str, n: int = 1) -> list[dict]:
    from mbold.report import bench

    cmd = [sys.executable, __file__, "--worker", kind, "--precision", precision, "--data", str(data),
           "--mode", mode]
    return bench.launch(cmd, n, f"{kind} {precision} worker")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default="results/benchmarks/train_step.json")
    ap.add_argument("--learners", nargs="+", choices=LEARNERS, default=list(LEARNERS))
    ap.add_argument("--worker", choices=LEARNERS, help=argparse.SUPPRESS)
    ap.add_argument("--precision", choices=PRECISIONS, help=argparse.SUPPRESS)
    ap.add_argument("--data", help=argparse.SUPPRESS)
    ap.add_argument("--mode", choices=("time", "check"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        print(json.dumps(worker(args.worker, args.precision, Path(args.data), args.mode)))
        return
    import mbold  # noqa: F401
    import torch

    from mbold.report import bench
    from mbold.data.dataset import CollectConfig, collect
    from mbold.learning.train import fast_dtype

    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp) / "push"
        collect(CollectConfig(task="push", episodes=60, seed=0), data)
        for kind in args.learners:
            row = {}
            for prec in PRECISIONS:
                check, alone = launch(kind, prec, data, "check")[0], launch(kind, prec, data, "time")[0]
                row[prec] = {"check_first_loss": check["first"], "check_last_loss": check["last"],
                             "check_mean_loss": check["mean"],
                             "alone": alone["seconds"], "batch_alone": alone["batch_seconds"],
                             "two_at_a_time": sum(r["seconds"] for r in launch(kind, prec, data, "time", 2)) / 2}
            ref, fast = row["float32"]["check_mean_loss"], row["bfloat16"]["check_mean_loss"]
            row["losses_match"] = bool(abs(fast - ref) <= RTOL * abs(ref))
            for cond in ("alone", "two_at_a_time"):
                row[f"speedup_{cond}"] = row["float32"][cond] / row["bfloat16"][cond]
            rows[kind] = row
            print(f"{kind:11s} float32 {row['float32']['alone'] * 1e3:7.1f} ms alone, "
                  f"{row['float32']['two_at_a_time'] * 1e3:7.1f} two at a time; bfloat16 "
                  f"x{row['speedup_alone']:.2f} / x{row['speedup_two_at_a_time']:.2f}; "
                  f"mean loss over {CHECK_UPDATES} updates {ref:.4f} vs {fast:.4f} "
                  f"({'match' if row['losses_match'] else 'DIFFER'})", flush=True)
    # the headline: the two updates the cpu preset spends most on, in its condition
    main_pair = [k for k in ("q_distance", "video") if k in rows]
    ours = sum(rows[k]["bfloat16"]["two_at_a_time"] for k in main_pair)
    base = sum(rows[k]["float32"]["two_at_a_time"] for k in main_pair)
    bench.write(Path(args.out), ours=ours, baseline=base,
                unit=f"seconds per update of {' + '.join(main_pair)}, bfloat16 against float32, "
                     "two one-thread processes at once",
                native_bfloat16=fast_dtype(torch.device("cpu")) == torch.bfloat16,
                check_updates=CHECK_UPDATES, rtol=RTOL, learners=rows)
    print(f"written {args.out}")


if __name__ == "__main__":
    main()
