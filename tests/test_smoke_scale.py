"""A preset derived from the smoke preset (``params/smoke-scale/``, ``base: smoke``) run on
a copy of the session's smoke study (``tests/smoke_study.py``): its a1 trains reaching's
distance for twice the smoke updates, kept at the smoke count, and a1_scale plans with it on
the smoke test goals with the smoke preset's planner and video model, read from the smoke
results; a1_choices trains the smoke distance with two of the release's choices turned and
plans with each on the smoke ladder's goals. The derived preset runs once for this file
(``scaled``); each test reads it, and the one that stales a base record does so on a copy.
This file comes last in a test session (``tests/conftest.py``)."""
import json
import shutil
from dataclasses import dataclass
from pathlib import Path

import pandas as pd
import pytest

from mbold.distances.choices import CHOICES
from mbold.report import tables
from mbold.study import provenance
from mbold.study.presets import StudyError
from mbold.study.runner import Study


@dataclass(frozen=True)
class Scaled:
    results: Path  # the folder holding smoke/ (a copy of the study's) and smoke-scale/
    records: dict  # the derived preset's records by "<notebook>-s<seed>"
    base_models: list  # the files under smoke/models before the derived preset ran

    def a2(self, seed: int = 0) -> dict:
        return json.loads((self.results / "smoke" / "records" / f"a2_mpc-reach-s{seed}.json").read_text())


def _models(results: Path) -> list:
    return sorted(str(p.relative_to(results)) for p in (results / "smoke" / "models").rglob("*"))


@pytest.fixture(scope="module")
def scaled(smoke, tmp_path_factory) -> Scaled:
    results = tmp_path_factory.mktemp("scale") / "results"
    shutil.copytree(smoke[2], results / "smoke")
    before = _models(results)
    got = Study(results=results).run("smoke-scale", progress=False, jobs=2)
    return Scaled(results, {f"{r['notebook']}-s{r['seed']}": r for r in got}, before)


def test_a_derived_preset_plans_its_own_distance_with_the_base_presets_models(scaled):
    """Its a1 runs at its own scale; a1_scale reads the smoke preset's video model (the same
    file its a2 listed) and trains nothing, nor adds anything to the smoke results. Seed 0
    takes the base rungs from the smoke a2 ladder and plans rung (ii) with the kept distance
    too; seed 1, which the smoke ladder skips, plans the base rungs itself. Its record answers
    to the base runs it read, and the goals along the ceiling's path are ones the ceiling
    reaches."""
    got, a2 = scaled.records, scaled.a2()
    assert set(got) == {"a1_distance-s0", "a1_distance-s1", "a1_scale-s0", "a1_scale-s1", "a1_choices-s0",
                        "tables-sNone"}
    assert got["a1_distance-s0"]["iterations"] == 12 and got["a1_distance-s0"]["dataset"]["episodes"] == 40
    [video] = [m for m in a2["models"] if m["path"].startswith("models/video/")]
    for seed in (0, 1):
        rec = got[f"a1_scale-s{seed}"]
        assert {m["path"]: m["sha256"] for m in rec["models"]}[f"../smoke/{video['path']}"] == video["sha256"]
        assert not any(m["trained_here"] for m in rec["models"])  # every model read: a1's, smoke's
        n = len(rec["rungs"]["video_learned_distance"]["per_goal"])
        assert n == rec["n_goals"] == 4 == len(rec["rungs"]["simulator_learned_distance"]["per_goal"])
        assert rec["base_rungs"]["video_learned_distance"] == scaled.a2(seed)["runs"]["mbold"]  # MBOLD, every seed
        assert all(g["machine"] for k in rec["rungs"] for g in rec["rungs"][k]["per_goal"])  # each row its path
        assert set(rec["upstream"]) == {f"a1_distance-reach-s{seed}", f"smoke/a1_distance-reach-s{seed}",
                                        f"smoke/a2_mpc-reach-s{seed}"}
        reached = {g["goal"] for g in rec["base_rungs"]["simulator_true_cost"]["per_goal"] if g["success"]}
        for e in rec["along_ceiling_path"]:  # goals the ceiling reaches and this distance misses
            assert e["goal"] in reached
            assert e["ceiling_success"] and {len(e[d]["steps"]) for d in ("ours", "base")} == {31}
    s0, s1 = got["a1_scale-s0"], got["a1_scale-s1"]
    assert s0["base_planned_here"] == [] and s0["base_rungs"]["simulator_true_cost"] == a2["ladder"]["simulator_true_cost"]
    assert s1["base_planned_here"] == ["simulator_true_cost", "simulator_learned_distance"]
    assert set(s0["along_training"]) == {"6"} and s1["along_training"] == {}
    assert _models(scaled.results) == scaled.base_models


def test_the_release_choices_train_at_the_base_scale_and_plan_on_the_base_ladders_goals(scaled):
    """a1_choices, on the seed the smoke ladder ran: each variant is the smoke a1 config with
    its change alone, trained on the smoke data into this preset's models (the smoke results
    gain nothing: the first test), checked with A.1's diagnostics and planned with the true
    simulator and the ladder's planner on the ladder's goals, beside the ladder's own rows of
    rungs (i) and (ii)."""
    rec, a2 = scaled.records["a1_choices-s0"], scaled.a2()
    base = json.loads((scaled.results / "smoke" / "records" / "a1_distance-reach-s0.json").read_text())
    n = rec["n_goals"]
    assert list(rec["runs"]) == ["density_gap", "rewards_0_1"] and rec["planner"] == a2["planner"]
    assert n == len(a2["ladder"]["simulator_learned_distance"]["per_goal"]) > 0
    for k in ("simulator_true_cost", "simulator_learned_distance"):
        assert rec["base_rungs"][k] == a2["ladder"][k]["per_goal"][:n]
    for name, run in rec["runs"].items():
        assert run["change"] == CHOICES[name] and len(run["per_goal"]) == n
        assert all(g["machine"] for g in run["per_goal"])
        assert 0 <= run["diagnostics"]["auc_future_vs_negative"] <= 1
    trained = [m for m in rec["models"] if m.get("trained_here")]
    assert len(trained) == 2 and not any(m["path"].startswith("..") for m in trained)
    assert rec["upstream"].keys() == {"smoke/a1_distance-reach-s0", "smoke/a2_mpc-reach-s0"}
    assert rec["base_distance"]["iterations"] == base["iterations"]


def test_the_derived_presets_tables_give_each_rung_at_both_scales(scaled):
    """Each rung at both scales over both seeds (rung (i) the base's alone), rung (ii) along
    the training on seed 0: kept, finished and the base preset's; then every run done."""
    out = scaled.results / "smoke-scale" / "tables"
    table = pd.read_csv(out / "scale.csv")
    assert list(table["rung"]) == list(tables.SCALE_RUNGS.values()) and set(table["seeds"]) == {2}
    assert table["this - base"].isna().tolist() == [True, False, False]
    along = pd.read_csv(out / "scale_along_training.csv")
    assert list(along["update"]) == [6, 12, 6] and list(along["episodes"]) == [40] * 3
    assert (out / "scale.png").exists()
    study = Study(results=scaled.results)
    assert not any(study.status(study.plan("smoke-scale")).values())


def test_a_base_record_no_longer_current_stales_the_run_that_read_it(scaled, tmp_path):
    """The smoke a2 of seed 0 with other inputs (on a copy): the a1_scale runs that read it,
    or read the smoke a2 of seed 1 (which reads the video model seed 0 trains), are not up to
    date, its a1 runs are, and running one is refused before anything runs."""
    results = tmp_path / "results"
    shutil.copytree(scaled.results, results)
    a2 = scaled.a2()
    a2["inputs"], a2["fingerprint"] = "0" * 16, "0" * 16
    a2.pop("seal")
    (results / "smoke" / "records" / "a2_mpc-reach-s0.json").write_text(json.dumps({**a2, "seal": provenance.seal(a2)}))
    study = Study(results=results)
    state = study.status(study.plan("smoke-scale"))
    assert state["a1_scale-reach-s0"] == "depends on smoke/a2_mpc-reach-s0, not up to date"
    assert state["a1_scale-reach-s1"] == "depends on smoke/a2_mpc-reach-s1, not up to date"
    assert state["a1_choices-reach-s0"] == "depends on smoke/a2_mpc-reach-s0, not up to date"
    assert state["a1_distance-reach-s0"] == state["a1_distance-reach-s1"] == ""
    with pytest.raises(StudyError, match=r"a1_scale-reach-s0 reads smoke/a2_mpc-reach-s0, which is not up to date "
                                         r"\(parameters or notebook changed\)"):
        study.run("smoke-scale", ["a1_scale"], seeds=[0], progress=False)
