"""The cpu preset's reaching chain (a3, a1, a2) of two results folders compared:
one computed on another machine or compute path against the reference (by default
the committed ``results/cpu``, bfloat16 on Intel AMX).

- the dataset and test goals: every coverage statistic and every test goal's final
  distance under the two reference controllers, compared exactly (they come from
  the simulator's states); the rendered frames, compared pixel by pixel, in the
  reference controllers' episode GIFs and in the a3 figures that show dataset frames;
- the Q-distance: its diagnostics and final Bellman error, side by side;
- the video model: PSNR and SSIM at each predicted step;
- planning: every run's success on each goal, paired (McNemar's exact test on the
  goals where the two disagree) and each rate with its 95% Wilson interval.

    python -m mbold run --preset cpu --tasks reach --notebook a3_environments a1_distance a2_mpc \\
        --results OTHER          (with MBOLD_FLOAT32_AVX2=1 or on another CPU, its own MBOLD_CACHE)
    python benchmarks/cross_path.py OTHER/cpu [--reference results/cpu]  ->  results/benchmarks/cross_path.json
"""
import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mbold.analysis import stats  # noqa: E402


def record(folder: Path, notebook: str, task: str) -> dict:
    return json.loads((folder / "records" / f"{notebook}-{task}-s0.json").read_text())


def frames(path: Path) -> np.ndarray:
    import imageio.v3 as iio

    return np.asarray(iio.imread(path, index=None) if path.suffix == ".gif" else iio.imread(path))


def same_pictures(ours: Path, ref: Path, paths: list[str]) -> dict:
    """Of the pictures at ``paths`` (relative to both folders): how many match pixel for pixel."""
    equal, differ = 0, []
    for p in paths:
        a, b = frames(ours / p), frames(ref / p)
        if a.shape == b.shape and np.array_equal(a, b):
            equal += 1
        else:
            differ.append(p)
    return {"compared": len(paths), "identical": equal, "differ": differ}


def wilson(successes: int, n: int) -> list[float]:
    return [round(x, 3) for x in stats.wilson(successes, n)]


def paired(ours: list[dict], ref: list[dict]) -> dict:
    """Two runs' per-goal outcomes on the goals both ran."""
    from scipy.stats import binomtest

    a = {r["goal"]: bool(r["success"]) for r in ours}
    b = {r["goal"]: bool(r["success"]) for r in ref}
    goals = sorted(set(a) & set(b))
    only_ours = sum(a[g] and not b[g] for g in goals)
    only_ref = sum(b[g] and not a[g] for g in goals)
    sa, sb = sum(a[g] for g in goals), sum(b[g] for g in goals)
    discordant = only_ours + only_ref
    return {"goals": len(goals), "ours": sa / len(goals), "ours_95": wilson(sa, len(goals)),
            "reference": sb / len(goals), "reference_95": wilson(sb, len(goals)),
            "same_outcome": len(goals) - discordant, "only_ours": only_ours, "only_reference": only_ref,
            "mcnemar_p": float(binomtest(only_ours, discordant).pvalue) if discordant else 1.0,
            "final_distance_max_abs_diff": max(abs(x["distance"] - y["distance"]) for x, y in
                                               zip(sorted(ours, key=lambda r: r["goal"]), sorted(ref, key=lambda r: r["goal"]))
                                               if x["goal"] == y["goal"])}


def compare(ours: Path, ref: Path, task: str = "reach") -> dict:
    a3, a3r = record(ours, "a3_environments", task), record(ref, "a3_environments", task)
    gifs = sorted(str(p.relative_to(ref)) for p in (ref / "gifs").glob(f"a3_environments-{task}-s0-*/*.gif"))
    shown = [f"figures/a3_environments-{task}-s0-{n}.png" for n in ("camera", "trajectory", "goals")]
    data = {"coverage_equal": a3["coverage"] == a3r["coverage"], "test_goals_equal": a3["test_goals"] == a3r["test_goals"],
            "controllers_equal": a3["controllers"] == a3r["controllers"],
            "dataset_shape_equal": {k: a3["dataset"][k] for k in ("episodes", "frames", "splits")} ==
                                   {k: a3r["dataset"][k] for k in ("episodes", "frames", "splits")},
            "gif_frames": same_pictures(ours, ref, gifs), "figures_of_dataset_frames": same_pictures(ours, ref, shown)}
    a1, a1r = record(ours, "a1_distance", task), record(ref, "a1_distance", task)
    keys = ("spearman", "auc_future_vs_negative", "spearman_task_distance", "median_predicted_steps_at_1")
    distance = {k: {"ours": a1["diagnostics"][k], "reference": a1r["diagnostics"][k]} for k in keys}
    distance["final_bellman"] = {"ours": a1["final_log"]["critic/bellman"], "reference": a1r["final_log"]["critic/bellman"]}
    distance["ms_per_update"] = {"ours": a1["ms_per_update"], "reference": a1r["ms_per_update"]}
    a2, a2r = record(ours, "a2_mpc", task), record(ref, "a2_mpc", task)
    video = {m: {"ours": a2["video"][m], "reference": a2r["video"][m]} for m in ("psnr", "ssim")}
    video["inference_dtype"] = {"ours": a2["video"]["inference_dtype"], "reference": a2r["video"]["inference_dtype"]}
    runs = {name: paired(a2["runs"][name]["per_goal"], a2r["runs"][name]["per_goal"]) for name in a2r["runs"]}
    for rung in ("simulator_true_cost", "simulator_learned_distance"):
        runs[f"ladder: {rung}"] = paired(a2["ladder"][rung]["per_goal"], a2r["ladder"][rung]["per_goal"])
    planning = {"seconds_per_plan": {"ours": a2["seconds_per_plan"], "reference": a2r["seconds_per_plan"]}, "runs": runs}
    return {"task": task, "ours": str(ours), "reference": str(ref),
            "machine": {"ours": a2.get("machine"), "reference": a2r.get("machine")},
            "data": data, "distance": distance, "video": video, "planning": planning}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("ours", type=Path, help="the other results folder of the cpu preset (…/cpu)")
    ap.add_argument("--reference", type=Path, default=ROOT / "results" / "cpu")
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "benchmarks" / "cross_path.json")
    args = ap.parse_args()
    out = compare(args.ours, args.reference)
    from mbold.core import cache

    cache.atomic_write_json(args.out, out)
    d = out["data"]
    print(f"dataset and goals from the simulator's states equal: coverage {d['coverage_equal']}, "
          f"test goals {d['test_goals_equal']}, reference controllers per goal {d['controllers_equal']}")
    for what in ("gif_frames", "figures_of_dataset_frames"):
        print(f"{what}: {d[what]['identical']} of {d[what]['compared']} identical pixel for pixel")
    for k, v in out["distance"].items():
        print(f"Q-distance {k}: {v['ours']} against {v['reference']}")
    v = out["video"]
    print(f"video PSNR at steps 1 / 13: {v['psnr']['ours'][0]:.2f} / {v['psnr']['ours'][-1]:.2f} dB against "
          f"{v['psnr']['reference'][0]:.2f} / {v['psnr']['reference'][-1]:.2f} ({v['inference_dtype']})")
    for name, r in out["planning"]["runs"].items():
        print(f"{name}: {r['ours']:.2f} {r['ours_95']} against {r['reference']:.2f} {r['reference_95']} on "
              f"{r['goals']} goals; same outcome on {r['same_outcome']}, only ours {r['only_ours']}, only the "
              f"reference {r['only_reference']} (McNemar p = {r['mcnemar_p']:.3g})")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
