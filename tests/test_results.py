"""The committed results are what their runs wrote: every record under results/<preset>/
belongs to a run of the preset and holds what its run wrote (its seal, where it has
one). Whether a record is still of today's parameters, notebooks and code is
``python -m mbold plan``'s to say, naming the reason (tests/test_study.py tests
that); a committed record is a result of the commit it names (``commit``)."""
import json
import shutil

import pytest

from fakes import run_record, runner_writes
from mbold import provenance
from mbold.study import ROOT, Study


def committed_presets() -> list[str]:
    return sorted(p.parent.name for p in (ROOT / "results").glob("*/records") if any(p.glob("*.json")))


def broken_records(study: Study, preset: str) -> dict[str, str]:
    """Each record file of ``preset`` that no run of the preset writes, or that was
    changed after its run wrote it, with why."""
    runs = {r.stem: r for r in study.plan(preset)}
    out = {}
    for path in sorted((study.results / preset / "records").glob("*.json")):
        rec, run = json.loads(path.read_text()), runs.get(path.stem)
        if run is None:
            out[path.stem] = f"no run of preset {preset!r} writes {path.name}"
        elif provenance.sealed(rec) is False:
            out[path.stem] = "the record was changed after its run wrote it"
    return out


@pytest.mark.parametrize("preset", committed_presets())
def test_every_committed_record_is_what_a_run_of_its_preset_wrote(preset):
    broken = broken_records(Study(), preset)
    assert not broken, (f"results/{preset}/records: " + "; ".join(f"{k}: {v}" for k, v in broken.items()))


def test_the_check_sees_an_edited_record_and_one_no_run_writes(tmp_path):
    """The check above can fail: beside sealed records of a3 and a1, a hand-edited a1
    record is named, and so is a record no run writes."""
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
    assert not broken_records(study, "cpu")
    edited = study.paths(runs[-1])[1]
    edited.write_text(edited.read_text().replace('"success_rate": 0.5', '"success_rate": 0.95'))
    (tmp_path / "results" / "cpu" / "records" / "a9_old-reach-s0.json").write_text("{}")
    broken = broken_records(study, "cpu")
    assert broken == {runs[-1].stem: "the record was changed after its run wrote it",
                      "a9_old-reach-s0": "no run of preset 'cpu' writes a9_old-reach-s0.json"}


def test_the_readme_result_table_is_the_cpu_records():
    """The README's result table is ``tables.front_markdown`` of the committed cpu
    records, cell for cell."""
    from mbold import results, tables

    text = (ROOT / "README.md").read_text()
    start = text.index("<!-- result-table:")
    block = text[text.index("\n", start) + 1:text.index("<!-- end result-table -->")]
    records = [r for r in results.read_records(ROOT / "results" / "cpu") if r.get("notebook") != "tables"]
    assert block == tables.front_markdown(records)
