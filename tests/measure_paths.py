"""How far the smoke preset's learned numbers move between compute paths.

Executes the a1 notebook of the smoke preset for every task, with the runner's
parameters, in float32 and in bfloat16 (``precision="auto"`` resolved either way,
emulated where the CPU has no native bfloat16), with one thread and with two, each
variant in a fresh process and an empty cache. Prints what the notebook's checked
cell prints (the final Bellman error, Spearman and AUC) for each variant and the
largest difference of each from the stored nbval notebooks (``tests/notebooks``).
``tests/test_smoke.py``'s ``LEARNED_TOLERANCE`` is set from its output.

    python tests/measure_paths.py     (about 5 min on 2 cores)
"""
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
VARIANTS = [("float32", 1), ("float32", 2), ("bfloat16", 1), ("bfloat16", 2)]
KEYS = ("bellman", "spearman", "auc")


def run_variant(task: str, precision: str) -> dict:
    """In this process: the a1 notebook's code for ``task`` with "auto" meaning ``precision``."""
    import jupytext
    import matplotlib
    import torch

    matplotlib.use("Agg")
    import mbold  # noqa: F401
    from mbold.learning import compute
    from mbold.study.runner import Study

    compute.fast_dtype = lambda device: getattr(torch, precision)
    run = Study().plan("smoke", ["a1_distance"], tasks=[task])[0]
    out = Path(tempfile.mkdtemp(prefix="mbold-paths-"))
    injected = {**run.params, "task": task, "seed": run.seed, "preset": "smoke", "results_dir": str(out),
                "record_path": str(out / "record.json")}
    scope = {}
    for cell in jupytext.read(run.source).cells:
        if cell.cell_type == "code":
            exec(compile(cell.source, f"{run.notebook}.py", "exec"), scope)
            if "parameters" in cell.metadata.get("tags", []):  # as papermill injects them
                scope.update(injected)
    rec = json.loads((out / "record.json").read_text())
    return {"bellman": rec["final_log"]["critic/bellman"], "spearman": rec["diagnostics"]["spearman"],
            "auc": rec["diagnostics"]["auc_future_vs_negative"]}


def stored(task: str) -> dict:
    sys.path.insert(0, str(ROOT / "tests"))
    from test_smoke import stored_checked_output

    return stored_checked_output("a1_distance", task)


def main() -> None:
    if len(sys.argv) == 3:  # a child: one variant
        print(json.dumps(run_variant(sys.argv[1], sys.argv[2])))
        return
    worst = {k: 0.0 for k in KEYS}
    for task in ("reach", "push", "door"):
        ref = stored(task)
        print(f"{task}: stored {ref}")
        for precision, threads in VARIANTS:
            env = {**os.environ, "OMP_NUM_THREADS": str(threads), "MBOLD_CACHE": tempfile.mkdtemp(prefix="mbold-paths-")}
            done = subprocess.run([sys.executable, __file__, task, precision], env=env, cwd=ROOT,
                                  capture_output=True, text=True, check=True)
            got = json.loads(done.stdout.strip().splitlines()[-1])
            diff = {k: abs(got[k] - ref[k]) for k in KEYS}
            worst = {k: max(worst[k], diff[k]) for k in KEYS}
            print(f"  {precision:8s} {threads} thread(s): " + ", ".join(f"{k} {got[k]:.4f} (diff {diff[k]:.4f})" for k in KEYS))
    print("largest difference from the stored notebooks:", {k: round(v, 4) for k, v in worst.items()})


if __name__ == "__main__":
    main()
