"""What the session's smoke study (``tests/smoke_study.py``) gives when it is replayed,
requalified or planned with a changed checkout, each test on a copy of its results.
This file comes last in a test session (``tests/conftest.py``), by when the other
worker is likely to have made the study."""
import json
import os
import shutil
from pathlib import Path

from mbold.study.runner import ROOT, Study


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


def _checkout_copy(tmp_path, edits: dict) -> dict:
    """A copy of the checkout's code, notebooks and parameters with ``edits`` (path ->
    (old text, new text)) made, and the environment that runs it instead of the checkout."""
    copy = tmp_path / "checkout"
    for d in ("mbold", "notebooks", "params"):
        shutil.copytree(ROOT / d, copy / d, ignore=shutil.ignore_patterns("__pycache__"))
    for path, (old, new) in edits.items():
        text = (copy / path).read_text()
        assert old in text, (path, old)
        (copy / path).write_text(text.replace(old, new))
    return {**os.environ, "PYTHONPATH": str(copy)}


def _mbold(env: dict, *args) -> tuple[int, str]:
    """``python -m mbold ARGS`` run from the copy of ``env`` (``_checkout_copy``)."""
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-m", "mbold", *args], env=env, cwd=env["PYTHONPATH"],
                          capture_output=True, text=True, timeout=900)
    return done.returncode, done.stdout + done.stderr


def _requalify(env: dict, results, *selection) -> tuple[int, str]:
    return _mbold(env, "requalify", "--preset", "smoke", "--goals", "2", "--rows", "2", "--results", str(results),
                  *selection)


def test_a_refactor_leaves_the_records_requalified_by_replay(smoke, tmp_path):
    """A renamed library function (mbold.evaluate's episode_outcome, and where it is
    called): the smoke records of a3 and a1 for reaching are "requalify" in plan; their
    goals and the Q-distance's first log rows, replayed with the renamed code, are the
    records', which are sealed again with today's digests and say so; the runs that read
    them stay up to date."""
    results = tmp_path / "results"
    shutil.copytree(smoke[2], results / "smoke")
    rename = ("episode_outcome", "outcome_of_episode")
    env = _checkout_copy(tmp_path, {"mbold/evaluate.py": rename, "mbold/report/explore.py": rename,
                                    "mbold/planning/cem.py": rename,
                                    "mbold/learning/train.py": ("_finished", "_done_before")})  # in the learners' code
    planned = _mbold(env, "plan", "--preset", "smoke", "--results", str(results))[1]
    assert "requalify a1_distance-reach-s0  (code changed: mbold.evaluate" in planned, planned
    code, said = _requalify(env, results, "--notebook", "a3_environments", "a1_distance", "--tasks", "reach",
                            "--seeds", "0")
    assert code == 0, said
    for stem in ("a3_environments-reach-s0", "a1_distance-reach-s0"):
        assert f"ok    {stem}: " in said, said
        rec = json.loads((results / "smoke" / "records" / f"{stem}.json").read_text())
        [entry] = rec["requalified"]
        assert entry["code_changed"] == ["mbold.evaluate", "mbold.learning.train", "mbold.planning.cem"]
        assert entry["fingerprint_was"] == smoke[1].every[stem]["fingerprint"]
        was = json.loads((smoke[2] / "records" / f"{stem}.json").read_text())
        assert {k: v for k, v in rec.items() if k not in ("code", "fingerprint", "upstream", "requalified", "seal")} \
            == {k: v for k, v in was.items() if k not in ("code", "fingerprint", "upstream", "seal")}
    a1 = json.loads((results / "smoke" / "records" / "a1_distance-reach-s0.json").read_text())
    assert [i for i in a1["requalified"][0]["replayed"]["items"] if i.startswith("learner models/distances/q-reach")]
    # the models are named anew, not copied: the record lists the same files, an alias names each
    assert a1["models"] == json.loads((smoke[2] / "records" / "a1_distance-reach-s0.json").read_text())["models"]
    assert sorted(p.name for p in (results / "smoke" / "models").rglob("*.safetensors")) == \
        sorted(p.name for p in (smoke[2] / "models").rglob("*.safetensors"))
    named = a1["requalified"][0]["named"]
    assert named and all(json.loads((results / "smoke" / today).with_suffix(".alias").read_text())["model"]
                         == str(Path(kept).relative_to("models")) for kept, today in named.items())
    planned = _mbold(env, "plan", "--preset", "smoke", "--results", str(results))[1]
    assert "done  a1_distance-reach-s0" in planned and "done  a3_environments-reach-s0" in planned, planned
    assert "requalify a2_mpc-reach-s0  (code changed: mbold.evaluate" in planned  # not selected, still to replay
    assert not (results / "smoke" / "requalify").exists() or not list((results / "smoke" / "requalify").iterdir())


def test_a_changed_number_has_the_record_refused_naming_the_first_difference(smoke, tmp_path):
    """Reaching's success threshold changed in the code (5 cm to 0.1 mm): the a3 record's
    first goal, replayed, is no longer a success; the record stays to do and the
    command fails, naming the goal and the value recorded and now; plan says the same."""
    results = tmp_path / "results"
    shutil.copytree(smoke[2], results / "smoke")
    env = _checkout_copy(tmp_path, {"mbold/core/tasks.py": ('(0.6, 0.6, 0.3, 0.3), 0.05, "arm end effector",',
                                                           '(0.6, 0.6, 0.3, 0.3), 0.0001, "arm end effector",')})
    before = (results / "smoke" / "records" / "a3_environments-reach-s0.json").read_text()
    code, said = _requalify(env, results, "--notebook", "a3_environments", "--tasks", "reach", "--seeds", "0")
    assert code == 1, said
    assert "DIFF  a3_environments-reach-s0: controllers.scripted goal 0: success True recorded, False here" in said, said
    assert (results / "smoke" / "records" / "a3_environments-reach-s0.json").read_text() == before
    planned = _mbold(env, "plan", "--preset", "smoke", "--results", str(results))[1]
    line = next(s for s in planned.splitlines() if "a3_environments-reach-s0" in s)
    assert line.startswith("todo  a3_environments-reach-s0") and "its requalification found controllers." in line


TOY = '''# %% [markdown]
# # A toy notebook: the smallest a study can run

# %% tags=["parameters"]
task = "reach"
seed = 0
preset = "smoke"
results_dir = ""
record_path = ""

# %%
print(task, seed)

# %% tags=["study"]
from mbold.study.manifest import Notebook

STUDY = Notebook(evaluation=(), shared=(), record={"said": str})
'''


def test_a_new_notebook_is_its_file_and_its_parameters_and_stales_no_other_run(smoke, tmp_path):
    """A toy notebook added to a copy of the checkout (its file, with its declaration,
    and the smoke preset's parameter file): plan lists its runs to do after a3's, and
    every other run of the smoke results as it was without the toy."""
    results = tmp_path / "results"
    shutil.copytree(smoke[2], results / "smoke")
    before = _mbold(_checkout_copy(tmp_path / "before", {}), "plan", "--preset", "smoke", "--results",
                    str(results))[1]
    env = _checkout_copy(tmp_path, {})
    (tmp_path / "checkout" / "notebooks" / "z_toy.py").write_text(TOY)
    (tmp_path / "checkout" / "params" / "smoke" / "z_toy.yaml").write_text("tasks: [reach]\n")
    code, planned = _mbold(env, "plan", "--preset", "smoke", "--results", str(results))
    assert code == 0, planned
    def runs(text):  # each run of a task but the toy's, as plan lists it
        return [s for s in text.splitlines() if s.startswith(("done", "todo", "requalify")) and "-s" in s.split()[1]
                and not s.split()[1].startswith("z_toy")]
    lines = planned.splitlines()
    assert [s for s in lines if s.startswith("todo  z_toy")] == ["todo  z_toy-reach-s0  (no record)",
                                                                  "todo  z_toy-reach-s1  (no record)"]
    assert runs(planned) == runs(before) and len(runs(planned)) == len(runs(before)) == 30, planned
    order = [s.split()[1] for s in lines if s.startswith(("done", "todo"))]
    assert order.index("z_toy-reach-s0") > order.index("a3_environments-reach-s0")
