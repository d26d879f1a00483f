"""The runner: bad parameters fail at once with the file and key, what is stale and
why, the order and scheduling of runs, and what a fault leaves (the smoke preset's
run through it is tests/test_smoke.py and the two files beside it)."""
import json
import os
import re

import pytest
import yaml

from fakes import run_record, runner_writes
from mbold.core import code
from mbold.study import provenance, runner
from mbold.study.scheduler import _executing, client, fill, priorities, to_start
from mbold.study.manifest import NOTEBOOK, NOTEBOOKS, READS, STUDY_WIDE
from mbold.study.presets import StudyError
from mbold.study.records import RunnerLog
from mbold.study.runner import ROOT, Study, main


def write(root, preset, name, text):
    """Override top-level keys of a parameter file with those of ``text`` (YAML); text that
    is not a mapping of keys is appended as it is."""
    path = root / "params" / preset / f"{name}.yaml"
    old = yaml.safe_load(path.read_text()) or {}
    try:
        new = yaml.safe_load(text)
    except yaml.YAMLError:
        new = None
    if isinstance(new, dict):
        path.write_text(yaml.safe_dump({**old, **new}, sort_keys=False))
    else:
        path.write_text(path.read_text() + "\n" + text)
    return path


def test_every_preset_plans_every_notebook_it_runs():
    study = Study()
    assert {"smoke", "cpu", "paper", "paper-dry"} <= set(study.presets())
    for preset in study.presets():
        for name in study.parameters.notebooks(preset):
            assert study.plan(preset, [name]), (preset, name)
    assert {n for n in NOTEBOOKS if n not in study.parameters.notebooks("cpu")} == {"a1_scale", "a1_choices"}


def test_unknown_preset(root):
    with pytest.raises(StudyError, match=r"unknown preset 'fast'.*expected one of \['cpu', 'paper', 'paper-distance', 'paper-dry', 'smoke', 'smoke-scale'\]"):
        Study(root).plan("fast")


def test_unknown_notebook(root):
    with pytest.raises(StudyError, match="unknown notebook 'a9_magic'"):
        Study(root).plan("smoke", ["a9_magic"])


def test_unknown_key_names_file_and_key(root):
    path = write(root, "smoke", "a3_environments", "tasks: [reach]\nepisods: 10\n")
    with pytest.raises(StudyError) as e:
        Study(root).plan("smoke")
    assert str(path) in str(e.value) and "unknown key 'episods'" in str(e.value)


def test_a_derived_preset_is_its_base_with_its_own_files_laid_over():
    from mbold.study.presets import Presets

    p = Presets(ROOT)
    assert p.base("paper-dry") == "paper" and p.base("paper") is None
    _, dry, dry_tasks, dry_seeds = p.load_params("paper-dry", "a2_mpc")
    _, paper, tasks, seeds = p.load_params("paper", "a2_mpc")
    assert dry["video_model"] == {**paper["video_model"], "iterations": 6, "log_every": 2, "checkpoint_every": 2}
    assert dry["planner"] == paper["planner"]  # Table 3 as it is
    assert dry["evaluation"]["replan_ablation"] is True and dry["evaluation"]["n_gifs"] == 1  # merged key by key
    assert dry["study"]["dataset"] == {"episodes": 40} and dry["study"]["device"] == paper["study"]["device"]
    assert dry_tasks == tasks and dry_seeds == [0] and seeds == [0, 1, 2, 3, 4]
    _, dry_b5, _, _ = p.load_params("paper-dry", "b5_visual_foresight")
    _, paper_b5, _, _ = p.load_params("paper", "b5_visual_foresight")
    assert dry_b5["evaluation"] == {**paper_b5["evaluation"], "eval_pairs": 100, "n_gifs": 1}


def test_a_derived_preset_runs_the_notebooks_its_study_file_names_at_its_own_sizes(root):
    """paper-distance (``base: cpu``, ``notebooks: [a1_distance, a1_scale, a1_choices, tables]``): its
    runs are a1_choices' (on the seed its file names; it reads no run of this preset, so it comes
    first), a1's, a1_scale's and the tables', for its tasks and seeds, at the appendix's data and
    updates with the cpu preset's other settings;
    a notebook it does not name is refused by name, as is a ``notebooks`` key naming none."""
    from mbold.study.presets import Presets

    p = Presets(ROOT)
    runs = p.plan("paper-distance")
    assert [r.stem for r in runs] == ["a1_choices-push-s0", "a1_choices-door-s0"] + [
        f"{nb}-{t}-s{s}" for nb in ("a1_distance", "a1_scale") for t in ("push", "door") for s in (0, 1, 2)] + ["tables"]
    runs = runs[2:]
    cpu = p.load_params("cpu", "a1_distance")[1]["method"]
    assert runs[0].params["method"] == {**cpu, "iterations": 93750, "keep_at": [8000, 25000, 50000]}
    assert runs[0].params["study"]["dataset"] == {"episodes": 10000}
    assert "notebooks" not in runs[0].params["study"]  # the runner's key, no run's parameter
    assert p.notebooks("cpu") == p.notebooks("smoke") and "a2_mpc" in p.notebooks("cpu")
    with pytest.raises(StudyError, match="unknown notebook 'a2_mpc': preset 'paper-distance' runs"):
        p.plan("paper-distance", ["a2_mpc"])
    path = root / "params" / "paper-distance" / "study.yaml"
    path.write_text(path.read_text().replace("notebooks: [a1_distance, a1_scale, a1_choices, tables]",
                                                 "notebooks: [a1_distanse]"))
    with pytest.raises(StudyError, match=r"paper-distance/study.yaml: key 'notebooks' must be a non-empty list"):
        Study(root).plan("paper-distance")


@pytest.mark.parametrize("base, message", [("nosuch", "'nosuch' is not another preset"),
                                           ("paper-dry", "'paper-dry' is not another preset"),
                                           ("smoke", None)])
def test_a_preset_derives_from_one_other_preset_only(root, base, message):
    path = root / "params" / "paper-dry" / "study.yaml"
    path.write_text(path.read_text().replace("base: paper", f"base: {base}"))
    if message is None:  # any other preset will do; the merged files are checked as any
        assert Study(root).plan("paper-dry", ["a2_mpc"])
        return
    with pytest.raises(StudyError) as e:
        Study(root).plan("paper-dry")
    assert str(e.value).startswith(f"{path}: key 'base': ") and message in str(e.value)


@pytest.mark.parametrize("text, message", [
    ("eval_goals: 2\neval_goals: 3\n", "the key 'eval_goals' a second time (first at line"),
    ("fresh: {episodes: 4, episodes: 5}\n", "the key 'episodes' a second time"),
    ("x: &a [1, 2]\ndataset: {episodes: *a}\n", "an alias (*name): params files take no anchors or aliases"),
])
def test_a_key_given_twice_or_an_alias_is_refused_naming_the_file(root, text, message):
    path = root / "params" / "smoke" / "study.yaml"
    path.write_text(path.read_text() + "\n" + text)
    with pytest.raises(StudyError) as e:
        Study(root).plan("smoke")
    assert str(e.value).startswith(f"{path}: not valid YAML: ") and message in str(e.value)


def test_nested_aliases_are_refused_before_they_expand(root):
    path = root / "params" / "smoke" / "b3_gcbc.yaml"
    bomb = "a: &a [x, x, x, x, x, x, x, x, x]\n" + "".join(
        f"{c}: &{c} [{', '.join(['*' + p] * 9)}]\n" for p, c in zip("abcdefgh", "bcdefghi"))
    path.write_text(path.read_text() + "\n" + bomb)
    with pytest.raises(StudyError) as e:
        Study(root).plan("smoke", ["b3_gcbc"])
    assert "an alias" in str(e.value) and len(str(e.value)) < 2000


def test_wrong_type_names_file_and_key(root):
    path = write(root, "smoke", "study", "dataset: {episodes: many}\n")
    with pytest.raises(StudyError) as e:
        Study(root).plan("smoke")
    assert str(e.value) == f"{path}: key 'dataset': CollectConfig.episodes must be an integer, got 'many'"


def test_the_library_accepts_exactly_the_allowed_values():
    from mbold.learning import nets
    from mbold.core import settings
    from mbold.distances.qfunction import QConfig
    from mbold.planning.cem import CEMConfig

    assert set(nets.ENCODERS) == set(settings.ENCODERS)
    for field, allowed in (("cql_gap", settings.CQL_GAPS), ("action_join", settings.ACTION_JOINS),
                           ("encoder", settings.ENCODERS), ("image_range", settings.IMAGE_RANGES)):
        for value in allowed:
            QConfig(**{field: value})
        with pytest.raises(ValueError, match=f"QConfig.{field} must be one of"):
            QConfig(**{field: "bogus"})
    for field, allowed in (("executed", settings.CEM_EXECUTED), ("elite_weights", settings.CEM_ELITE_WEIGHTS)):
        for value in allowed:
            CEMConfig(**{field: value})
        with pytest.raises(ValueError, match=f"CEMConfig.{field} must be one of"):
            CEMConfig(**{field: "bogus"})


@pytest.mark.parametrize("text,key", [("tasks: [reach, fly]\n", "tasks"), ("seeds: [0, one]\n", "seeds"),
                                      ("task: push\n", "task")])
def test_runner_keys_are_checked(root, text, key):
    write(root, "smoke", "a3_environments", text)
    with pytest.raises(StudyError, match=f"key '{key}'"):
        Study(root).plan("smoke")


def test_a_notebook_with_no_parameter_file_in_a_preset_runs_at_its_configs_defaults(root):
    """A notebook needs no file in every preset: where a preset (and its base) has none, its runs
    take the configs' defaults (the appendix's values, the release's where it is silent), so that a
    new baseline's files are its notebook and those of the presets that cut it; a preset without
    its study.yaml is refused by name."""

    (root / "params" / "paper" / "b3_gcbc.yaml").unlink()
    runs = Study(root).plan("paper", ["b3_gcbc"])
    assert runs and all(r.params[g] == {} for r in runs for g in NOTEBOOK["b3_gcbc"].configs())
    assert {r.seed for r in runs} == set(Study(root).parameters.study("paper")[3])  # the study's seeds
    (root / "params" / "cpu" / "study.yaml").unlink()
    with pytest.raises(StudyError, match="preset 'cpu' has no file study.yaml"):
        Study(root).plan("cpu")


def test_a_notebook_that_reads_a_base_presets_records_runs_only_in_a_derived_preset(root):
    """a1_scale reads the base preset's a1 and a2 records: a preset with no base that names it is
    refused by name; in paper-distance its run reads cpu's runs of its task and seed."""
    study = Study(root)
    [run] = study.plan("paper-distance", ["a1_scale"], tasks=["door"], seeds=[2])
    assert [(u.preset, u.stem) for u in study.parameters.base_upstream(run)] == [
        ("cpu", "a1_distance-door-s2"), ("cpu", "a2_mpc-door-s2")]
    assert [u.stem for u in study.upstream(run, study.plan("paper-distance"))] == ["a1_distance-door-s2"]
    # it reads the kept models alone: a machine without the 10,000 episodes collects none for it
    from mbold.study import budget

    assert budget.missing_datasets([run]) == {} and budget.fresh_collections(study, [run], 1) == []
    assert budget.missing_datasets(study.plan("paper-distance", ["a1_distance"], tasks=["door"], seeds=[2]))
    path = root / "params" / "smoke" / "study.yaml"
    path.write_text(path.read_text() + "notebooks: [a3_environments, a1_distance, a1_scale]\n")
    with pytest.raises(StudyError, match=r"smoke/study.yaml: notebook 'a1_scale' reads the records of the preset "
                                         r"this one derives from \(\['a1_distance', 'a2_mpc'\]\), and preset "
                                         r"'smoke' derives from none"):
        Study(root).plan("smoke")


def test_cli_reports_errors_without_traceback(capsys):
    assert main(["run", "--preset", "nope"]) == 2
    assert "unknown preset 'nope'" in capsys.readouterr().err


def test_selection_by_task_and_seed(root):
    write(root, "smoke", "a3_environments", "tasks: [reach, push]\nseeds: [0, 1]\n")
    runs = Study(root).plan("smoke", ["a3_environments"], tasks=["push"], seeds=[1])
    assert [(r.task, r.seed) for r in runs] == [("push", 1)]
    with pytest.raises(StudyError, match="unknown task 'fly'"):
        Study(root).plan("smoke", tasks=["fly"])


def test_a_selection_that_matches_no_run_is_an_error(root):
    with pytest.raises(StudyError, match=r"no run of .* seeds \[7\].* seeds \[0, 1\]"):
        Study(root).plan("smoke", seeds=[7])
    with pytest.raises(StudyError, match="tasks \\['reach'\\]"):
        Study(root).plan("smoke", ["a1_ablations"], tasks=["reach"])  # the ablations run on door only


@pytest.mark.parametrize("name,text,message", [
    ("a1_distance", "method: {iterations: 0}\n", "key 'method': QConfig.iterations must be at least 1, got 0"),
    ("study", "dataset: {episodes: -3}\n", "key 'dataset': CollectConfig.episodes must be at least 1, got -3"),
    ("a2_mpc", "evaluation: {ladder_goals: -1}\n", "key 'evaluation': PlanningEvaluation.ladder_goals must be at least 0"),
    ("a1_distance", "method: {gamma: 1.5}\n", "QConfig.gamma must be in (0, 1], got 1.5"),
    ("study", "eval_goals: many\n", "key 'eval_goals' must be a positive integer or null"),
    ("c3_q_policy", "method: {iterations: 2.5}\n", "QShootingConfig.iterations must be an integer, got 2.5"),
    ("a1_distance", "method: {cql_gap: bogus}\n", "QConfig.cql_gap must be one of ['release', 'density'], got 'bogus'"),
    ("a2_mpc", "planner: {executed: all}\n", "CEMConfig.executed must be one of ['best', 'mean'], got 'all'"),
    ("a2_mpc", "planner: {samples: 5, elites: 10}\n", "CEMConfig.elites (10) exceeds samples (5)"),
    ("a2_mpc", "planner: {sampels: 5}\n", "CEMConfig has no setting 'sampels'; its settings are ['samples'"),
    ("a2_mpc", "planner: 200\n", "key 'planner' must be a mapping of settings, got 200"),
    ("study", "device: gpu\n", "key 'device' must be 'auto', 'cpu', 'cuda' or 'cuda:N', got 'gpu'"),
    ("a1_distance", "method: {cql_tau: {reach: 3.0, fly: 1.0}}\n", "QConfig.cql_tau holds a value per task: 'fly' is not"),
    ("a1_distance", "method: {cql_tau: {push: 3.0}}\n", "QConfig.cql_tau holds a value per task, but none for 'reach'"),
    ("a1_distance", "method: {negative_goals: {reach: maybe, push: true, door: true}}\n",
     "QConfig.negative_goals must be true or false or None, got 'maybe'"),
    ("b3_gcbc", "evaluation: {ladder_goals: 3}\n", "notebook 'b3_gcbc' reads ['eval_pairs', 'n_gifs'] of it, not 'ladder_goals'"),
    ("a2_mpc", "episodes: 30\n", "unknown key 'episodes'; notebook 'a2_mpc' takes ['video_model', 'planner', 'evaluation']"),
    ("a2_mpc", "dataset: {episodes: 30}\n", "key 'dataset' is shared by the preset's notebooks: set it in study.yaml"),
    ("study", "goals: {task: push}\n", "key 'goals': 'task' is each run's own, not a setting"),
    ("c1_vae_distance", "eval_goals: 0\n", "key 'eval_goals' must be a positive integer or null"),
    ("b3_gcbc", "eval_goals: 20\n", "key 'eval_goals' is shared by the preset's notebooks: set it in study.yaml"),
    ("a2_mpc", "evaluation: {diagnostic_seeds: 0}\n", "Evaluation.diagnostic_seeds must be a list or None, got 0"),
    ("a2_mpc", "evaluation: {diagnostic_seeds: [a]}\n", "Evaluation.diagnostic_seeds must be a list of integer seeds"),
    ("a2_mpc", "evaluation: {replan_goals: 0}\n", "Evaluation.replan_goals must be at least 1, got 0"),
])
def test_settings_are_checked_up_front_by_their_configs(root, name, text, message):
    """Before any kernel starts, each setting is built into its config dataclass, which
    checks its type, range and allowed values; the error names the file and the key."""
    path = write(root, "smoke", name, text)
    with pytest.raises(StudyError) as e:
        Study(root).plan("smoke", ["a3_environments"])  # every file is checked, whatever the selection
    assert str(e.value).startswith(f"{path}: ") and message in str(e.value), str(e.value)


def test_a_value_per_task_is_the_run_tasks_own():
    from mbold.core import settings
    from mbold.distances.qfunction import QConfig

    values = {"cql_tau": {"reach": 3.0, "push": 3.0, "door": 10.0}, "iterations": 5}
    assert settings.build(QConfig, values, "door").cql_tau == 10.0
    assert settings.build(QConfig, values, "push").tau("push") == 3.0


def test_a_notebook_run_by_hand_takes_its_preset_and_the_overrides_given():
    """None is the preset's mapping; a given mapping overrides the preset's keys it names."""
    from mbold.study.session import Session

    nb = Session("a2_mpc", "push", 0, "cpu", planner={"samples": 50}, study={"dataset": {"seed": 1}})
    assert nb.config("planner").samples == 50 and nb.config("planner").elites == 10  # Table 3 otherwise
    assert nb.config("video_model").iterations == 4500  # the cpu preset's
    assert (nb.config("dataset").episodes, nb.config("dataset").seed, nb.eval_goals) == (3000, 1, None)
    assert Session("c1_vae_distance", "push", 0, "cpu").eval_goals == 20  # an ablation's own file plans on fewer
    ev = nb.evaluation
    assert (ev.ladder_goals, ev.replan_goals, ev.diagnoses(0), ev.diagnoses(1)) == (100, 20, True, False)
    with pytest.raises(ValueError, match="CEMConfig.horizon must be at least 1, got 0"):
        Session("a2_mpc", "push", 0, "cpu", planner={"horizon": 0})
    with pytest.raises(ValueError, match="notebook 'a2_mpc' has no settings 'vae'"):
        Session("a2_mpc", "push", 0, "cpu", vae={})


def test_each_notebook_declares_the_settings_the_runner_gives_it():
    """The parameters cell names every mapping of the notebook's declaration, and no
    parameter besides them and the runner's."""
    from mbold.study.presets import INJECTED, NOTEBOOK

    for name, nb in NOTEBOOK.items():
        runner = set(INJECTED[2:] if nb.study_wide else INJECTED)
        assert set(Study().notebook_defaults(name)) == set(nb.groups()) | runner, name


def test_the_configs_tasks_are_the_simulators():
    from mbold import envs
    from mbold.core import settings

    assert settings.TASKS == tuple(envs.TASKS)


def fake_records(study, runs, changed=()):
    """Records as the runner writes them, for ``runs`` in order; a stem in ``changed``
    gets a fingerprint its dependants did not see."""
    fps = {}
    for run in runs:
        nb, rec = study.paths(run)
        nb.parent.mkdir(parents=True, exist_ok=True)
        rec.parent.mkdir(parents=True, exist_ok=True)
        nb.write_text("{}")
        ups = {u.stem: fps[u.stem] for u in study.upstream(run, runs)}
        fps[run.stem] = run.fingerprint()
        runner_writes(rec, **run_record(run, ups, wall_seconds=1.0))
    for stem in changed:
        run = next(r for r in runs if r.stem == stem)
        path = study.paths(run)[1]
        runner_writes(path, upstream={"x": "rerun"})


def test_a_changed_earlier_notebook_makes_every_later_one_stale(root):
    study = Study(root, results=root / "results")
    runs = study.plan("smoke")
    fake_records(study, runs)
    assert not any(study.status(runs).values())  # all up to date, tables included
    assert study.run("smoke", progress=False) == []
    write(root, "smoke", "a1_distance", "method: {lr: 0.001}\n")
    runs = study.plan("smoke")
    why = study.status(runs)
    assert why["a1_distance-reach-s0"] == "parameters or notebook changed"
    assert why["a3_environments-reach-s0"] == ""
    assert "depends on a1_distance-reach-s0" in why["a2_mpc-reach-s0"]
    assert why["c3_q_policy-reach-s0"] and why["tables"]
    assert not why["a3_environments-push-s0"]  # only what comes after a1


def test_a_library_change_makes_the_runs_that_use_it_stale_naming_the_module(root, monkeypatch, tmp_path):
    """Doubling the success threshold in mbold/envs/sawyer.py stales every run (all
    of them simulate), naming the module; a changed docstring or comment stales nothing."""
    study = Study(root, results=root / "results")
    fake_records(study, study.plan("smoke"))
    sawyer = code.origin("mbold.envs.sawyer")
    copy = tmp_path / "sawyer.py"
    original = code.origin

    def library(text):
        copy.write_text(text)
        monkeypatch.setattr(code, "origin", lambda name: copy if name == "mbold.envs.sawyer" else original(name))
        return study.status(study.plan("smoke"))

    text = sawyer.read_text()
    assert '"""' in text and "return np.asarray(distance) <= SPECS[task].threshold" in text
    why = library(text.replace('"""', '"""Edited. ', 1) + "\n# a comment\n")
    assert not any(why.values())
    why = library(text.replace("<= SPECS[task].threshold", "<= 2 * SPECS[task].threshold"))
    assert why["a3_environments-reach-s0"] == "code changed: mbold.envs.sawyer"
    assert why["a1_distance-reach-s0"] == "code changed: mbold.envs.sawyer"
    assert why["tables"] == "code changed: mbold.envs.sawyer"


def test_a_change_to_the_statistics_makes_only_the_tables_stale(root, monkeypatch, tmp_path):
    """The verdict rule's level changed in mbold/analysis/stats.py, which every planning
    notebook imports: the runs keep their records (their per-goal outcomes are what the
    rule judges), the tables, which judge them, are to do."""
    study = Study(root, results=root / "results")
    fake_records(study, study.plan("smoke"))
    stats_py, copy, original = code.origin("mbold.analysis.stats"), tmp_path / "stats.py", code.origin
    text = stats_py.read_text()
    assert "CONFIDENCE = 0.95" in text
    copy.write_text(text.replace("CONFIDENCE = 0.95", "CONFIDENCE = 0.9"))
    monkeypatch.setattr(code, "origin", lambda name: copy if name == "mbold.analysis.stats" else original(name))
    why = study.status(study.plan("smoke"))
    assert why.pop("tables") == "code changed: mbold.analysis.stats"
    assert not any(why.values()), {k: v for k, v in why.items() if v}
    assert "mbold.analysis.stats" in study.records.record(study.plan("smoke", ["tables"])[0])["code"]
    assert not any(m.startswith("mbold.analysis") for m in study.plan("smoke", ["a2_mpc"])[0].code())


def test_a_record_edited_by_hand_or_without_a_seal_is_not_up_to_date(root, capsys):
    study = Study(root, results=root / "results")
    runs = study.plan("smoke", tasks=["reach"])
    fake_records(study, runs)
    a2 = study.paths(next(r for r in runs if r.notebook == "a2_mpc"))[1]
    rec = json.loads(a2.read_text())
    a2.write_text(json.dumps({**rec, "success_rate": 0.95}))
    why = study.status(study.plan("smoke", tasks=["reach"]))
    assert why["a2_mpc-reach-s0"] == "the record was changed after its run wrote it"
    assert why["b5_visual_foresight-reach-s0"] == "depends on a2_mpc-reach-s0, not up to date"
    rec.pop("seal")
    a2.write_text(json.dumps(rec))
    assert main(["plan", "--preset", "smoke", "--results", str(root / "results")]) == 0
    assert "todo  a2_mpc-reach-s0  (the record has no seal" in capsys.readouterr().out


def test_a_notebooks_modules_are_what_it_imports_and_what_they_import():
    source = (ROOT / "notebooks" / "a1_distance.py").read_text()
    found = provenance.modules(source)
    assert {"mbold", "mbold.distances.qfunction", "mbold.learning.nets", "mbold.learning.train", "mbold.envs",
            "mbold.envs.sawyer", "mbold.envs.render", "mbold.data.goals", "mbold.data.dataset",
            "mbold.core.cache"} <= set(found)
    assert "mbold.policies.dreamer" not in found and "mbold.study.runner" not in found
    assert "mbold.report.tables" not in found  # a change to the tables' layout leaves a1's records up to date
    assert {"mbold.report.tables", "mbold.study.manifest"} <= set(provenance.modules(
        (ROOT / "notebooks" / "tables.py").read_text()))


def test_each_notebook_declares_the_records_it_reads():
    """READS is what the notebooks' sources read (every one reads a3's dataset), and a
    notebook only reads ones that come before it."""
    assert set(READS) == set(NOTEBOOKS) - set(STUDY_WIDE)
    for name, reads in READS.items():
        text = (Study().root / "notebooks" / f"{name}.py").read_text()
        calls = re.findall(r'nb\.read\("(\w+)"([^)]*)\)', text)
        found = {n for n, rest in calls if "base=True" not in rest}
        assert set(NOTEBOOK[name].base_reads) == {n for n, rest in calls if "base=True" in rest}, name
        if "nb.beside_references(" in text:  # the a3 references and MBOLD's a2 run
            found |= {"a3_environments", "a2_mpc"}
        if re.search(r"nb\.(plan|beside_mbold)\(|nb\.mbold\b", text):  # MBOLD's video model and planner
            found.add("a2_mpc")
        if "nb.diagnostics(" in text:  # beside the Q-distance's diagnostics
            found.add("a1_distance")
        every = set() if NOTEBOOK[name].base_reads else {"a3_environments"}  # the dataset: its own, or its base's
        assert set(reads) == (found | every) - {name}, name
        assert all(NOTEBOOKS.index(r) < NOTEBOOKS.index(name) for r in reads), name


def test_a_run_waits_only_for_what_it_reads(root):
    study = Study(root)
    runs = study.plan("smoke", tasks=["reach"])
    rig = next(r for r in runs if r.notebook == "b1_rig")
    assert {u.notebook for u in study.upstream(rig, runs)} == {"a3_environments", "a2_mpc"}
    sorb = next(r for r in runs if r.notebook == "b4_sorb")
    assert {u.notebook for u in study.upstream(sorb, runs)} == {"a3_environments", "a1_distance", "a2_mpc", "b3_gcbc"}


def test_the_seeds_of_a2_wait_for_the_run_that_trains_their_shared_video_model(root):
    write(root, "smoke", "study", "tasks: [push]\nseeds: [0, 1, 2]\ndataset: {episodes: 40}\ngoals: {n_goals: 4}\n")
    study = Study(root)
    runs = study.plan("smoke", ["a3_environments", "a1_distance", "a2_mpc"])
    a2 = {r.seed: r for r in runs if r.notebook == "a2_mpc"}
    ups = {seed: sorted(u.stem for u in study.upstream(r, runs)) for seed, r in a2.items()}
    assert ups[0] == sorted(f"{n}-push-s0" for n in ("a3_environments", "a1_distance"))
    assert ups[2] == sorted(["a3_environments-push-s0", "a1_distance-push-s2", "a2_mpc-push-s0"])  # a3: one seed


def test_a_dependency_rerun_since_makes_a_run_stale(root):
    study = Study(root, results=root / "results")
    runs = study.plan("smoke", tasks=["door"])
    fake_records(study, runs)
    rec = study.paths(runs[0])[1]  # a3 door reran with another result: a new fingerprint on file
    runner_writes(rec, fingerprint=runs[0].fingerprint())
    b = study.paths(runs[1])[1]
    runner_writes(b, upstream={runs[0].stem: "an older run"})
    why = study.status(study.plan("smoke"))
    assert why["a1_distance-door-s0"] == "a3_environments-door-s0 changed since it ran"


def test_an_upstream_run_again_after_a_run_began_makes_it_stale(root):
    """a1 changed, so a2 ran again with the same fingerprint of its own but another
    distance: Visual Foresight's record, which shows a2's MBOLD results beside its
    own, read the earlier a2 and is stale; one that began after a2 finished is not."""
    study = Study(root, results=root / "results")
    runs = study.plan("smoke", tasks=["door"])
    fake_records(study, runs)
    a2, b5 = (next(r for r in runs if r.notebook == n) for n in ("a2_mpc", "b5_visual_foresight"))

    def stamp(run, **times):
        path = study.paths(run)[1]
        runner_writes(path, **times)

    stamp(a2, started="2026-12-15T02:42:00", finished="2026-12-15T02:56:45")
    stamp(b5, started="2026-12-14T23:18:31", finished="2026-12-14T23:24:21")
    assert study.status(study.plan("smoke"))[b5.stem] == f"{a2.stem} ran again since it ran"
    stamp(b5, started="2026-12-15T02:56:45", finished="2026-12-15T03:01:00")
    assert study.status(study.plan("smoke"))[b5.stem] == ""


def test_cli_plan_says_why(root, capsys, monkeypatch):
    out = root / "results"
    monkeypatch.setenv("MBOLD_CACHE", str(root / "empty-cache"))
    assert main(["plan", "--preset", "smoke", "--results", str(out)]) == 0
    said = capsys.readouterr().out
    assert "todo  a3_environments-reach-s0  (no record)" in said
    # the datasets a machine with this (empty) cache, and any fresh one, collects first, each once
    assert "lacks 3 dataset(s):\n  a3_environments-reach-s0 collects the reach dataset first: " in said
    assert said.count("a machine with an empty cache would collect") == 1
    assert len(re.findall(r"^  a3_environments-(reach|push|door)-s0: the \w+ dataset, \d+ episodes, ", said, re.M)) == 3
    # what a stopped run kept to resume from
    kept = out / "smoke" / "progress" / "a2_mpc-push-s1"
    kept.mkdir(parents=True)
    (kept / "key.json").write_text(json.dumps({"fingerprint": "f"}))
    rows = [{"row": {"goal": i, "machine": cpu}} for i, cpu in enumerate(["CPU A (cpu, AVX2, float32)"] * 2
                                                                        + ["CPU B (cpu, AVX512, bfloat16)"])]
    (kept / "mbold-execute6.3f2a.json").write_text(json.dumps({"what": {}, "entries": rows}))
    (kept / "ceiling.3f2a.json").write_text(json.dumps({"what": {}, "entries": []}))
    assert main(["plan", "--preset", "smoke", "--results", str(out)]) == 0
    assert ("todo  a2_mpc-push-s1  (no record; mbold-execute6 3 goals played on CPU A (cpu, AVX2, float32); "
            "CPU B (cpu, AVX512, bfloat16))") in capsys.readouterr().out


def test_a_failed_rerun_keeps_the_previous_record(root):
    study = Study(root, results=root / "results")
    run = study.plan("smoke", ["a3_environments"], tasks=["reach"])[0]
    fake_records(study, [run])
    before = study.paths(run)[1].read_text()
    (root / "notebooks" / "a3_environments.py").write_text(
        run.source.read_text().replace("# %%\n", "# %%\nraise RuntimeError('broken on purpose')\n", 1))
    with pytest.raises(Exception, match="broken on purpose"):
        study.run("smoke", ["a3_environments"], tasks=["reach"], progress=False)
    assert study.paths(run)[1].read_text() == before
    assert study.paths(run)[0].with_suffix(".failed.ipynb").exists()


def test_a_second_runner_waits_for_the_lock(root, capsys):
    import subprocess
    import sys
    import time

    lock = root / "results" / "smoke" / ".runner.lock"
    lock.parent.mkdir(parents=True)
    holder = subprocess.Popen([sys.executable, "-c", "import sys, time; from filelock import FileLock; "
                               "l = FileLock(sys.argv[1]); l.acquire(); print('held', flush=True); time.sleep(1.5)",
                               str(lock)], stdout=subprocess.PIPE, text=True)
    assert holder.stdout.readline().strip() == "held"
    t = time.time()
    with Study(root, results=root / "results").locks("smoke"):
        waited = time.time() - t
    holder.wait()
    said = capsys.readouterr().out
    assert waited > 0.5 and f"another runner holds {lock}; waiting" in said


def test_changed_parameters_change_the_fingerprint(root):
    before = Study(root).plan("smoke", tasks=["reach"])[0].fingerprint()
    write(root, "smoke", "a3_environments", "tasks: [reach]\nevaluation: {n_gifs: 0}\n")
    after = Study(root).plan("smoke", tasks=["reach"])[0].fingerprint()
    assert before != after


def test_a_run_of_unknown_time_counts_as_its_notebooks_mean_else_every_runs(root):
    runs = Study(root).plan("smoke", ["a3_environments", "a1_distance"], tasks=["reach", "push"], seeds=[0])
    expected = {runs[0].stem: 100.0, runs[1].stem: None, runs[2].stem: 40.0}  # a3 reach, a3 push, a1 reach
    # a3 push: its notebook's mean; a1 push: its notebook's (a1 reach's)
    assert fill(expected, runs) == {runs[0].stem: 100.0, runs[1].stem: 100.0, runs[2].stem: 40.0,
                                    runs[3].stem: 40.0}
    assert fill({runs[0].stem: 30.0, runs[1].stem: 10.0}, runs)[runs[3].stem] == 20.0  # every known run's mean
    assert set(fill({}, runs).values()) == {1.0}  # nothing known: each run counts the same


def test_the_time_left_counts_each_run_at_its_wall_time_once_it_ended(root):
    from mbold.study.scheduler import time_left

    runs = Study(root).plan("smoke", ["a3_environments", "a1_distance"], tasks=["reach", "push"], seeds=[0])
    took = dict.fromkeys((r.stem for r in runs), None)  # a new results folder: nothing known
    assert time_left(runs, set(), took, 2) == \
        "about 0 min left (4 of the 4 runs to go are of notebooks not timed yet, counted at the mean run)"
    took[runs[0].stem] = 600.0  # a3 reach ended after 10 min: a3 push counts the same, a1's runs too
    assert time_left(runs, {runs[0].stem}, took, 2) == \
        "about 15 min left (2 of the 3 runs to go are of notebooks not timed yet, counted at the mean run)"
    took[runs[2].stem] = 120.0  # a1 reach ended after 2 min: a1 push is counted at a1's mean
    assert time_left(runs, {runs[0].stem, runs[2].stem}, took, 2) == "about 6 min left"
    # a run in flight counts what it has left, none below zero: a3 push began 4 min ago (6 left),
    # a1 push 3 min ago (past its 2), over two workers
    started = {runs[1].stem: 1000.0 - 240, runs[3].stem: 1000.0 - 180}
    assert time_left(runs, {runs[0].stem, runs[2].stem}, took, 2, started, now=1000.0) == "about 3 min left"
    started = {runs[1].stem: 1000.0 - 60, runs[3].stem: 1000.0 - 60}  # (9 + 1) minutes over two workers
    assert time_left(runs, {runs[0].stem, runs[2].stem}, took, 2, started, now=1000.0) == "about 5 min left"


def test_a_runs_time_is_its_earlier_records_scaled_to_its_preset_falling_back_to_the_checkouts_record(root, tmp_path):
    """In a new results folder the checkout's own (committed) records still say which
    runs are long; the results folder's record comes first; a record of another preset
    is scaled to the run's sizes by the one cost model (``budget.Scale``)."""
    from mbold.study import budget

    def expected(study, run):
        return budget.expected_seconds(study, run, {}, set())

    run = Study(root).plan("smoke", ["a1_distance"], tasks=["reach"])[0]
    committed = root / "results" / "smoke" / "records" / f"{run.stem}.json"
    committed.parent.mkdir(parents=True)
    committed.write_text(json.dumps({"notebook": "a1_distance", "wall_seconds": 300.0}))  # too old to scale
    elsewhere = Study(root, results=tmp_path / "mine")
    assert expected(elsewhere, run) == 300.0
    own = tmp_path / "mine" / "smoke" / "records" / f"{run.stem}.json"
    own.parent.mkdir(parents=True)
    own.write_text(json.dumps({"notebook": "a1_distance", "wall_seconds": 120.0}))
    assert expected(elsewhere, run) == 120.0
    committed.unlink()
    own.unlink()
    assert expected(Study(root), run) is None and expected(elsewhere, run) is None
    # a record of this preset from before its settings grew: its training at today's updates, the rest as it was
    study = Study(root)
    [cpu_a1] = study.plan("cpu", ["a1_distance"], tasks=["reach"], seeds=[0])
    learner = {"learner": "Q", "config": "QConfig", "count": "iterations", "updates": 6, "seconds": 0.06,
               "seconds_per_update": 0.01, "parameters": 1, "trained_here": True}
    cpu_record = root / "results" / "cpu" / "records" / f"{cpu_a1.stem}.json"
    cpu_record.parent.mkdir(parents=True)
    cpu_record.write_text(json.dumps({"notebook": "a1_distance", "task": "reach", "preset": "cpu", "wall_seconds": 10.06,
                                      "resources": {"learners": [learner]}}))
    iterations = budget.Scale(root, "cpu").config("a1_distance", "QConfig", "reach").iterations
    assert iterations > 6 and expected(study, cpu_a1) == pytest.approx(0.01 * iterations + 10.0)
    # C.3 trains the a1 run's Q-learning with its own changes: a preset that cuts a1's updates cuts C.3's
    dry = budget.Scale(root, "paper-dry")
    assert dry.config("c3_q_policy", "QShootingConfig", "push").iterations == dry.config(
        "a1_distance", "QConfig", "push").iterations < budget.Scale(root, "paper").config(
        "c3_q_policy", "QShootingConfig", "push").iterations
    # a planner on 20 test goals, when the preset now plans on all 100: its time on them five times
    [cpu_b5] = study.plan("cpu", ["b5_visual_foresight"], tasks=["reach"], seeds=[1])
    b5 = root / "results" / "cpu" / "records" / "b5_visual_foresight-reach-s0.json"  # seed 0's, for seed 1
    b5.write_text(json.dumps({"notebook": "b5_visual_foresight", "task": "reach", "preset": "cpu", "n_goals": 20,
                              "wall_seconds": 100.0, "seconds": 60.0, "seconds_per_plan": 1.0,
                              "resources": {"learners": []}}))
    assert budget.Scale.goals(study.parameters.study("cpu")[1], True) == 100
    assert expected(study, cpu_b5) == pytest.approx(40.0 + 60.0 * 100 / 20)
    # another preset's record is not this run's estimate: its remainder does not scale
    b5.write_text(json.dumps({"notebook": "b5_visual_foresight", "task": "reach", "preset": "smoke", "n_goals": 4,
                              "wall_seconds": 100.0, "seconds": 60.0, "seconds_per_plan": 1.0,
                              "resources": {"learners": []}}))
    assert expected(study, cpu_b5) is None


def test_a_run_finished_over_several_invocations_is_estimated_at_its_whole_time(root):
    """A record whose run its bound stopped twice before the invocation that finished it keeps
    that last part as its wall time: the estimate of the next seed adds the stopped parts since
    the run's previous finish (the runner's log), not those before it nor another run's."""
    from mbold.study import budget

    study = Study(root)
    runs = {r.seed: r for r in study.plan("cpu", ["b5_visual_foresight"], tasks=["reach"])}
    folder = root / "results" / "cpu"
    (folder / "records").mkdir(parents=True)
    (folder / "records" / "b5_visual_foresight-reach-s0.json").write_text(json.dumps(
        {"notebook": "b5_visual_foresight", "task": "reach", "seed": 0, "preset": "cpu", "wall_seconds": 50.0}))
    stem, other = "b5_visual_foresight-reach-s0", "b5_visual_foresight-reach-s1"
    log = [{"runs": {stem: 1000.0}}, {"runs": {}, "stopped": {stem: 300.0, other: 7.0}}, {"runs": {}},
           {"runs": {}, "stopped": {stem: 200.0}}, {"runs": {stem: 50.0}}]
    (folder / "runner.json").write_text(json.dumps({"invocations": [{"seconds": 1.0, **i} for i in log]}))
    assert budget.earlier_parts([root / "nowhere", folder], stem) == 500.0
    assert budget.earlier_parts([folder], other) == 0.0  # stopped, never finished
    assert budget.expected_seconds(study, runs[1], {}, set()) == pytest.approx(550.0)


def test_a_run_stopped_in_its_training_is_estimated_and_planned_from_its_checkpoints_updates(root, capsys):
    """A run whose bound stopped its learner at update 6,000 (its stopped notebook says so,
    its checkpoint in the results) costs the updates left at the rate its seed 0's record
    measured, and ``plan`` says what it resumes from; stopped between goals, it keeps its
    whole training."""
    from mbold.study import budget
    from mbold.study.records import progress_dir

    study = Study(root)
    [run] = study.plan("cpu", ["a1_distance"], tasks=["reach"], seeds=[1])
    learner = {"learner": "Q-distance reach s0", "config": "QConfig", "count": "iterations", "updates": 6,
               "seconds": 0.06, "seconds_per_update": 0.01, "parameters": 1, "trained_here": True}
    record = root / "results" / "cpu" / "records" / "a1_distance-reach-s0.json"  # another seed's, as a fresh run's
    record.parent.mkdir(parents=True)
    record.write_text(json.dumps({"notebook": "a1_distance", "task": "reach", "preset": "cpu", "wall_seconds": 10.06,
                                  "resources": {"learners": [learner]}}))
    iterations = budget.Scale(root, "cpu").config("a1_distance", "QConfig", "reach").iterations
    whole = budget.estimate(study, [run], 1).expected[run.stem]
    assert whole == pytest.approx(0.01 * iterations + 10.0)
    stopped = progress_dir(root / "results" / "cpu", run.stem) / "stopped.ipynb"
    stopped.parent.mkdir(parents=True)

    def stop_at(evalue):
        error = {"output_type": "error", "ename": "OutOfTime", "evalue": evalue, "traceback": []}
        stopped.write_text(json.dumps({"cells": [{"cell_type": "code", "outputs": [{"output_type": "stream"}]},
                                                 {"cell_type": "code", "outputs": [error]}]}))
        return budget.estimate(study, [run], 1)

    est = stop_at("Q-distance reach s1: updates 6001 to 6050 would take about 3 s and 1 s are left before the run's "
                  "deadline; stopped, what was finished is kept")
    assert est.expected[run.stem] == pytest.approx(0.01 * (iterations - 6000) + 10.0)
    assert est.resumes == {run.stem: ("Q-distance reach s1", 6000, iterations)}
    assert stop_at("Q-distance reach s1: update 6001 would take about 0 s and 0 s are left before the run's "
                   "deadline").resumes[run.stem][1] == 6000  # the deadline had passed as the training resumed
    runner.plan(study, "cpu")
    [line] = [s for s in capsys.readouterr().out.splitlines() if run.stem in s]
    assert f"Q-distance reach s1 resumes from its checkpoint in the results, 6,000 of {iterations:,} updates" in line
    est = stop_at("goal 2 of cem on reach would take about 9 s and 1 s are left before the run's deadline")
    assert est.expected[run.stem] == pytest.approx(whole) and not est.resumes


def test_the_plan_says_what_requalifying_takes_on_each_path_and_which_datasets_a_fresh_machine_collects(
        tmp_path, monkeypatch):
    """The committed cpu records as though each changed in code alone: the outlook counts every
    run once, on the compute paths it replays on, at its record's last requalification's seconds
    (a record never requalified is said to be), names the path this machine computes and, on a
    CPU with native bfloat16, the float32/AVX2 path it computes with MBOLD_FLOAT32_AVX2=1; on an
    empty cache each task's dataset is named once, at the first replay that reads it, and a
    dataset the cache holds is not."""
    from mbold.data import dataset
    from mbold.study import budget, requalify

    monkeypatch.setenv("MBOLD_CACHE", str(tmp_path / "cache"))
    study = Study(ROOT)
    every = study.plan("cpu")
    runs = [r for r in every if r.task is not None]
    bf16 = {"cpu": "AMD EPYC", "device": "cpu", "aten_capability": "AVX512", "auto_precision": "bfloat16",
            "torch_threads": 2, "native_bfloat16": True}
    monkeypatch.setattr(requalify, "machine", lambda: bf16)
    lines = requalify.outlook(study, runs, every)
    end = next(i for i, s in enumerate(lines) if s.startswith("the replays read"))
    rows = [re.fullmatch(r"  on (.+): (\d+) runs, (\d+) min( \(\d+ not replayed before\))?", s) for s in lines[1:end]]
    assert all(rows) and sum(int(m[2]) for m in rows) == len(runs), lines
    replays = [(study.records.record(r)["requalified"][-1]["seconds"]) for r in runs]
    assert abs(sum(int(m[3]) for m in rows) - sum(replays) / 60) <= 0.5 * len(rows), lines
    assert any(m[1] == "cpu, AVX512, bfloat16, 1 thread (this machine's)" for m in rows), lines
    assert any(m[1] == "cpu, AVX2, float32, 1 thread (this machine's with MBOLD_FLOAT32_AVX2=1)" for m in rows), lines
    firsts = {}
    for r in runs:
        if budget.read_data(r) is not None:
            firsts.setdefault(r.task, r.stem)
    assert [s.split(":")[0].strip() for s in lines[-3:]] == list(firsts.values()), lines
    assert lines[end] == lines[-4] and lines[end].startswith("the replays read 3 dataset(s) this machine's cache")
    folder = dataset.dataset_folder(budget.read_data(runs[0]))  # reaching's collected here
    folder.mkdir(parents=True)
    (folder / "meta.json").write_text("{}")
    monkeypatch.setattr(requalify, "machine", lambda: {**bf16, "aten_capability": "AVX2", "auto_precision": "float32",
                                                       "native_bfloat16": False})
    no_reach = requalify.outlook(study, runs, every)
    assert "cpu, AVX2, float32, 1 thread (this machine's)" in "\n".join(no_reach)
    assert [s.split(":")[0].strip() for s in no_reach[-2:]] == [s.split(":")[0].strip() for s in lines[-2:]]
    assert no_reach[-3].startswith("the replays read 2 dataset(s)")
    first = runs[0]
    monkeypatch.setattr(study.records, "record", lambda run, _r=study.records.record: {
        k: v for k, v in _r(run).items() if k != "requalified" or run.stem != first.stem})
    assert "(1 not replayed before)" in "\n".join(requalify.outlook(study, runs, every))


def test_a_model_kept_along_a_replayed_training_is_checked_by_its_first_rows(tmp_path):
    """A model kept at an earlier update of a learner the replay trained again (its sidecar
    names the same learner) is compared by its kept log's first rows with the rows played
    again: equal, its item has no difference; a changed loss is named with its update; a
    model of another learner, or one the replay read itself, is left to its own replay."""
    from mbold.study import requalify

    def sidecar(name, learner, bellman):
        path = tmp_path / "models" / f"{name}.json"
        path.parent.mkdir(exist_ok=True)
        path.write_text(json.dumps({"learner": learner, "log": {
            "columns": ["update", "seconds", "critic/bellman"], "values": [[50, 100, 150], [1.0, 2.0, 3.0], bellman]}}))
        return f"models/{name}.safetensors"

    played = [{"update": 50, "critic/bellman": 0.5}, {"update": 100, "critic/bellman": 0.25}]
    entries = [{"learner": "Q-distance push s0", "sha256": "final", "today": "models/q-final.safetensors",
                "played": played, "kept": played}]
    mine = {"final": sidecar("q-final", "Q-distance push s0", [0.5, 0.25, 0.2]),
            "at8k": sidecar("q-at8k", "Q-distance push s0", [0.5, 0.25, 0.1]),
            "other": sidecar("q-other", "Q-distance push s1", [9.0, 9.0, 9.0])}
    rec = {"models": [{"sha256": k, "path": v} for k, v in mine.items()]}
    assert requalify.along_training(tmp_path, mine, entries, rec) == [("learner models/q-at8k.safetensors", "")]
    # a loss kept to 16 digits, played again as the replay writes its rows (pandas' JSON, 10 decimals)
    entries[0]["played"] = [{"update": 50, "critic/bellman": 5.7853e-05}, {"update": 100, "critic/bellman": 0.25}]
    mine["at8k"] = sidecar("q-at8k", "Q-distance push s0", [5.785298533737659e-05, 0.25, 0.1])
    assert requalify.along_training(tmp_path, mine, entries, rec) == [("learner models/q-at8k.safetensors", "")]
    entries[0]["played"] = played
    mine["at8k"] = sidecar("q-at8k", "Q-distance push s0", [0.5, 0.3, 0.1])
    [(item, said)] = requalify.along_training(tmp_path, mine, entries, rec)
    assert item == "learner models/q-at8k.safetensors" and said == "update 100: critic/bellman 0.3 kept, 0.25 now"


def test_a_model_another_seeds_record_kept_is_trained_again_by_this_seed_unless_the_seeds_share_it(root):
    """A run told from another seed's record (a fresh seed's) trains its own distance: the model
    that record kept is that seed's; its own record's kept model is read, as is a video model,
    which the seeds of a task share."""
    from mbold.study import budget

    study = Study(root)
    runs = {r.seed: r for r in study.plan("cpu", ["a1_distance"], tasks=["reach"])}
    folder = root / "results" / "cpu"
    (folder / "models" / "distances").mkdir(parents=True)
    (folder / "models" / "distances" / "q-reach-x.json").write_text(json.dumps(
        {"sha256": "ab", "learner": "Q-distance reach s0", "config": "QConfig"}))
    learner = {"learner": "Q-distance reach s0", "config": "QConfig", "count": "iterations", "updates": 6,
               "seconds": 0.06, "seconds_per_update": 0.01, "parameters": 1, "trained_here": True}
    (folder / "records").mkdir()
    (folder / "records" / "a1_distance-reach-s0.json").write_text(json.dumps(
        {"notebook": "a1_distance", "task": "reach", "seed": 0, "preset": "cpu", "wall_seconds": 10.06,
         "resources": {"learners": [learner]}, "models": [{"path": "models/distances/q-reach-x.safetensors",
                                                          "sha256": "ab"}]}))
    iterations = budget.Scale(root, "cpu").config("a1_distance", "QConfig", "reach").iterations
    assert budget.expected_seconds(study, runs[1], {}, set()) == pytest.approx(0.01 * iterations + 10.0)
    assert budget.expected_seconds(study, runs[0], {}, set()) == pytest.approx(10.0)
    assert budget.kept_learners(folder, json.loads((folder / "records" / "a1_distance-reach-s0.json").read_text()),
                                shared_only=True) == set()


def test_the_longest_path_of_work_left_has_the_highest_priority(root):
    study = Study(root)
    runs = study.plan("smoke", ["a3_environments", "a1_distance"], tasks=["reach", "push"], seeds=[0])
    ups = {r.stem: study.upstream(r, runs) for r in runs}
    prio = priorities(runs, fill({"a1_distance-push-s0": 500.0}, runs), ups)
    assert prio["a3_environments-push-s0"] == 1000.0 and prio["a1_distance-push-s0"] == 500.0
    # reaching's a1 has no previous wall time: pushing's stands for it; a3 has none anywhere: the mean run's
    assert prio["a3_environments-reach-s0"] == 1000.0 and prio["a1_distance-reach-s0"] == 500.0
    assert priorities(runs, fill({}, runs), ups)["a3_environments-reach-s0"] == 2.0  # nothing known: one unit per run
    prio = priorities(runs, fill({"a1_distance-push-s0": 500.0, "a1_distance-reach-s0": 100.0,
                                  "a3_environments-reach-s0": 30.0}, runs), ups)
    assert prio["a3_environments-push-s0"] == 530.0 and prio["a3_environments-reach-s0"] == 130.0


def test_a_run_starts_once_its_upstream_finished_and_a_thread_is_free(root):
    """While door sliding's a2 runs, reaching's runs that read its finished a2 start on
    the free threads, the longest path first (C.1's long run before Visual Foresight
    and GCBC, though SoRB waits on GCBC); none starts before what it reads."""
    study = Study(root)
    runs = study.plan("smoke", ["a3_environments", "a1_distance", "a2_mpc", "b5_visual_foresight", "b3_gcbc",
                                "b4_sorb", "c1_vae_distance"], tasks=["reach", "door"], seeds=[0])
    ups = {r.stem: study.upstream(r, runs) for r in runs}
    prio = priorities(runs, fill({"c1_vae_distance-reach-s0": 2000.0, "b5_visual_foresight-reach-s0": 100.0,
                                  "b3_gcbc-reach-s0": 100.0, "b4_sorb-reach-s0": 150.0}, runs), ups)
    assert prio["b3_gcbc-reach-s0"] == 250.0 and prio["b5_visual_foresight-reach-s0"] == 100.0
    done = {r.stem for r in runs if r.notebook in ("a3_environments", "a1_distance")} | {"a2_mpc-reach-s0"}
    waiting = [r for r in runs if r.stem not in done and r.stem != "a2_mpc-door-s0"]  # door's a2 is running
    assert [r.stem for r in to_start(waiting, done, ups, prio, free=1)] == ["c1_vae_distance-reach-s0"]
    assert [r.stem for r in to_start(waiting, done, ups, prio, free=5)] == [
        "c1_vae_distance-reach-s0", "b3_gcbc-reach-s0", "b5_visual_foresight-reach-s0"]
    assert to_start(waiting, done, ups, prio, free=0) == []
    assert to_start(waiting, done - {"a2_mpc-reach-s0"}, ups, prio, free=2) == []


def test_two_runs_never_collect_the_same_dataset_at_once(root, tmp_path, monkeypatch):
    """On a machine without a task's dataset, the first of its runs to start collects
    it and its other runs wait until it is there; the runs of another task go on."""
    from mbold.study import budget

    monkeypatch.setenv("MBOLD_CACHE", str(tmp_path / "cache"))
    study = Study(root)
    runs = study.plan("smoke", ["a1_distance"], tasks=["reach", "door"], seeds=[0, 1])
    ups = {r.stem: [] for r in runs}  # their a3 records are there: every one is ready
    prio = {r.stem: 1.0 for r in runs}
    datasets = budget.missing_datasets(runs)
    assert set(datasets) == {r.stem for r in runs} and len(set(datasets.values())) == 2  # one per task

    def collects(stem):
        return datasets[stem] if not (datasets[stem] / "meta.json").exists() else None

    first = to_start(runs, set(), ups, prio, 4, collects)
    assert sorted(r.stem for r in first) == ["a1_distance-door-s0", "a1_distance-reach-s0"]
    later = [r for r in runs if r not in first]
    assert to_start(later, set(), ups, prio, 2, collects, {datasets[r.stem] for r in first}) == []
    reach = datasets["a1_distance-reach-s0"]
    reach.mkdir(parents=True)
    (reach / "meta.json").write_text("{}")  # reaching's is collected: its other seed starts, door's still waits
    assert [r.stem for r in to_start(later, set(), ups, prio, 2, collects, {datasets["a1_distance-door-s0"]})] == [
        "a1_distance-reach-s1"]
    assert budget.missing_datasets(runs).keys() == {"a1_distance-door-s0", "a1_distance-door-s1"}


def test_only_what_a_worker_computes_counts_as_started():
    """Tasks queued on a worker are not yet running: the runner's "started" lines
    follow what the workers execute, at most one per one-thread worker."""
    import time

    with client(1) as c:
        futures = [c.submit(time.sleep, 2.0, pure=False) for _ in range(3)]
        deadline = time.time() + 60
        while not _executing(c) and time.time() < deadline:
            time.sleep(0.2)
        assert len(_executing(c)) == 1  # one thread: one task at a time, the others wait
        c.gather(futures)


def test_a_killed_workers_run_is_run_again_and_recorded_once(root, tmp_path):
    """The a3 notebook kills its Dask worker (its kernel's parent process) the first
    time it runs; the scheduler gives the run to a worker again and it finishes."""
    attempts = tmp_path / "attempts"
    src = root / "notebooks" / "a3_environments.py"
    text = src.read_text()
    cut = text.index("# %%", text.index('# %% tags=["parameters"]') + 5)
    kill = (f"# %%\nimport os, pathlib, signal\n_a = pathlib.Path({str(attempts)!r})\n"
            "_a.write_text((_a.read_text() if _a.exists() else '') + 'x')\n"
            "if _a.read_text() == 'x':\n    os.kill(os.getppid(), signal.SIGKILL)\n    os._exit(1)\n\n")
    src.write_text(text[:cut] + kill + text[cut:])
    study = Study(root, results=root / "results")
    records = study.run("smoke", ["a3_environments"], tasks=["reach"], progress=False, jobs=2)
    assert attempts.read_text() == "xx"
    assert [r["task"] for r in records] == ["reach"]
    assert sorted(p.name for p in (root / "results" / "smoke" / "records").iterdir()) == \
        ["a3_environments-reach-s0.json"]
    assert not study.status(study.plan("smoke", ["a3_environments"], tasks=["reach"]))["a3_environments-reach-s0"]


def test_jobs_must_be_a_positive_integer(root):
    with pytest.raises(StudyError, match="jobs must be a positive integer, got 0"):
        Study(root).run("smoke", jobs=0)


def test_runner_log_keeps_every_invocation(tmp_path):
    path = tmp_path / "runner.json"
    log = RunnerLog(path, jobs=2)
    log.done("a3_environments-reach-s0", 12.3)
    RunnerLog(path, jobs=1)  # on file as soon as it starts
    data = json.loads(path.read_text())
    assert [i["jobs"] for i in data["invocations"]] == [2, 1]
    assert data["invocations"][0]["runs"] == {"a3_environments-reach-s0": 12.3}
    assert all(i["seconds"] >= 0 for i in data["invocations"])


def test_an_invocation_on_a_local_cluster_names_the_machine_and_compute_path_its_runs_ran_on(tmp_path):
    from mbold.study import machine
    from mbold.study.runner import InvocationLog

    here = machine.machine()
    InvocationLog(tmp_path / "runner.json", jobs=2)
    InvocationLog(tmp_path / "runner.json", jobs=2, local=False)  # a scheduler's workers may be anywhere
    first, second = json.loads((tmp_path / "runner.json").read_text())["invocations"]
    assert first["machine"] == f"{here['cpu']} ({here['device']}, {here['aten_capability']}, {here['auto_precision']})"
    threads = max(1, (os.cpu_count() or 1) // 2)  # each of the two jobs' share of the cores
    assert first["label"] == machine.label({**here, "torch_threads": threads})  # as a kept goal's row names it
    assert "machine" not in second and "label" not in second


def test_an_unreadable_runner_log_is_moved_aside_with_a_warning(tmp_path, capsys):
    path = tmp_path / "runner.json"
    log = RunnerLog(path, jobs=2)
    log.done("a3_environments-reach-s0", 12.3)
    path.write_text(path.read_text()[:40])  # truncated
    RunnerLog(path, jobs=1)
    assert "runner.json cannot be read" in capsys.readouterr().err
    assert len(json.loads(path.read_text())["invocations"]) == 1
    assert (tmp_path / "runner.json.corrupt").read_text().startswith("{")  # kept for inspection


def test_an_unreadable_runner_log_is_named_even_when_nothing_is_to_run(root, capsys):
    study = Study(root, results=root / "results")
    runs = study.plan("smoke", ["a3_environments"], tasks=["reach"])
    fake_records(study, runs)
    log = root / "results" / "smoke" / "runner.json"
    log.write_text('{"invocations": [{"jobs"')
    assert study.run("smoke", ["a3_environments"], tasks=["reach"], progress=False) == []
    assert "runner.json cannot be read" in capsys.readouterr().err and (log.parent / "runner.json.corrupt").exists()


def _cli_error(capsys, *args) -> str:
    assert main(["run", "--preset", "smoke", "--notebook", "a3_environments", "--tasks", "reach", *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1, err  # one line, no traceback
    return err


def test_a_results_path_that_is_a_file_is_a_one_line_error(tmp_path, capsys):
    (tmp_path / "file").write_text("")
    err = _cli_error(capsys, "--results", str(tmp_path / "file"))
    assert f"the results folder (--results) {tmp_path / 'file' / 'smoke'}" in err and "is a file, not a folder" in err


def test_a_cache_path_that_is_a_file_is_a_one_line_error(tmp_path, capsys, monkeypatch):
    (tmp_path / "cache").write_text("")
    monkeypatch.setenv("MBOLD_CACHE", str(tmp_path / "cache"))
    err = _cli_error(capsys, "--results", str(tmp_path / "res"))
    assert f"the cache (MBOLD_CACHE) {tmp_path / 'cache'}: {tmp_path / 'cache'} is a file" in err


def test_a_read_only_results_folder_is_a_one_line_error(tmpfs, capsys):
    folder = tmpfs(1 << 20, readonly=True)
    err = _cli_error(capsys, "--results", str(folder))
    assert f"the results folder (--results) {folder / 'smoke'}: cannot be written to (Read-only file system)" in err


def test_a_relative_results_folder_is_made_absolute_once(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    study = Study(results="rel-res")
    assert study.results == tmp_path / "rel-res"
    monkeypatch.chdir("/")
    assert study.results == tmp_path / "rel-res"


@pytest.fixture
def no_kernels(monkeypatch):
    """Fails the test if the runner gets as far as starting a run."""
    from mbold.study import scheduler

    started = []
    monkeypatch.setattr(scheduler, "run_graph", lambda *a, **k: started.append(a) or [])
    return started


def test_a_dataset_too_large_for_the_disk_is_refused_before_any_kernel_starts(root, no_kernels, capsys):
    write(root, "smoke", "study", "dataset: {episodes: 1000000000}\n")
    study = Study(root, results=root / "results")
    with pytest.raises(StudyError) as e:
        study.run("smoke", progress=False)
    path = root / "params" / "smoke" / "study.yaml"
    assert re.match(re.escape(f"{path}: dataset.episodes = 1000000000: the datasets to collect need ") + r"[\d.]+ TB in the "
                    r"cache \(.+\), and [\d.]+ [kMGT]?B are free", str(e.value)), str(e.value)
    assert not no_kernels
    assert "TB to write to the cache" in capsys.readouterr().out


def test_a_dataset_to_collect_is_counted_once_at_the_run_that_collects_it(root, tmp_path, monkeypatch):
    """On a machine without the datasets, each is counted once: at a3 where a3 is to
    run, else (a3's record in the results) at the first run of the task that reads it."""
    from mbold.study import budget

    monkeypatch.setenv("MBOLD_CACHE", str(tmp_path / "cache"))
    study = Study(root, results=root / "results")
    with_a3 = budget.estimate(study, study.plan("smoke", ["a3_environments", "a1_distance"], tasks=["reach"]), 2)
    assert list(with_a3.datasets) == ["a3_environments-reach-s0"] and with_a3.disk > 0
    without = budget.estimate(study, study.plan("smoke", ["a1_distance"], tasks=["reach", "push"]), 2)
    assert list(without.datasets) == ["a1_distance-reach-s0", "a1_distance-push-s0"]
    assert without.disk > with_a3.disk


def test_a_plan_past_the_memory_or_the_time_limit_is_refused_or_confirmed(root, no_kernels, monkeypatch):
    from mbold.study import budget

    study = Study(root, results=root / "results")
    monkeypatch.setattr(budget, "_memory", lambda: 1000)  # the k-NN tables of a1's runs do not fit
    with pytest.raises(StudyError, match=r"need about [\d.]+ [kMG]?B of memory at once, and this machine has 1\.0 kB"):
        study.run("smoke", ["a1_distance"], progress=False)
    monkeypatch.setattr(budget, "_memory", lambda: None)
    monkeypatch.setattr(budget, "expected_seconds", lambda *args: 3600.0 * 40)
    with pytest.raises(StudyError, match=r"should take about 60 h here, past 48 h; run again with --yes"):
        study.run("smoke", ["a1_distance"], seeds=[0], jobs=2, progress=False)
    assert not no_kernels
    study.run("smoke", ["a1_distance"], seeds=[0], jobs=2, progress=False, yes=True)
    assert len(no_kernels) == 1


def test_the_stored_nbval_notebooks_are_the_current_notebooks():
    """tests/notebooks holds executed smoke notebooks that nbval runs again and
    compares (their ``# NBVAL_CHECK_OUTPUT`` cells); each must be the current
    notebook's source, else `make nbval-store` must store them again."""
    import jupytext
    import nbformat

    stored = sorted((ROOT / "tests" / "notebooks").glob("*.ipynb"))
    assert {p.name.rsplit("-", 2)[0] for p in stored} == {"a3_environments", "a1_distance"}
    assert len(stored) == 6
    for path in stored:
        nb = nbformat.read(path, as_version=4)
        cells = [c.source for c in nb.cells[1:] if "injected-parameters" not in c.metadata.get("tags", [])]
        current = [c.source for c in jupytext.read(ROOT / "notebooks" / f"{path.name.rsplit('-', 2)[0]}.py").cells]
        assert cells == current, f"{path} is not the current notebook: run `make nbval-store`"
        assert any("NBVAL_CHECK_OUTPUT" in c and o for c, o in
                   ((c.source, c.get("outputs")) for c in nb.cells if c.cell_type == "code"))


def test_a_record_with_nan_is_an_error_and_the_previous_record_stays(root):
    study = Study(root, results=root / "results")
    run = study.plan("smoke", ["a3_environments"], tasks=["reach"])[0]
    fake_records(study, [run])
    before = study.paths(run)[1].read_text()
    source = run.source.read_text()
    assert "record_path" in source
    # the notebook's own record, with one metric made NaN just before it is written
    (root / "notebooks" / "a3_environments.py").write_text(source + (
        "\n# %%\nimport json, math\n_r = json.load(open(record_path))\n_r['scripted_success'] = math.nan\n"
        "_r['nested'] = {'rates': [0.5, math.nan, -math.inf]}\njson.dump(_r, open(record_path, 'w'))\n"))
    with pytest.raises(StudyError, match=r"record has NaN or an infinity at scripted_success, nested\.rates\[1\], nested\.rates\[2\]"):
        study.run("smoke", ["a3_environments"], tasks=["reach"], progress=False, force=True)
    assert study.paths(run)[1].read_text() == before
    assert study.paths(run)[0].with_suffix(".failed.ipynb").exists()


def _device_env(_):
    return os.environ.get("CUDA_VISIBLE_DEVICES"), os.environ.get("OMP_NUM_THREADS")


def test_with_gpus_each_worker_sees_its_own_device_and_holds_one_gpu(monkeypatch):
    from mbold.study import scheduler

    monkeypatch.setattr(scheduler, "gpus", lambda: 2)
    with scheduler.client(jobs=1) as c:
        assert scheduler.has_gpu_workers(c)
        seen = {f.result() for f in [c.submit(_device_env, i, resources={"GPU": 1}, pure=False) for i in range(4)]}
        assert _listening() == {"127.0.0.1"}  # the scheduler, the dashboard, the workers
    cores = str(max(1, (os.cpu_count() or 1) // 2))
    assert seen == {("0", cores), ("1", cores)}


def _listening() -> set:
    """The addresses this process and its children (the cluster's) listen on."""
    import psutil

    me = psutil.Process()
    out = set()
    for proc in [me, *me.children(recursive=True)]:
        try:
            out |= {c.laddr.ip for c in proc.net_connections(kind="inet") if c.status == psutil.CONN_LISTEN}
        except psutil.NoSuchProcess:
            pass
    return out


def _malloc_env(_):
    return os.environ.get("MALLOC_TRIM_THRESHOLD_", "unset"), os.environ.get("OMP_NUM_THREADS")


def test_workers_get_our_thread_count_not_dasks_malloc_trimming_and_listen_on_loopback(monkeypatch):
    from mbold.study import scheduler

    monkeypatch.delenv("MALLOC_TRIM_THRESHOLD_", raising=False)
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    with scheduler.client(jobs=2) as c:
        assert c.submit(_malloc_env, 0, pure=False).result() == ("unset", str(max(1, (os.cpu_count() or 1) // 2)))
        assert _listening() == {"127.0.0.1"}  # loopback only, the dashboard included


def test_papermills_unknown_parameter_warning_is_dropped_for_checked_parameters(caplog):
    """The study checks every key against the parameters cell (above); papermill's own
    check cannot read ``int | None`` annotations and would warn of parameters the
    notebook has."""
    import logging

    import mbold.study.runner  # noqa: F401  (installs the filter)

    with caplog.at_level(logging.WARNING, logger="papermill"):
        logging.getLogger("papermill").warning("Passed unknown parameter: eval_goals")
        logging.getLogger("papermill").warning("Input notebook has no kernel")
    assert [r.getMessage() for r in caplog.records] == ["Input notebook has no kernel"]


def test_a_record_that_is_not_its_schemas_is_an_error_naming_the_keys_and_the_previous_record_stays(root, monkeypatch):
    from mbold.study import execution

    study = Study(root, results=root / "results")
    run = study.plan("smoke", ["a3_environments"], tasks=["reach"])[0]
    fake_records(study, [run])
    before = study.paths(run)[1].read_text()

    def notebook_writes(name, source_text, params, nb_path, rec_path, records, progress):  # no kernel: its record
        record = {"controllers": {}, "dataset": {}, "test_goals": {}, "scripted_sucess": 1.0, "figures": [],
                  "resources": {}, "models": []}
        rec_path.write_text(json.dumps(record))
        return record, []

    monkeypatch.setattr(execution, "_papermill", notebook_writes)
    with pytest.raises(StudyError, match=r"a3_environments's record is not its schema's .*'coverage' is missing; "
                                         r"'scripted_sucess' is not in the schema"):
        execution.execute(study.records, run, progress=False)
    assert study.paths(run)[1].read_text() == before
    assert (study.paths(run)[1].parent / ".a3_environments-reach-s0.invalid.json").exists()


def test_a_runs_identity_is_whole_its_notebook_task_and_seed_in_its_fingerprint_and_its_record(root):
    study = Study(root, results=root / "results")
    runs = {r.stem: r for r in study.plan("smoke", ["a3_environments", "a1_distance"], seeds=[0, 1])}
    prints = {stem: run.fingerprint() for stem, run in runs.items()}
    assert len(set(prints.values())) == len(prints)  # a1 reach s0 and s1 share their parameters, not their run
    fake_records(study, list(runs.values()))
    assert not any(study.status(list(runs.values())).values())
    s0, s1 = (study.paths(runs[f"a1_distance-reach-s{seed}"])[1] for seed in (0, 1))
    s0.write_bytes(s1.read_bytes())  # seed 1's record copied over seed 0's
    assert study.status(list(runs.values()))["a1_distance-reach-s0"] == \
        "the record is a1_distance-reach-s1's, not this run's"
    from mbold.study.records import read_record

    with pytest.raises(ValueError, match=r"a1_distance-reach-s0.json: the record is a1_distance-reach-s1's"):
        read_record(root / "results" / "smoke", "a1_distance", "reach", 0)


def test_a_notebook_that_is_not_python_is_named_with_its_line_before_anything_runs(root, no_kernels):
    source = root / "notebooks" / "b3_gcbc.py"
    text = source.read_text()
    source.write_text(text.replace("nb = Session(", "nb = Session((", 1))
    line = 1 + source.read_text().splitlines().index(next(x for x in source.read_text().splitlines()
                                                         if x.startswith("nb = Session((")))
    study = Study(root, results=root / "results")
    for attempt in (lambda: study.run("smoke", progress=False), lambda: study.status(study.plan("smoke"))):
        with pytest.raises(StudyError, match=rf"{re.escape(str(source))}: line {line}: "):
            attempt()
    assert not no_kernels


def test_the_plan_gives_each_notebooks_hours_and_core_hours_and_where_they_were_measured():
    from mbold.study import budget

    est = budget.Estimate(expected={"a2_mpc-reach-s0": 3600.0, "a2_mpc-push-s0": None, "a2_mpc-door-s0": 1800.0,
                                    "b5_visual_foresight-reach-s0": 720.0},
                          measured={"a2_mpc-reach-s0": ("AMD EPYC", 2), "a2_mpc-door-s0": ("AMD EPYC", 2),
                                    "b5_visual_foresight-reach-s0": ("Intel Xeon", 1)})
    assert est.per_notebook() == [
        "  a2_mpc: 3 runs, 1.5 h, 3.0 core-hours (1 not known yet), measured on AMD EPYC",
        "  b5_visual_foresight: 1 runs, 0.2 h, 0.2 core-hours, measured on Intel Xeon"]


def test_a_model_a_record_lists_that_is_gone_or_edited_names_the_run_to_make_again(tmp_path):
    from mbold.core import cache
    from mbold.study.records import check_models

    model = tmp_path / "models" / "distances" / "q-reach-abc.safetensors"
    model.parent.mkdir(parents=True)
    model.write_bytes(b"weights")
    a1 = {"notebook": "a1_distance", "task": "reach", "seed": 0, "preset": "cpu",
          "models": [{"path": "models/distances/q-reach-abc.safetensors", "sha256": cache.checksum(model)}]}
    check_models(tmp_path, a1)
    model.write_bytes(b"weightz")
    again = "a1_distance-reach-s0 trained it; make that run again \\(python -m mbold run --preset cpu --notebook " \
            "a1_distance --tasks reach --seeds 0 --force\\)"
    with pytest.raises(cache.CorruptArtifact, match="is not the model it kept .*" + again):
        check_models(tmp_path, a1)
    model.unlink()
    with pytest.raises(cache.CorruptArtifact, match="q-reach-abc.safetensors is missing: " + again):
        check_models(tmp_path, a1)


@pytest.mark.parametrize("args, said", [
    (["--goals", "0"], "--goals must be a positive number of goals, got 0"),
    (["--notebook", "tables"], "['tables'] run once for the whole preset and plan nothing: nothing to replay"),
    (["--tasks", "pull"], "no task ['pull'] in preset 'smoke'; its tasks are ['door', 'push', 'reach']"),
    (["--seeds", "7"], "no seed [7] in preset 'smoke'; its seeds are [0, 1]"),
])
def test_verify_names_what_it_cannot_replay_before_replaying_anything(tmp_path, capsys, args, said):
    assert main(["verify", "--preset", "smoke", "--results", str(tmp_path), *args]) != 0
    assert said in capsys.readouterr().err


def test_verify_takes_a_float_to_rounding_on_the_same_path_and_nothing_else():
    """A goal replayed on its row's path: equal rows are exact; floats 1e-16 m apart are
    rounding, said with their distance, and so is door sliding's 1.24e-9 m near zero
    (``ROUNDING``); a float moved by 1e-4 of itself (0.9 micrometres) or a success flipped
    is a difference, and so is a row with a key of its own."""
    from mbold.study.replay import ROUNDING, Replayed, rounding

    here = "AMD EPYC (cpu, AVX512, bfloat16, 1 thread)"
    row = {"goal": 0, "success": True, "distance": 0.009359784220956827, "machine": here}
    near = {**row, "distance": 0.009359784220956933}
    assert rounding(row, dict(row)) == 0.0 and 0 < rounding(row, near) < 1e-13 < ROUNDING
    door = {**row, "distance": 6.234466400356631e-06}
    assert 1e-9 < rounding(door, {**door, "distance": 6.233228565521998e-06}) < ROUNDING
    for other in ({**row, "distance": row["distance"] * (1 + 1e-4)}, {**near, "success": False}, {**row, "extra": 1},
                  {**row, "distance": float("nan")}, {**row, "distance": float("inf")}):
        assert rounding(row, other) is None
    replay = Replayed("a3_environments-push-s0", "scripted", [row, row], [dict(row), near], here=here)
    assert replay.exact() == (1, 2) and replay.ok
    assert replay.line().startswith("ok    a3_environments-push-s0 scripted: 1/2 goals exactly as recorded on this "
                                    "path and 1 to rounding (floats within 1.1e-16")
    moved = Replayed("r", "e", [row], [{**row, "distance": 0.0194}], here=here)
    assert not moved.ok and moved.line() == ("DIFF  r e: 0/1 goals exactly as recorded on this path; goal 0: "
                                            "distance 0.009359784220956827 recorded, 0.0194 here")
    elsewhere = Replayed("r", "e", [row], [{**row, "distance": 0.5}], here="AMD EPYC (cpu, AVX2, float32, 1 thread)")
    assert elsewhere.ok and elsewhere.agree() == (1, 1)  # another path: success alone is compared
