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
    shutil.copytree(ROOT / "docs", src, ignore=shutil.ignore_patterns("build.py", "check.py", "readme.py", "__pycache__"))
    for page in src.glob("*.md"):
        text = page.read_text()
        for name in re.findall(r"<!-- benchmark: (\w+) -->", text):  # its table, made from its committed JSON
            text = text.replace(f"<!-- benchmark: {name} -->", benchmark(name, ROOT / "results" / "benchmarks" / f"{name}.json"))
        for path in re.findall(r"<!-- include: (results/\S+\.md) -->", text):  # a committed table, as it is
            text = text.replace(f"<!-- include: {path} -->", (ROOT / path).read_text())
        if "<!-- verdicts -->" in text:  # the answer in sentences, from the records
            text = text.replace("<!-- verdicts -->", "\n\n".join(verdicts(preset)))
        if "<!-- requalify-cost -->" in text:  # what the last requalification of each record cost
            text = text.replace("<!-- requalify-cost -->", requalify_cost(results))
        if "<!-- video-l1 -->" in text:  # the video model's last training and validation L1, from the a2 records
            text = text.replace("<!-- video-l1 -->", video_l1(results))
        text = values(text, f"docs/{page.name}")  # the figures its prose names from the artifacts
        page.write_text(text)
        for path in re.findall(r"\]\((results/[^)]+)\)", text):  # the committed figures it shows, where it names them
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
            several = len({nb.stem.split("-")[0] for nb in mine}) > 1  # a1 and its ablations: name the notebook
            lines += [f"{nb.stem.split('-')[0] if several else title}: {run_title(nb.stem)} <notebooks/{nb.stem}>"
                      for nb in mine] + ["```", ""]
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


VALUE = re.compile(r"\{\{\s*(\S+?\.json)\s+([^|}]+?)\s*(?:\|\s*([^}]*?)\s*)?\}\}")
"""A figure a page's prose names from a committed artifact: ``{{ FILE KEYS | SPEC }}``,
FILE a JSON file under ``results/``, KEYS the keys down to the value (dots between them;
an integer indexes a list; in brackets, ``[field=value,...]`` picks the one element of a
list whose fields say so, ``[text]`` the one key of a mapping that starts with the text)
and SPEC Python's format specification (``.2f``, ``.0%``, ``,``)."""


def values(text: str, where: str, results: Path = ROOT / "results") -> str:
    """``text`` with each of its ``VALUE`` references replaced by the value it names,
    formatted; one that names no file, key or value the format takes stops the build,
    naming the page (``where``) and the reference."""
    read: dict = {}

    def one(m: re.Match) -> str:
        file, keys, spec = m.group(1), m.group(2), m.group(3) or ""
        def wrong(why: str):
            raise SystemExit(f"docs/build.py: {where}: {m.group(0)}: {why}")
        if file not in read:
            try:
                read[file] = json.loads((results / file).read_text())
            except (OSError, ValueError) as e:
                wrong(f"cannot read results/{file} ({e})")
        value = read[file]
        for key in re.findall(r"\[[^\]]*\]|[^.\[]+", keys):
            value = _step(value, key, wrong)
        try:
            return format(value, spec)
        except (TypeError, ValueError) as e:
            wrong(f"{value!r} does not take the format {spec!r} ({e})")

    return VALUE.sub(one, text)


def _step(value, key: str, wrong):
    """One key of a ``VALUE`` reference's KEYS into ``value``."""
    if key.startswith("[") and isinstance(value, dict):
        found = [k for k in value if str(k).startswith(key[1:-1])]
        if len(found) != 1:
            wrong(f"{key} names {len(found)} keys of the mapping, not one")
        return value[found[0]]
    if key.startswith("["):
        if not isinstance(value, list) or "=" not in key:
            wrong(f"{key} picks from a list by its fields (or from a mapping by a key's start), "
                  f"not from {type(value).__name__}")
        want = dict(part.split("=", 1) for part in key[1:-1].split(","))
        found = [v for v in value if isinstance(v, dict) and all(str(v.get(k)) == w for k, w in want.items())]
        if len(found) != 1:
            wrong(f"{key} picks {len(found)} elements of the list, not one")
        return found[0]
    try:
        return value[int(key)] if isinstance(value, list) else value[key]
    except (KeyError, IndexError, ValueError, TypeError):
        wrong(f"no {key!r} there (its keys: {sorted(value)[:12] if isinstance(value, dict) else type(value).__name__})")


def verdicts(preset: str) -> list[str]:
    """``mbold.report.tables.front_sentences`` of the preset's committed records (the README's too)."""
    import readme  # docs/readme.py, beside this script
    from mbold.report import tables

    return tables.front_sentences(readme.records(preset))


def requalify_cost(results: Path) -> str:
    """The seconds of the replay that last requalified each record of ``results``, per
    notebook (the ``requalified`` entries' ``seconds`` and ``machine``), and what a run of
    each notebook replayed: a table, and a line naming what it was measured on."""
    from statistics import mean

    rows: dict = {}
    ran = 0.0  # the wall time of those records' own runs
    for path in sorted((results / "records").glob("*.json")):
        rec = json.loads(path.read_text())
        last = (rec.get("requalified") or [{}])[-1]
        if isinstance(last.get("seconds"), (int, float)):
            rows.setdefault(rec["notebook"], []).append(last)
            ran += float(rec.get("wall_seconds") or 0.0)
    if not rows:
        return "No record of this preset keeps what its requalification cost."
    lines = ["| notebook | runs | seconds per run (mean, range) | what its first run replays |", "|---|---|---|---|"]
    for notebook, entries in rows.items():
        seconds = [e["seconds"] for e in entries]
        items = entries[0]["replayed"]["items"]
        goals, learners = sum(" goal " in i for i in items), sum(i.startswith("learner ") for i in items)
        what = ", ".join(x for x in (f"{goals} goal rows" if goals else "",
                                     f"{learners} learner{'s' * (learners != 1)}, "
                                     f"{entries[0]['replayed']['rows_each']} log rows each" if learners else "") if x)
        spread = f" ({min(seconds):.0f} to {max(seconds):.0f})" if len(seconds) > 1 else ""
        lines.append(f"| {notebook} | {len(entries)} | {mean(seconds):.0f}{spread} | {what or 'its first rows'} |")
    machines = sorted({e["machine"].rsplit(",", 1)[0] + ")" for es in rows.values() for e in es})
    total = sum(e["seconds"] for es in rows.values() for e in es)
    collected = [e["collected_seconds"] for es in rows.values() for e in es if e.get("collected_seconds")]
    first = (f" {len(collected)} of the replays collected their dataset first, in {sum(collected):,.0f} s more, "
             f"counted apart (`collected_seconds`)." if collected else "")
    return ("\n".join(lines) + f"\n\n{sum(map(len, rows.values()))} records, {total:,.0f} s of the replays that "
            f"sealed them, on {'; '.join(machines)} (the `requalified` entries of `results/{results.name}/records/`), "
            f"against {ran / 60:,.0f} min of their runs' own wall time (their `wall_seconds`: "
            f"{total / max(ran, 1.0):.0%} of it).{first}")


def video_l1(results: Path) -> str:
    """Each task's video model at the end of its training, from the a2 record that trained it
    (seed 0's): its L1 on the training windows (``video.learning_curve``, scheduled sampling
    by then all but wholly its own frames) against its closed-loop validation L1
    (``validation_curve``), as a clause of a sentence."""
    from mbold.core.tasks import SPECS

    said = []
    for task in SPECS:
        path = results / "records" / f"a2_mpc-{task}-s0.json"
        if not path.exists():
            continue
        video = json.loads(path.read_text())["video"]
        train, val = video["learning_curve"]["value"][-1], (video.get("validation_curve") or {}).get("value")
        if val:
            said.append(f"{train:.4f} against {val[-1]:.4f} on {SPECS[task].label.lower()}")
    return ", ".join(said) or "no a2 record of this preset keeps both curves"


def run_title(stem: str) -> str:
    """How the site names one executed notebook: its task and seed (``a1_distance-push-s0``:
    "pushing, seed 0"); a notebook of the whole preset keeps its name."""
    parts = stem.rsplit("-", 2)
    if len(parts) != 3 or not parts[2].startswith("s"):
        return stem
    from mbold.core.tasks import SPECS

    return f"{SPECS[parts[1]].label if parts[1] in SPECS else parts[1]}, seed {parts[2][1:]}"


LEARNERS = {"q_distance": "Q-distance (A.1)", "q_shooting": "Q-shooting (C.3)", "sorb": "SoRB's distributional Q (B.4)",
            "video": "video model (A.2)", "vae": "VAE (C.1)", "temporal": "temporal regression (C.2)", "gcbc": "GCBC (B.3)"}


def train_step(path: Path) -> str:
    """``benchmarks/train_step.py``'s JSON as a table: ms per update, float32 and bfloat16, alone and two at once."""
    d = json.loads(path.read_text())
    lines = [f"Measured on {d['machine']['cpu']} ({d['machine']['cores']} cores), `{path.relative_to(ROOT)}`:", "",
             "| learner | float32 ms (alone) | bfloat16 ms | x | float32 ms (two at a time) | bfloat16 ms | x "
             "| mean loss float32 / bfloat16 | losses match |", "|---|---|---|---|---|---|---|---|---|"]
    for key, name in LEARNERS.items():
        r = d["learners"][key]
        f, b = r["float32"], r["bfloat16"]
        lines.append(f"| {name} | {1e3 * f['alone']:.1f} | {1e3 * b['alone']:.1f} | {r['speedup_alone']:.2f} "
                     f"| {1e3 * f['two_at_a_time']:.1f} | {1e3 * b['two_at_a_time']:.1f} | {r['speedup_two_at_a_time']:.2f} "
                     f"| {f['check_mean_loss']:.4g} / {b['check_mean_loss']:.4g} | {'yes' if r['losses_match'] else 'no'} |")
    return "\n".join(lines) + "\n"


def cross_path(path: Path) -> str:
    """``benchmarks/cross_path.py``'s JSON as a table: the committed records' numbers beside another machine's."""
    d = json.loads(path.read_text())
    same = lambda ok: "identical" if ok else "differ"  # noqa: E731
    both = lambda x, f="{:.3f}": (f.format(x["reference"]), f.format(x["ours"]))  # noqa: E731
    data, dist, vid, plan = d["data"], d["distance"], d["video"], d["planning"]
    frames = data["gif_frames"], data["figures_of_dataset_frames"]
    rows = [("dataset: shape, coverage", "", same(data["dataset_shape_equal"] and data["coverage_equal"])),
            ("test goals and the reference controllers' outcomes", "",
             same(data["test_goals_equal"] and data["controllers_equal"])),
            (f"rendered frames: {frames[0]['compared']} GIFs, {frames[1]['compared']} figures of dataset frames", "",
             same(not frames[0]["differ"] and not frames[1]["differ"]))]
    for key, name in (("spearman", "A.1 Spearman against steps"), ("auc_future_vs_negative", "A.1 AUC future vs negatives"),
                      ("median_predicted_steps_at_1", "A.1 median predicted steps of one-step pairs"),
                      ("final_bellman", "A.1 final Bellman error"), ("ms_per_update", "A.1 ms per update")):
        rows.append((name, *both(dist[key], "{:.1f}" if key == "ms_per_update" else "{:.3f}")))
    for key in ("psnr", "ssim"):
        rows.append((f"A.2 video model {key.upper()} at predicted steps 1 / 13",
                     *(f"{vid[key][w][0]:.3f} / {vid[key][w][-1]:.3f}" for w in ("reference", "ours"))))
    rows.append(("A.2 the planner imagines in", vid["inference_dtype"]["reference"], vid["inference_dtype"]["ours"]))
    for name, r in plan["runs"].items():
        ci = lambda w: f"{r[w]:.2f} [{r[w + '_95'][0]:.2f}, {r[w + '_95'][1]:.2f}]"  # noqa: E731
        rows.append((f"{name}: success on the first {r['goals']} goals [95% Wilson]", ci("reference"),
                     f"{ci('ours')}; same outcome on {r['same_outcome']}, {r['only_ours']} won only here, "
                     f"{r['only_reference']} only there (McNemar exact p = {r['mcnemar_p']:.2f})"))
    rows.append(("A.2 seconds per replanning step", *both(plan["seconds_per_plan"], "{:.2f}")))
    lines = [f"From `{path.relative_to(ROOT)}` (task {d['task']}):", "", "| | committed records | the other machine |",
             "|---|---|---|"] + [f"| {a} | {b} | {c} |" for a, b, c in rows]
    return "\n".join(lines) + "\n"


BENCHMARKS = {"train_step": train_step, "cross_path": cross_path}  # the website's own; the rest are mbold.report.bench.TABLES


def benchmark(name: str, path: Path) -> str:
    """The table of the benchmark ``name`` (``<!-- benchmark: name -->``) from its JSON ``path``."""
    from mbold.report import bench

    if name in BENCHMARKS:
        return BENCHMARKS[name](path)
    if name not in bench.TABLES:
        raise SystemExit(f"docs/build.py: <!-- benchmark: {name} --> names no benchmark; "
                         f"they are {sorted(BENCHMARKS) + sorted(bench.TABLES)}")
    return bench.TABLES[name](json.loads(path.read_text()), str(path.relative_to(ROOT)))


def findings(results: Path, preset: str) -> str:
    """What each run's outcomes say, in the sentences its notebook prints
    (``mbold.analysis.findings``), rendered from the records by today's statistics."""
    from mbold.study import schema
    from mbold.study.manifest import NOTEBOOK

    by_name = {p.stem: schema.today(json.loads(p.read_text())) for p in sorted((results / "records").glob("*.json"))}
    lines = [f"# Findings ({preset} preset)", "", "Each run's outcomes in the sentences its notebook prints, rendered "
             "here from the committed records (and the records each run read) by the statistics of this build "
             "(`mbold/analysis/`, and each notebook's sentences in its cell tagged `study`): a change to the statistics remakes this page and the tables, not the "
             "runs. Each sentence is about one run: one task and seed, its goals. The paper's statements are "
             "judged across seeds, goals as clusters, in the tables (`paper.md`); the tables and the executed "
             "notebooks hold the numbers behind them.", ""]
    for prefix, title in SECTIONS.items():
        mine = [(name, r) for name, r in by_name.items() if r.get("notebook", "").split("_")[0] == prefix
                and getattr(NOTEBOOK.get(r.get("notebook")), "said", None)]
        if not mine:
            continue
        lines += [f"## {title}", ""]
        for name, r in mine:
            upstream = {up.split("-")[0]: by_name[up] for up in r.get("upstream", {}) if up in by_name}
            try:
                said = NOTEBOOK[r["notebook"]].said(r["task"], r, upstream)
            except KeyError as missing:  # a record of older code, or one whose upstream record is not here
                said = [f"(not rendered: the record, or a record it read, has no {missing}; `python -m mbold "
                        f"plan --preset {preset}` says whether it is current)"]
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
