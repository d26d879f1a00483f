"""Build the study's website from a preset's committed results (``make docs``).

    python docs/build.py [--preset cpu] [--out build/site]

Stages ``docs/`` (configuration and front page), the preset's executed notebooks,
its tables and the first episode GIF of every run in ``build/site-src/``, writes the
index pages, and runs Sphinx (MyST-NB reads the notebooks as executed, running
nothing) into ``build/site/``. The browser check is ``docs/check.py``.
"""
from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SECTIONS = {"a3": "A.3 Environments", "a1": "A.1 The dynamical distance", "a2": "A.2 Model-predictive control",
            "b1": "B.1 RIG", "b2": "B.2 Goal-conditioned Dreamer", "b3": "B.3 Behaviour cloning",
            "b4": "B.4 Search on the replay buffer (SoRB)", "b5": "B.5 Visual Foresight",
            "c1": "C.1 VAE distance", "c2": "C.2 Temporal distance regression", "c3": "C.3 Q-function policy",
            "tables": "The tables"}


def stage(preset: str, src: Path) -> None:
    results = ROOT / "results" / preset
    if not (results / "notebooks").is_dir():
        sys.exit(f"error: {results / 'notebooks'} has no executed notebooks: run the {preset} preset first")
    if src.exists():
        shutil.rmtree(src)
    shutil.copytree(ROOT / "docs", src, ignore=shutil.ignore_patterns("build.py", "check.py", "__pycache__"))
    for page in src.glob("*.md"):  # the committed figures a page shows, at the paths it names
        for path in re.findall(r"\]\((results/[^)]+)\)", page.read_text()):
            (src / path).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / path, src / path)
    notebooks = sorted(p for p in (results / "notebooks").glob("*.ipynb") if not p.name.endswith(".failed.ipynb"))
    (src / "notebooks").mkdir()
    for nb in notebooks:
        shutil.copy2(nb, src / "notebooks" / nb.name)
    lines = [f"# The executed notebooks ({preset} preset)", ""]
    for prefix, title in SECTIONS.items():
        mine = [nb for nb in notebooks if nb.stem.split("_")[0] == prefix or nb.stem == prefix]
        if mine:
            lines += [f"## {title}", "", "```{toctree}", ":maxdepth: 1", ""]
            lines += [f"notebooks/{nb.stem}" for nb in mine] + ["```", ""]
    (src / "notebooks.md").write_text("\n".join(lines))
    tables = ["# The tables", "", f"Made by the tables notebook from every record of the {preset} preset.", ""]
    for md in sorted((results / "tables").glob("*.md")):
        tables += [f"## {md.stem.replace('_', ' ')}", "", md.read_text(), ""]
    (src / "tables.md").write_text("\n".join(tables))
    gifs = ["# Episodes", "", "The first test goal's episode of every run that writes GIFs: real frames, goal "
            "beside them.", ""]
    (src / "gifs").mkdir()
    for folder in sorted(p for p in (results / "gifs").iterdir() if p.is_dir()):
        first = sorted(folder.glob("*.gif"))[:1]
        if first:
            shutil.copy2(first[0], src / "gifs" / f"{folder.name}.gif")
            gifs += [f"## {folder.name}", "", f"![{folder.name}, {first[0].stem}](gifs/{folder.name}.gif)", ""]
    (src / "gifs.md").write_text("\n".join(gifs))
    (src / "findings.md").write_text(findings(results, preset))


def findings(results: Path, preset: str) -> str:
    """What each run's notebook concluded, in its own words (the records' ``summary``)."""
    records = [json.loads(p.read_text()) for p in sorted((results / "records").glob("*.json"))]
    lines = [f"# Findings ({preset} preset)", "", "Each run's conclusions as its notebook computed them from its "
             "results (the record's `summary`); the tables and the executed notebooks hold the numbers behind them. "
             "Each sentence compares point estimates of one run; whether a difference is more than chance is for the "
             "intervals and paired tests over seeds and goals (the README's result table gives the intervals).", ""]
    for prefix, title in SECTIONS.items():
        mine = [r for r in records if r.get("notebook", "").split("_")[0] == prefix and r.get("summary")]
        if not mine:
            continue
        lines += [f"## {title}", ""]
        for r in mine:
            said = r["summary"] if isinstance(r["summary"], list) else [r["summary"]]
            lines += [f"- **{r['notebook']}, {r.get('task')}, seed {r.get('seed')}**: " + " ".join(said)]
        lines.append("")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="cpu")
    ap.add_argument("--out", default=str(ROOT / "build" / "site"))
    args = ap.parse_args(argv)
    src = ROOT / "build" / "site-src"
    stage(args.preset, src)
    out = Path(args.out)
    if out.exists():
        shutil.rmtree(out)
    done = subprocess.run([sys.executable, "-m", "sphinx", "-q", "-b", "html", str(src), str(out)])
    if done.returncode:
        return done.returncode
    print(f"the site is in {out} (open {out / 'index.html'})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
