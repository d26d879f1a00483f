"""The committed results are of today's parameters and notebooks: every record under
results/<preset>/ was written by a run of the preset with the parameters and notebook
source it has today and holds what its run wrote (its seal, where it has one), so a
change that would make a committed result stale fails here until the run is made
again, or until the preset is listed in ``KNOWN_STALE`` with the reason; a listing
fails once none of the preset's records is stale any more. The library's code is not
checked here: a committed record is a result of the commit it names (``commit``),
and ``python -m mbold plan`` marks it to do, naming the modules, once the code it ran
with has changed (tests/test_study.py tests that)."""
import json
import shutil

import pytest

from fakes import run_record, runner_writes
from mbold.study import provenance
from mbold.study.runner import ROOT, Study


# preset -> why its committed records are not of today's parameters and notebooks
KNOWN_STALE: dict[str, str] = {}


def committed_presets() -> list[str]:
    return sorted(p.parent.name for p in (ROOT / "results").glob("*/records") if any(p.glob("*.json")))


def stale_records(study: Study, preset: str) -> dict[str, str]:
    """Each record file of ``preset`` whose run's parameters or notebook differ from
    today's, or that was changed after its run wrote it, with why (runs without a
    record are not listed: a preset may be partly run)."""
    runs = {r.stem: r for r in study.plan(preset)}
    out = {}
    for path in sorted((study.results / preset / "records").glob("*.json")):
        rec, run = json.loads(path.read_text()), runs.get(path.stem)
        # a record from before records kept their code has its inputs' hash as its fingerprint
        inputs = rec.get("inputs", None if "code" in rec else rec.get("fingerprint"))
        if run is None:
            out[path.stem] = f"no run of preset {preset!r} writes {path.name}"
        elif provenance.sealed(rec) is False:
            out[path.stem] = "the record was changed after its run wrote it"
        elif inputs != run.inputs():
            out[path.stem] = "parameters or notebook changed"
    return out


@pytest.mark.parametrize("preset", committed_presets())
def test_every_committed_record_is_of_todays_parameters_and_notebooks(preset):
    stale = stale_records(Study(), preset)
    broken = {k: v for k, v in stale.items() if v != "parameters or notebook changed"}
    assert not broken, f"results/{preset}/records: " + "; ".join(f"{k}: {v}" for k, v in broken.items())
    if preset in KNOWN_STALE:
        assert stale, (f"no record of results/{preset} is stale any more: remove {preset!r} from KNOWN_STALE "
                       f"({KNOWN_STALE[preset]})")
        return
    assert not stale, (f"results/{preset}/records are stale (`python -m mbold plan --preset {preset}`; run them again "
                       f"or remove them): " + "; ".join(f"{k}: {v}" for k, v in stale.items()))


def test_the_check_sees_a_changed_notebook_and_an_edited_record(tmp_path):
    """The check above can fail: with up-to-date records of a3 and a1, one changed line
    of the a3 notebook marks its records stale, a hand-edited a1 record is named, and
    so is a record no run writes."""
    for d in ("notebooks", "params"):
        shutil.copytree(ROOT / d, tmp_path / d)
    study = Study(tmp_path)
    runs = study.plan("cpu", ["a3_environments", "a1_distance"])
    for run in runs:  # what the runner writes when a run finishes
        nb_path, rec_path = study.paths(run)
        for path in (nb_path, rec_path):
            path.parent.mkdir(parents=True, exist_ok=True)
        nb_path.write_text("{}")
        ups = {u.stem: json.loads(study.paths(u)[1].read_text())["fingerprint"] for u in study.upstream(run, runs)}
        runner_writes(rec_path, **run_record(run, ups, success_rate=0.5))
    assert not stale_records(study, "cpu")
    assert not any(study.status(study.plan("cpu", ["a3_environments", "a1_distance"])).values())
    source = tmp_path / "notebooks" / "a3_environments.py"
    source.write_text(source.read_text() + "\n# %%\nprint('changed')\n")
    edited = study.paths(runs[-1])[1]
    edited.write_text(edited.read_text().replace('"success_rate": 0.5', '"success_rate": 0.95'))
    (tmp_path / "results" / "cpu" / "records" / "a9_old-reach-s0.json").write_text("{}")
    stale = stale_records(study, "cpu")
    assert {stale[r.stem] for r in runs if r.notebook == "a3_environments"} == {"parameters or notebook changed"}
    assert stale[runs[-1].stem] == "the record was changed after its run wrote it"
    assert stale["a9_old-reach-s0"] == "no run of preset 'cpu' writes a9_old-reach-s0.json"


def _readme():
    import sys

    sys.path.insert(0, str(ROOT / "docs"))
    try:
        import readme
    finally:
        sys.path.remove(str(ROOT / "docs"))
    return readme


def test_the_readmes_table_and_verdicts_are_the_cpu_records():
    """The README's result table and its verdicts are what ``tables.front_markdown`` and
    ``tables.front_sentences`` give of the committed cpu records, character for
    character (``make readme`` writes them)."""
    readme = _readme()
    text = (ROOT / "README.md").read_text()
    assert readme.regenerated(text, "cpu") == text, "a generated block of the README is not the records': `make readme`"
    assert readme.main(["--check"]) == 0


def test_an_edited_record_changes_the_readmes_figures(tmp_path):
    """A copy of the cpu records with MBOLD's first pushing goals of seed 0 made failures
    (the record sealed again, as a run would have written it) gives another table and
    other verdicts: the README's check fails on it."""
    import json

    readme = _readme()
    shutil.copytree(ROOT / "results" / "cpu" / "records", tmp_path / "cpu" / "records")
    path = tmp_path / "cpu" / "records" / "a2_mpc-push-s0.json"
    rec = json.loads(path.read_text())
    for row in rec["runs"]["mbold"]["per_goal"][:30]:
        row["success"] = False
    rec["runs"]["mbold"]["success_rate"] = sum(r["success"] for r in rec["runs"]["mbold"]["per_goal"]) / 100
    rec["seal"] = provenance.seal({k: v for k, v in rec.items() if k != "seal"})
    path.write_text(json.dumps(rec))
    text = (ROOT / "README.md").read_text()
    edited = readme.regenerated(text, "cpu", results=tmp_path)
    assert edited != text
    before, after = readme.blocks("cpu"), readme.blocks("cpu", results=tmp_path)
    assert before["result-table"] != after["result-table"] and before["verdicts"] != after["verdicts"]


def test_make_readme_writes_each_block_between_its_markers_and_nothing_else():
    readme = _readme()
    text = "# x\n<!-- verdicts: a note -->\nold\n<!-- end verdicts -->\nafter\n"
    assert readme.replaced(text, "verdicts", "new\n") == "# x\n<!-- verdicts: a note -->\nnew\n<!-- end verdicts -->\nafter\n"
    with pytest.raises(ValueError, match="no block between '<!-- result-table:'"):
        readme.replaced("# x\n", "result-table", "| new |\n")


def test_the_website_shows_every_benchmark_table_and_committed_table_it_names():
    """The website's pages name every ``mbold.report.bench`` table, which ``docs/build.py``
    makes from its committed ``results/benchmarks`` JSON when it builds them (so the
    pages' numbers are the JSON's), and every committed table they include exists."""
    import re
    import sys

    from mbold.report import bench

    sys.path.insert(0, str(ROOT / "docs"))
    import build

    pages = "".join(p.read_text() for p in sorted((ROOT / "docs").glob("*.md")))
    names = re.findall(r"<!-- benchmark: (\w+) -->", pages)
    assert set(bench.TABLES) <= set(names), sorted(set(bench.TABLES) - set(names))
    for name in names:
        table = build.benchmark(name, ROOT / "results" / "benchmarks" / f"{name}.json")
        assert table.startswith(("Measured on", "From `")) and "|---|" in table, name
    for path in re.findall(r"<!-- include: (results/\S+\.md) -->", pages):
        assert (ROOT / path).is_file(), path
    assert "<!-- benchmark:" not in (ROOT / "README.md").read_text()  # the README is a front page


MODELS_BOUND = 150 * 2**20  # bytes of a preset's committed results/<preset>/models, checkpoints included


@pytest.mark.parametrize("preset", committed_presets())
def test_the_committed_models_stay_under_their_bound(preset):
    """The models a preset keeps in its results (``mbold.learning.train``: the weights
    planning and evaluation read, and a stopped training's checkpoint) are committed
    with its records; together they stay under ``MODELS_BOUND``, and every record names
    only models that are there, with their size."""
    from mbold.study.records import read_records

    folder = ROOT / "results" / preset / "models"
    files = [p for p in folder.rglob("*") if p.is_file()] if folder.exists() else []
    total = sum(p.stat().st_size for p in files)
    assert total <= MODELS_BOUND, f"results/{preset}/models holds {total / 2**20:.1f} MB (bound 150 MB)"
    for r in read_records(ROOT / "results" / preset):
        for m in r.get("models", ()):
            path = ROOT / "results" / preset / m["path"]
            assert path.is_file() and path.stat().st_size == m["bytes"], (r.get("notebook"), m["path"])


def test_the_requalification_cost_on_the_reliability_page_is_the_records(tmp_path):
    """The reliability page's table of what requalification cost is made from the records'
    ``requalified`` entries when the site is built: an edited entry (in a copy) changes it."""
    import sys

    sys.path.insert(0, str(ROOT / "docs"))
    import build

    assert "<!-- requalify-cost -->" in (ROOT / "docs" / "reliability.md").read_text()
    shutil.copytree(ROOT / "results" / "cpu" / "records", tmp_path / "cpu" / "records")
    before = build.requalify_cost(tmp_path / "cpu")
    assert "| a1_distance | 9 |" in before and "|---|" in before, before
    path = tmp_path / "cpu" / "records" / "a1_distance-push-s0.json"
    rec = json.loads(path.read_text())
    rec["requalified"][-1]["seconds"] = 99999.0
    path.write_text(json.dumps(rec))
    after = build.requalify_cost(tmp_path / "cpu")
    assert after != before and "99999" in after
    rec["requalified"][-1]["collected_seconds"] = 420.0  # a replay that collected its dataset first
    path.write_text(json.dumps(rec))
    collected = [q["collected_seconds"] for q in ((json.loads(p.read_text()).get("requalified") or [{}])[-1]
                                                   for p in (tmp_path / "cpu" / "records").glob("*-s*.json"))
                 if q.get("collected_seconds")]
    assert 420.0 in collected
    assert f"{len(collected)} of the replays collected their dataset first, in {sum(collected):,.0f} s more" \
        in build.requalify_cost(tmp_path / "cpu")


def test_every_figure_a_page_names_from_an_artifact_is_there_and_an_edited_one_changes_the_page(tmp_path):
    """The pages' prose names its measured figures as ``{{ FILE KEYS | SPEC }}``
    (``docs/build.py``'s ``values``), made from the committed JSON when the site is built:
    every one on the pages is found, one naming a missing key stops the build naming the
    page, and an edited artifact (in a copy of the results) changes what the page says."""
    import sys

    sys.path.insert(0, str(ROOT / "docs"))
    import build

    pages = {p.name: p.read_text() for p in sorted((ROOT / "docs").glob("*.md"))}
    named = {p: build.VALUE.findall(t) for p, t in pages.items()}
    assert sum(map(len, named.values())) >= 20, named
    for page, text in pages.items():
        made = build.values(text, page)
        assert "{{" not in made and "}}" not in made, page
    with pytest.raises(SystemExit, match=r"running\.md: \{\{ benchmarks/video_update\.json rows\.cdna5"):
        build.values("{{ benchmarks/video_update.json rows.cdna5.update_ratio | .1f }}", "running.md")
    shutil.copytree(ROOT / "results" / "benchmarks", tmp_path / "benchmarks")
    path = tmp_path / "benchmarks" / "video_update.json"
    d = json.loads(path.read_text())
    d["rows"]["cdna4"]["update_ratio"] = 9.87
    path.write_text(json.dumps(d))
    before, after = build.values(pages["methods.md"], "methods.md"), build.values(pages["methods.md"], "methods.md", tmp_path)
    assert "cost 9.9\n  times an update" in after and "9.9" not in before
