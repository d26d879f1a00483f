"""A preset's records beside the same runs' records at an earlier git revision, goal by goal.

    python -m mbold.report.history --preset cpu --rev cd7cda9 [--out FILE]

For every record in ``results/<preset>/records`` that the revision holds too (the
tables' own left out), every method both records evaluated
(``mbold.report.tables.record_outcomes``) on the goals both played: each one's
success rate there, on how many of those goals the two agree, and the paired
difference now - then (``stats.paired``: its 95% interval over goals and the
sign-flip test's p), with whether the interval excludes zero. Same task, seed and
goal indices; other code and, where trained again, other models.

Records from before a2's runs were named by their role keep them under their old
names (``OLD_PATHS``).
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import pandas as pd

from mbold.analysis import stats
from mbold.report import tables

ROOT = Path(__file__).resolve().parents[2]
OLD_PATHS = {"runs.mbold": "runs.mbold (replan every 6)", "runs.replan_13": "runs.mbold (replan every 13)"}


def at_revision(root: Path, rev: str, path: Path) -> dict | None:
    """The JSON at ``path`` (inside ``root``) as the git revision ``rev`` holds it, or None."""
    rel = Path(path).resolve().relative_to(Path(root).resolve()).as_posix()
    out = subprocess.run(["git", "-C", str(root), "show", f"{rev}:{rel}"], capture_output=True, text=True, timeout=60)
    return json.loads(out.stdout) if out.returncode == 0 else None


def _old_names(record: dict) -> dict:
    """``record`` with the runs of an older a2 record under today's names as well."""
    runs = dict(record.get("runs") or {})
    for new, old in OLD_PATHS.items():
        new_key, old_key = new.split(".", 1)[1], old.split(".", 1)[1]
        if old_key in runs and new_key not in runs:
            runs[new_key] = runs[old_key]
    return {**record, "runs": runs} if runs else record


def compared(now: dict, then: dict) -> list[dict]:
    """One row per method both records evaluated with per-goal outcomes, on the goals both played."""
    before = {o["method"]: o for o in tables.record_outcomes(_old_names(then))}
    rows = []
    for o in tables.record_outcomes(now):
        b = before.get(o["method"])
        if not b or not o["per_goal"] or not b["per_goal"]:
            continue
        goals = sorted(set(o["per_goal"]) & set(b["per_goal"]))
        if not goals:
            continue
        x, y = [int(o["per_goal"][g]) for g in goals], [int(b["per_goal"][g]) for g in goals]
        d = stats.paired([x], [y])
        rows.append({"run": f"{now['notebook']}-{now['task']}-s{now['seed']}", "method": o["method"],
                     "goals": len(goals), "then": sum(y) / len(y), "now": sum(x) / len(x),
                     "same outcome": sum(a == c for a, c in zip(x, y)),
                     "now - then": f"{d['difference']:+.2f} [{d['low']:+.2f}, {d['high']:+.2f}]", "p": d["p"],
                     "beyond the interval": "yes" if d["low"] > 0 or d["high"] < 0 else "no"})
    return rows


def history(results: Path, rev: str, root: Path = ROOT) -> pd.DataFrame:
    """``compared`` for every record of ``results`` (a preset's folder) that ``rev`` holds."""
    rows = []
    for path in sorted((Path(results) / "records").glob("*.json")):
        now = json.loads(path.read_text())
        if now.get("notebook") == "tables":
            continue
        then = at_revision(root, rev, path)
        if then is not None and then.get("fingerprint") != now.get("fingerprint"):
            rows += compared(now, then)
    return pd.DataFrame(rows, columns=["run", "method", "goals", "then", "now", "same outcome", "now - then", "p",
                                       "beyond the interval"])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="cpu")
    ap.add_argument("--rev", required=True, help="the git revision whose records to compare with")
    ap.add_argument("--out", type=Path, help="write the table there as Markdown (else print it)")
    args = ap.parse_args(argv)
    results = ROOT / "results" / args.preset
    if not (results / "records").is_dir():
        sys.exit(f"error: {results / 'records'} does not exist")
    if subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--verify", "-q", f"{args.rev}^{{commit}}"],
                      capture_output=True).returncode != 0:
        sys.exit(f"error: --rev {args.rev!r} is not a commit of {ROOT}")
    frame = history(results, args.rev)
    md = (f"Records of results/{args.preset} against those at {args.rev} (`python -m mbold.report.history "
          f"--preset {args.preset} --rev {args.rev}`): {len(frame)} methods of "
          f"{frame['run'].nunique() if len(frame) else 0} runs on the goals both played.\n\n"
          + tables.frame_markdown(frame, index=False, digits=2))
    if args.out:
        from mbold.core import cache

        cache.atomic_write_text(args.out, md)
    print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
