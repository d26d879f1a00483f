"""The committed results are the current code's: every record under results/<preset>/
has the fingerprint the notebook and parameters give today, and so do the records
it read, so a change that would make a committed result stale fails here until the
run is made again."""
import json
import shutil

import pytest

from mbold.study import ROOT, Study


def committed_presets() -> list[str]:
    return sorted(p.parent.name for p in (ROOT / "results").glob("*/records") if any(p.glob("*.json")))


def stale_records(study: Study, preset: str) -> dict[str, str]:
    """Each record file of ``preset`` that is not up to date, with why (runs without a
    record are not listed: a preset may be partly run)."""
    runs = study.plan(preset)
    status = study.status(runs)
    planned = {r.stem for r in runs}
    out = {}
    for path in sorted((study.results / preset / "records").glob("*.json")):
        stem = path.stem
        if stem not in planned:
            out[stem] = f"no run of preset {preset!r} writes {path.name}"
        elif status[stem]:
            out[stem] = status[stem]
    return out


@pytest.mark.parametrize("preset", committed_presets())
def test_every_committed_record_is_up_to_date(preset):
    stale = stale_records(Study(), preset)
    assert not stale, (f"results/{preset}/records are stale (`python -m mbold plan --preset {preset}`; run them again "
                       f"or remove them): " + "; ".join(f"{k}: {v}" for k, v in stale.items()))


def test_the_check_sees_a_changed_notebook(tmp_path):
    """The check above can fail: with up-to-date records of a3 and a1, one changed line
    of the a3 notebook marks its records, and the a1 records that read them, stale; a
    record no run writes is named too."""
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
        rec_path.write_text(json.dumps({"fingerprint": run.fingerprint(), "upstream": ups}))
    assert not stale_records(study, "cpu")
    source = tmp_path / "notebooks" / "a3_environments.py"
    source.write_text(source.read_text() + "\n# %%\nprint('changed')\n")
    (tmp_path / "results" / "cpu" / "records" / "a9_old-reach-s0.json").write_text("{}")
    stale = stale_records(study, "cpu")
    assert {stale[r.stem] for r in runs if r.notebook == "a3_environments"} == {"parameters or notebook changed"}
    assert all(stale[r.stem].startswith("depends on a3_environments") for r in runs if r.notebook == "a1_distance")
    assert stale["a9_old-reach-s0"] == "no run of preset 'cpu' writes a9_old-reach-s0.json"
