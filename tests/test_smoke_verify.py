"""The session's smoke study (``tests/smoke_study.py``) replayed by ``verify`` from a copy
of its results: reaching's runs, goal by goal, and a record edited or a model gone. This
file comes after the study is likely made (``tests/conftest.py``)."""
import json
import shutil

from mbold.study.runner import Study


def test_verify_replays_the_recorded_goals_exactly_on_their_path_and_reports_a_record_that_disagrees(smoke, tmp_path,
                                                                                                     capsys):
    """A copy of the smoke results (as a clone of committed ones): every run's first goals,
    played again by its notebook from the models in the results, give their rows exactly
    (the same machine and compute path), Dreamer's first log rows its learning curve. An
    outcome edited in a record, sealed again as though its run had written it, is
    reported and fails the command; so does a record whose model is gone."""
    from mbold.study import provenance
    from mbold.study.runner import main
    from mbold.study.verify import verify

    results = tmp_path / "results"
    shutil.copytree(smoke[2], results / "smoke")
    for other in (results / "smoke" / "records").glob("*-[pd][uo][so][hr]-s*.json"):  # reaching's alone, seed 0
        other.unlink()
    for other in (results / "smoke" / "records").glob("*-s1.json"):
        other.unlink()
    lines = []
    replays = verify(Study(results=results), "smoke", goals=1, out=lines.append)
    assert {r.run.split("-")[0] for r in replays} == {nb for nb, task in smoke[1] if task == "reach"}
    assert all(r.ok for r in replays) and not [s for s in lines if s.startswith(("skip", "DIFF"))], lines
    assert {(r.run, r.evaluation) for r in replays} >= {("a2_mpc-reach-s0", "runs.replan_13"),
                                                        ("c3_q_policy-reach-s0", "runs.mbold_actor"),
                                                        ("b4_sorb-reach-s0", "record")}
    assert all(r.exact() == (1, 1) and r.agree() == (0, 0) for r in replays if not r.note), lines
    [dreamer] = [s for s in lines if s.startswith("ok    b2_dreamer-reach-s0 learner Dreamer")]
    assert "its first 2 log rows as recorded; its goals not replayed, its model not kept" in dreamer
    # its report vouches for every record it replayed, and for no other
    from mbold.study.records import unverified, verified

    stems = sorted(p.stem for p in (results / "smoke" / "records").glob("*.json") if p.stem != "tables")
    replayed = {r.run for r in replays}
    assert set(verified(results / "smoke")) == replayed
    assert set(unverified(results / "smoke", stems)) == set(stems) - replayed
    path = results / "smoke" / "records" / "a2_mpc-reach-s0.json"
    rec = json.loads(path.read_text())
    rec["runs"]["mbold"]["per_goal"][1]["distance"] += 0.01
    rec["seal"] = provenance.seal(rec)
    path.write_text(json.dumps(rec))
    capsys.readouterr()
    assert main(["verify", "--preset", "smoke", "--goals", "2", "--notebook", "a2_mpc", "--tasks", "reach",
                 "--results", str(results)]) == 1
    said = capsys.readouterr().out.splitlines()
    [diff] = [s for s in said if s.startswith("DIFF")]
    assert diff.startswith("DIFF  a2_mpc-reach-s0 runs.mbold: 1/2 goals exactly as recorded on this path")
    assert f"; goal 1: distance {rec['runs']['mbold']['per_goal'][1]['distance']!r} recorded, " in diff
    assert "a2_mpc-reach-s0" in unverified(results / "smoke", stems)  # another record now, and it differs
    gcbc = next(m for m in smoke[1]["b3_gcbc", "reach"]["models"])
    (results / "smoke" / gcbc["path"]).unlink()
    assert main(["verify", "--preset", "smoke", "--goals", "1", "--notebook", "b3_gcbc", "--tasks", "reach",
                 "--results", str(results)]) == 1
    [skip] = [s for s in capsys.readouterr().out.splitlines() if s.startswith("skip")]
    assert skip.startswith("skip  b3_gcbc-reach-s0: CorruptArtifact: ") and "is missing" in skip
