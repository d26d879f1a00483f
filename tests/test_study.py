"""The runner: bad parameters fail at once with the file and key; the a3 notebook
runs under the smoke preset through the same runner as `make reproduce`."""
import json
import shutil
from pathlib import Path

import pytest

from mbold.study import NOTEBOOKS, ROOT, Study, StudyError, main


@pytest.fixture
def root(tmp_path):
    """A copy of the checkout's notebooks and parameter files to break."""
    for d in ("notebooks", "params"):
        shutil.copytree(ROOT / d, tmp_path / d)
    return tmp_path


def write(root, preset, name, text):
    path = root / "params" / preset / f"{name}.yaml"
    path.write_text(text)
    return path


def test_every_preset_has_a_file_for_every_notebook():
    study = Study()
    assert {"smoke", "cpu", "paper"} <= set(study.presets())
    for preset in ("smoke", "cpu", "paper"):
        for name in NOTEBOOKS:
            assert study.plan(preset, [name]), (preset, name)


def test_unknown_preset(root):
    with pytest.raises(StudyError, match=r"unknown preset 'fast'.*expected one of \['cpu', 'paper', 'smoke'\]"):
        Study(root).plan("fast")


def test_unknown_notebook(root):
    with pytest.raises(StudyError, match="unknown notebook 'a9_magic'"):
        Study(root).plan("smoke", ["a9_magic"])


def test_unknown_key_names_file_and_key(root):
    path = write(root, "smoke", "a3_environments", "tasks: [reach]\nepisods: 10\n")
    with pytest.raises(StudyError) as e:
        Study(root).plan("smoke")
    assert str(path) in str(e.value) and "unknown key 'episods'" in str(e.value)


def test_wrong_type_names_file_and_key(root):
    path = write(root, "smoke", "a3_environments", "episodes: many\n")
    with pytest.raises(StudyError) as e:
        Study(root).plan("smoke")
    assert str(path) in str(e.value) and "key 'episodes' must be of type int" in str(e.value)


@pytest.mark.parametrize("text,key", [("tasks: [reach, fly]\n", "tasks"), ("seeds: [0, one]\n", "seeds"),
                                      ("task: push\n", "task")])
def test_runner_keys_are_checked(root, text, key):
    write(root, "smoke", "a3_environments", text)
    with pytest.raises(StudyError, match=f"key '{key}'"):
        Study(root).plan("smoke")


def test_missing_parameter_file(root):
    (root / "params" / "cpu" / "a3_environments.yaml").unlink()
    with pytest.raises(StudyError, match="has no parameter file for notebook 'a3_environments'"):
        Study(root).plan("cpu")


def test_cli_reports_errors_without_traceback(capsys):
    assert main(["run", "--preset", "nope"]) == 2
    assert "unknown preset 'nope'" in capsys.readouterr().err


def test_selection_by_task_and_seed(root):
    write(root, "smoke", "a3_environments", "tasks: [reach, push]\nseeds: [0, 1]\n")
    runs = Study(root).plan("smoke", tasks=["push"], seeds=[1])
    assert [(r.task, r.seed) for r in runs] == [("push", 1)]
    with pytest.raises(StudyError, match="unknown task 'fly'"):
        Study(root).plan("smoke", tasks=["fly"])


def test_a3_notebook_under_smoke_preset(tmp_path):
    study = Study(results=tmp_path / "results")
    records = study.run("smoke", ["a3_environments"], progress=False)
    assert {r["task"] for r in records} == {"reach", "push", "door"}
    for rec in records:
        out = tmp_path / "results" / "smoke"
        assert (out / "notebooks" / f"a3_environments-{rec['task']}-s0.ipynb").exists()
        assert all((out / "figures" / f).exists() for f in rec["figures"])
        saved = json.loads((out / "records" / f"a3_environments-{rec['task']}-s0.json").read_text())
        assert saved["wall_seconds"] > 0 and saved["params"]["episodes"] == 12
        ctrl = saved["controllers"]
        assert ctrl["noop"]["success_rate"] == 0.0  # test goals need real motion
        assert len(ctrl["scripted"]["per_goal"]) == saved["test_goals"]["n_goals"] == 4
        assert saved["dataset"]["episodes"] == 12
    reach = next(r for r in records if r["task"] == "reach")
    assert reach["controllers"]["scripted"]["success_rate"] == 1.0  # reaching goals are reachable
    # up to date: nothing runs again; a changed parameter reruns just that notebook
    assert study.run("smoke", ["a3_environments"], progress=False) == []
    assert len(study.run("smoke", ["a3_environments"], tasks=["reach"], force=True, progress=False)) == 1


def test_changed_parameters_change_the_fingerprint(root):
    before = Study(root).plan("smoke", tasks=["reach"])[0].fingerprint()
    write(root, "smoke", "a3_environments", "tasks: [reach]\nepisodes: 13\nn_goals: 4\n")
    after = Study(root).plan("smoke", tasks=["reach"])[0].fingerprint()
    assert before != after
