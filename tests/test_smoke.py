"""The whole smoke preset run once through the runner, as `make smoke` runs it, and
what its records, notebooks and a run stopped part way show."""
import ast
import json
import os
import shutil
import time
from pathlib import Path

import pytest

from mbold.study.presets import StudyError
from mbold.study.runner import ROOT, Study


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    """The whole smoke preset, run once through the runner, two runs at a time as
    `make smoke` does: its records of seed 0 by (notebook, task); the seed-1 runs'
    in ``records/``."""
    out = tmp_path_factory.mktemp("smoke")
    study = Study(results=out / "results")
    records = study.run("smoke", progress=False, jobs=2)
    return study, SmokeRecords(records), out / "results" / "smoke"


class SmokeRecords(dict):
    """The smoke run's records of seed 0 by (notebook, task); ``every`` holds all of
    them by their run's stem, as the run returned them (later tests may run some again)."""

    def __init__(self, records: list[dict]):
        super().__init__({(r["notebook"], r["task"]): r for r in records if r.get("seed") in (0, None)})
        self.every = {r["notebook"] if r["task"] is None else f"{r['notebook']}-{r['task']}-s{r['seed']}": r
                      for r in records}


def test_a3_notebook_under_smoke_preset(smoke):
    study, records, out = smoke
    for task in ("reach", "push", "door"):
        rec = records["a3_environments", task]
        assert (out / "notebooks" / f"a3_environments-{task}-s0.ipynb").exists()
        assert all((out / "figures" / f).exists() for f in rec["figures"])
        saved = json.loads((out / "records" / f"a3_environments-{task}-s0.json").read_text())
        assert saved["wall_seconds"] > 0 and saved["params"]["study"]["dataset"]["episodes"] == 40
        ctrl = saved["controllers"]
        assert ctrl["noop"]["success_rate"] == 0.0  # test goals need real motion
        assert len(ctrl["scripted"]["per_goal"]) == saved["test_goals"]["n_goals"] == 4
        assert saved["dataset"]["episodes"] == 40
    assert records["a3_environments", "reach"]["controllers"]["scripted"]["success_rate"] == 1.0
    # the results lie outside the checkout; the notebook's parameters still read as the checkout's
    injected = (out / "notebooks" / "a3_environments-reach-s0.ipynb").read_text()
    assert '"results_dir = \\"results/smoke\\"\\n"' in injected, injected[:3000]
    assert '"record_path = \\"results/smoke/records/.a3_environments-reach-s0.partial.json\\"\\n"' in injected
    assert str(out) not in injected


# How far the a1 smoke run's learned numbers may lie from the stored nbval notebooks
# (whose checked cell nbval compares with these numbers masked, tests/nbval_sanitize.cfg),
# Bellman error relative, the others absolute. tests/measure_paths.py on AMD EPYC (float32
# and emulated bfloat16, one and two threads) against the stored notebooks (Intel AMX,
# bfloat16, rounded to 0.01): at most 1.3 % (reaching, 76.49 against 75.54), 0.007 and
# 0.008 apart. The tolerances are about 2.5 times that.
LEARNED_TOLERANCE = {"bellman": 0.03, "spearman": 0.02, "auc": 0.02}


def stored_checked_output(notebook: str, task: str) -> dict:
    """What the checked cell of the stored nbval notebook of (notebook, task) printed."""
    import nbformat

    nb = nbformat.read(ROOT / "tests" / "notebooks" / f"{notebook}-{task}-s0.ipynb", as_version=4)
    cell = next(c for c in nb.cells if c.cell_type == "code" and "NBVAL_CHECK_OUTPUT" in c.source)
    return ast.literal_eval("".join(o["text"] for o in cell.outputs if o.get("name") == "stdout"))


def test_a1_notebook_under_smoke_preset(smoke):
    study, records, out = smoke
    for task in ("reach", "push", "door"):
        rec = records["a1_distance", task]
        ref = stored_checked_output("a1_distance", task)
        got = {"bellman": rec["final_log"]["critic/bellman"], "spearman": rec["diagnostics"]["spearman"],
               "auc": rec["diagnostics"]["auc_future_vs_negative"]}
        assert abs(got["bellman"] - ref["bellman"]) <= LEARNED_TOLERANCE["bellman"] * abs(ref["bellman"]), (task, got, ref)
        for k in ("spearman", "auc"):
            assert abs(got[k] - ref[k]) <= LEARNED_TOLERANCE[k], (task, k, got, ref)
        assert rec["machine"]["auto_precision"] in ("float32", "bfloat16") and rec["machine"]["cpu"]
        assert rec["iterations"] == 6 and rec["final_log"]["update"] == 6
        assert rec["tau"] == {"reach": 3.0, "push": 3.0, "door": 10.0}[task]
        assert -1.0 <= rec["diagnostics"]["spearman"] <= 1.0
        assert 0.0 <= rec["diagnostics"]["auc_future_vs_negative"] <= 1.0
        assert rec["dataset"]["episodes"] == 40  # the a3 notebook's dataset, from the cache
        assert all((out / "figures" / f).exists() for f in rec["figures"])


def test_a2_and_b5_notebooks_under_smoke_preset(smoke):
    study, records, out = smoke
    for task in ("reach", "push", "door"):
        a2 = records["a2_mpc", task]
        assert 0.0 <= a2["success_rate"] <= 1.0 and a2["n_goals"] == 4
        assert sorted(r["execute"] for r in a2["runs"].values()) == [6, 13]  # the replanning ablation
        # the models it planned with are kept in the results, each with its SHA-256: the Q-distance a1 kept
        # (trained there, or loaded from a cache an earlier test filled), read here; the video model trained here
        [q] = records["a1_distance", task]["models"]
        kept = {m["path"]: m for m in a2["models"]}
        assert q["path"].startswith("models/distances/q-") and not kept[q["path"]]["trained_here"]
        [vid] = [m for m in a2["models"] if m["path"].startswith("models/video/")]
        assert vid["trained_here"] and (out / vid["path"]).stat().st_size == vid["bytes"]
        assert a2["runs"]["replan_13"]["n_goals"] == 2  # on replan_goals
        assert len(a2["video"]["psnr"]) == len(a2["video"]["psnr_copy"]) == 13
        val = a2["video"]["validation_curve"]  # the closed-loop validation curve: at the end of so short a training
        assert val["metric"] == "val/l1" and val["update"] == [a2["video"]["config"]["iterations"]] and val["value"][0] > 0
        assert a2["ladder"]["simulator_true_cost"]["n_goals"] == a2["ladder"]["goals"] == 1
        assert a2["ladder"]["simulator_learned_distance"]["n_goals"] == a2["ladder"]["simulator_pixel_cost"]["n_goals"] == 1
        for r in a2["video"]["ranking"].values():  # the smoke preset ranks from one start state
            assert r["starts"] == len(r["spearman"]) == len(r["best_in_top"]) == 1 and r["top"] == 4  # the smoke planner's elites
        assert a2["video"]["inference_dtype"] in ("bfloat16", "float32")
        b5 = records["b5_visual_foresight", task]
        assert 0.0 <= b5["success_rate"] <= 1.0 and len(b5["per_goal"]) == 4 and b5["seconds_per_plan"] > 0
        assert b5["planner"] == a2["planner"]  # one planner, set in the a2 parameters
        assert all((out / "figures" / f).exists() for f in a2["figures"])
        # seed 1 plans MBOLD with seed 0's video model, and runs none of the diagnostics (diagnostic_seeds: [0])
        a2_1 = json.loads((out / "records" / f"a2_mpc-{task}-s1.json").read_text())
        assert list(a2_1["runs"]) == ["mbold"] and a2_1["ladder"] == {} and a2_1["video"]["ranking"] == {}
        assert a2_1["n_goals"] == 4 and a2_1["video"]["config"] == a2["video"]["config"]
        assert a2_1["video"]["train_seconds"] == a2["video"]["train_seconds"]  # the same model, from the cache
        assert (out / "records" / f"b5_visual_foresight-{task}-s1.json").exists()


def test_baseline_and_ablation_notebooks_under_smoke_preset(smoke):
    study, records, out = smoke
    for task in ("reach", "push", "door"):
        gcbc = records["b3_gcbc", task]
        assert len(gcbc["per_goal"]) == gcbc["n_goals"] == 4 and gcbc["config"]["iterations"] == 6
        sorb = records["b4_sorb", task]
        assert len(sorb["per_goal"]) == sorb["n_goals"] == 4 and sorb["config"]["bins"] == 10
        assert sorb["graph"]["nodes"] == 20 and sorb["graph"]["pairs_scored"] == 400
        assert sorb["config"]["negative_goals"] == records["a1_distance", task]["config"]["negative_goals"]
        assert {"b4_sorb-" + task + "-s0-graph.png", "b4_sorb-" + task + "-s0-waypoints.png"} <= set(sorb["figures"])
        rig = records["b1_rig", task]
        assert len(rig["per_goal"]) == rig["n_goals"] == 4 and rig["config"]["env_steps"] == 120
        assert rig["vae_config"]["latent"] == 8 and rig["vae_config"]["kl_weight"] == 1e-3  # B.1
        assert rig["config"]["layers"] == 6 and rig["config"]["gamma"] == 0.95  # B.1
        assert rig["test_curve"]["env_steps"] == [60, 120] and rig["throughput"]["env_steps_per_second"] > 0
        assert all((out / "figures" / f).exists() for f in rig["figures"])
        dr = records["b2_dreamer", task]
        assert set(dr["runs"]) == ({"pixel_mse", "ee_distance"} if task == "reach" else {"pixel_mse"})  # B.2
        assert dr["success_rate"] == dr["runs"]["pixel_mse"]["success_rate"] and dr["n_goals"] == 4
        assert all(run["config"]["gamma"] == 0.95 and run["config"]["value_layers"] == 10 for run in dr["runs"].values())
        assert len(dr["open_loop"]["psnr"]) == len(dr["open_loop"]["psnr_copy"]) == 26
        assert all((out / "figures" / f).exists() for f in dr["figures"])
        for name in ("c1_vae_distance", "c2_temporal_distance"):
            rec = records[name, task]
            assert len(rec["per_goal"]) == 4 and rec["execute"] == 6 and rec["seconds_per_plan"] > 0
            assert -1.0 <= rec["diagnostics"]["spearman"] <= 1.0
            assert rec["video_record"] == f"a2_mpc-{task}-s0"
        assert records["c1_vae_distance", task]["config"]["latent"] == 256
        c3 = records["c3_q_policy", task]
        assert set(c3["runs"]) == {"q_policy", "mbold_actor"} and c3["config"]["shooting_actions"] == 10
        assert c3["config"]["iterations"] == records["a1_distance", task]["iterations"]  # the a1 record's
    abl = records["a1_ablations", "door"]
    assert set(abl["runs"]) == {"no_cql", "rewards_0_1"} and abl["n_goals"] == 2  # its own eval_goals
    assert abl["runs"]["no_cql"]["change"] == {"cql": False}


def test_tables_notebook_gathers_the_smoke_records(smoke):
    study, records, out = smoke
    rec = records["tables", None]
    assert rec["records"] == len(records.every) - 1
    for name in ("main", "main_all_goals", "ablations", "ladder", "diagnostics", "paper", "wall_times"):
        assert (out / "tables" / f"{name}.md").exists() and (out / "tables" / f"{name}.csv").exists()
    assert "tables-learning-curves.png" in rec["figures"] and rec["summary"]
    assert {"main.png", "ladder.png", "statements.png", "main_paired.md"} <= set(rec["tables"])  # charts beside tables
    assert all((out / "tables" / name).stat().st_size > 0 for name in rec["tables"])
    rung = next(line for line in (out / "tables" / "ladder.md").read_text().splitlines() if line.startswith("| (i) "))
    assert rung.count("] (1 x 1) |") == 3  # every task's rung with its interval, one seed x one ladder goal
    wall = (out / "tables" / "wall_times.md").read_text()
    assert "| a2_mpc |" in wall and "| total |" in wall and "The records were made in 1 invocation(s)" in wall
    assert rec["study_time"]["jobs"] == [2] and rec["study_time"]["runs"] >= rec["records"]
    main = (out / "tables" / "main.md").read_text()
    assert "| MBOLD |" in main and "| scripted (true state) | 1.00 [0.51, 1.00] (1 x 4) |" in main
    assert main.split("| MBOLD |")[1].split("\n")[0].count("(2 x 4)") == 3  # two seeds' goals in every cell
    assert main.split("| RIG |")[1].split("\n")[0].count("(1 x 4)") == 3  # RIG: one seed
    claims = {c["the paper says"]: c for c in rec["claims"]}
    vf = claims["push: MBOLD beats Visual Foresight"]
    assert "(2 x 4)" in vf["ours"] and vf["verdict"] in ("holds", "does not hold", "inconclusive")
    assert "(2 x 2)" in claims["CQL raises door-sliding success (paper: 41% without, 58% with)"]["ours"]
    assert "(1 x 2)" in claims["door: replanning every 6 steps slightly better than every 13"]["ours"]
    assert "| RIG |" in main and "| SoRB |" in main and "| Dreamer |" in main
    assert "| Dreamer, end-effector reward |" in main
    assert any(c["the paper says"].startswith("CQL raises") for c in rec["claims"])


def test_a_derived_preset_plans_its_own_distance_with_the_base_presets_models(smoke, tmp_path):
    """smoke-scale (``base: smoke``, params/smoke-scale/): its a1 trains reaching's distance for
    twice the smoke updates, kept at the smoke count; a1_scale plans with it on the smoke test
    goals with the smoke preset's planner and its video model, read from the smoke results (not
    trained again, nothing added there). Seed 0 takes the base rungs from the smoke a2 ladder and
    plans rung (ii) with the kept distance too; seed 1, which the smoke ladder skips, plans the
    base rungs itself. Its runs are then up to date, and one answers to the base record it read.
    (It reads the smoke records as the fixture made them: before the tests that run some again.)"""
    from mbold.report import tables
    from mbold.study import provenance

    study, records, out = smoke
    results = tmp_path / "results"
    shutil.copytree(out, results / "smoke")
    base_models = sorted(str(p.relative_to(results)) for p in (results / "smoke" / "models").rglob("*"))
    scale = Study(results=results)
    got = {f"{r['notebook']}-s{r['seed']}": r for r in scale.run("smoke-scale", progress=False, jobs=2)}
    assert set(got) == {"a1_distance-s0", "a1_distance-s1", "a1_scale-s0", "a1_scale-s1", "tables-sNone"}
    assert got["a1_distance-s0"]["iterations"] == 12 and got["a1_distance-s0"]["dataset"]["episodes"] == 40
    a2 = json.loads((results / "smoke" / "records" / "a2_mpc-reach-s0.json").read_text())
    [video] = [m for m in a2["models"] if m["path"].startswith("models/video/")]
    for seed in (0, 1):
        rec = got[f"a1_scale-s{seed}"]
        assert {m["path"]: m["sha256"] for m in rec["models"]}[f"../smoke/{video['path']}"] == video["sha256"]
        assert not any(m["trained_here"] for m in rec["models"])  # every model read: a1's, smoke's
        n = len(rec["rungs"]["video_learned_distance"]["per_goal"])
        assert n == rec["n_goals"] == 4 == len(rec["rungs"]["simulator_learned_distance"]["per_goal"])
        assert rec["base_rungs"]["video_learned_distance"] == a2["runs"]["mbold"] if seed == 0 else True
        assert set(rec["upstream"]) == {f"a1_distance-reach-s{seed}", f"smoke/a1_distance-reach-s{seed}",
                                        f"smoke/a2_mpc-reach-s{seed}"}
        for e in rec["along_ceiling_path"]:  # goals the ceiling reaches and this distance misses
            assert e["goal"] in {g["goal"] for g in rec["base_rungs"]["simulator_true_cost"]["per_goal"] if g["success"]}
            assert e["ceiling_success"] and {len(e[d]["steps"]) for d in ("ours", "base")} == {31}
    assert got["a1_scale-s0"]["base_planned_here"] == []
    assert got["a1_scale-s0"]["base_rungs"]["simulator_true_cost"] == a2["ladder"]["simulator_true_cost"]
    assert got["a1_scale-s1"]["base_planned_here"] == ["simulator_true_cost", "simulator_learned_distance"]
    assert set(got["a1_scale-s0"]["along_training"]) == {"6"} and got["a1_scale-s1"]["along_training"] == {}
    assert sorted(str(p.relative_to(results)) for p in (results / "smoke" / "models").rglob("*")) == base_models
    # the tables: each rung at both scales over both seeds, rung (ii) along the training on seed 0
    import pandas as pd

    table = pd.read_csv(results / "smoke-scale" / "tables" / "scale.csv")
    assert list(table["rung"]) == list(tables.SCALE_RUNGS.values()) and set(table["seeds"]) == {2}
    assert table["this - base"].isna().tolist() == [True, False, False]  # rung (i) is the base's alone
    along = pd.read_csv(results / "smoke-scale" / "tables" / "scale_along_training.csv")
    assert list(along["update"]) == [6, 12, 6] and list(along["episodes"]) == [40] * 3  # kept, finished, base's
    assert (results / "smoke-scale" / "tables" / "scale.png").exists()
    assert not any(scale.status(scale.plan("smoke-scale")).values())
    # the base preset's a2 of seed 0 no longer current: the a1_scale run that read it is not either
    path = results / "smoke" / "records" / "a2_mpc-reach-s0.json"
    a2["inputs"], a2["fingerprint"] = "0" * 16, "0" * 16
    a2.pop("seal")
    path.write_text(json.dumps({**a2, "seal": provenance.seal(a2)}))
    state = scale.status(scale.plan("smoke-scale"))
    assert state["a1_scale-reach-s0"] == "depends on smoke/a2_mpc-reach-s0, not up to date"
    assert state["a1_scale-reach-s1"] == "" and state["a1_distance-reach-s0"] == ""
    with pytest.raises(StudyError, match=r"a1_scale-reach-s0 reads smoke/a2_mpc-reach-s0, which is not up to date "
                                         r"\(parameters or notebook changed\)"):
        scale.run("smoke-scale", ["a1_scale"], seeds=[0], progress=False)  # refused before anything runs


def test_the_explore_notebook_replays_a_smoke_episode(smoke, tmp_path):
    """notebooks/explore.py (run by hand, in no preset) on the smoke run's reaching goal 1:
    it draws the episode from the cached models and trains nothing."""
    import jupytext
    import papermill as pm

    study, records, out = smoke
    src = tmp_path / "explore.ipynb"
    jupytext.write(jupytext.read(study.root / "notebooks" / "explore.py"), src, fmt="ipynb")
    figure = tmp_path / "episode.png"
    nb = pm.execute_notebook(str(src), str(tmp_path / "explore-out.ipynb"), cwd=str(study.root), progress_bar=False,
                             parameters={"preset": "smoke", "task": "reach", "goal_index": 1,
                                         "results_dir": str(out), "figure_path": str(figure)})
    text = "".join(o.get("text", "") for c in nb.cells for o in c.get("outputs", []))
    assert "mbold on reach goal 1: final distance" in text and "5 plans" in text
    assert figure.exists() and figure.stat().st_size > 10_000


def test_the_explorer_names_what_is_missing_and_trains_nothing(smoke, tmp_path, monkeypatch):
    from mbold.report import explore

    study, records, out = smoke
    with pytest.raises(explore.NotCached, match="--notebook a3_environments a1_distance a2_mpc --tasks reach"):
        explore.load("smoke", "reach", 0, results_dir=tmp_path)  # no records there
    full = os.environ["MBOLD_CACHE"]
    monkeypatch.setenv("MBOLD_CACHE", str(tmp_path / "empty-cache"))
    with pytest.raises(explore.NotCached, match="dataset"):
        explore.load("smoke", "reach", 0, results_dir=out)
    shutil.copytree(f"{full}/datasets", tmp_path / "empty-cache" / "datasets", dirs_exist_ok=True)
    with pytest.raises(explore.NotCached, match="no trained model in .*make it with: python -m mbold run"):
        explore.load("smoke", "reach", 0, results_dir=out)  # the dataset alone: the Q-distance is missing
    assert not any((tmp_path / "empty-cache").rglob("model.pt")) and not any((tmp_path / "empty-cache").rglob("*.csv"))


def test_up_to_date_runs_are_skipped(smoke, capsys):
    study, records, out = smoke
    assert study.run("smoke", ["a3_environments"], progress=False) == []
    capsys.readouterr()
    assert study.run("smoke", progress=False) == []  # the tables too: nothing changed
    [said] = capsys.readouterr().out.splitlines()  # one line, naming how to check the results and remake them
    assert said.startswith("preset smoke: all 45 runs are up to date") and "mbold verify --preset smoke" in said
    assert len(study.run("smoke", ["a1_distance"], tasks=["reach"], seeds=[0], force=True, progress=False)) == 1


def test_the_smoke_runs_ran_in_dependency_order(smoke):
    study, records, out = smoke
    runs = study.plan("smoke")
    by_stem = {r.stem: r for r in runs}
    rec = records.every
    assert set(rec) == set(by_stem)
    for stem, r in rec.items():
        for up in study.upstream(by_stem[stem], runs):
            assert r["started"] >= rec[up.stem]["finished"], (stem, up.stem)


def test_a_stopped_run_goes_on_from_its_last_finished_goal(root, tmp_path, smoke):
    """The a3 notebook's scripted controller kills its Dask worker as it meets goal 2
    the first time; the run, given to a worker again, does not play goals 0 and 1
    again, records the outcomes of the smoke run, which was never stopped, and
    leaves no progress behind."""
    played = tmp_path / "played"
    src = root / "notebooks" / "a3_environments.py"
    text = src.read_text()
    cut = text.index("# %%", text.index('# %% tags=["parameters"]') + 5)
    stop = (f"# %%\nimport os, pathlib, signal\nfrom mbold.policies import scripted as _s\n"
            f"_p, _reset = pathlib.Path({str(played)!r}), _s.Scripted.reset\n"
            "def _stopping(self, env, goal):\n"
            "    seen = _p.read_text().split() if _p.exists() else []\n"
            "    _p.write_text(' '.join(seen + [str(goal['index'])]))\n"
            "    if goal['index'] == 2 and '2' not in seen:\n"
            "        os.kill(os.getppid(), signal.SIGKILL)\n        os._exit(1)\n"
            "    _reset(self, env, goal)\n"
            "_s.Scripted.reset = _stopping\n\n")
    src.write_text(text[:cut] + stop + text[cut:])
    study = Study(root, results=root / "results")
    [rec] = study.run("smoke", ["a3_environments"], tasks=["reach"], progress=False, jobs=2)
    n = len(rec["controllers"]["scripted"]["per_goal"])
    assert played.read_text().split() == [str(i) for i in (0, 1, 2, *range(2, n))]
    for name in ("scripted", "noop"):
        assert rec["controllers"][name]["per_goal"] == \
            smoke[1]["a3_environments", "reach"]["controllers"][name]["per_goal"], name
    assert not (root / "results" / "smoke" / "progress" / "a3_environments-reach-s0").exists()


def test_the_smoke_run_logged_its_wall_time(smoke):
    study, records, out = smoke
    first = json.loads((out / "runner.json").read_text())["invocations"][0]
    rec = records.every
    assert first["jobs"] == 2 and set(first["runs"]) == set(rec)
    assert first["seconds"] >= max(r["wall_seconds"] for r in rec.values())


FACTOR = 3  # how far an estimate may be from what it estimates, either way (tests of bounded runs)
LATE = ("# %%\nimport pathlib as _pl, time as _t\nfrom mbold.core import context as _c\n"
        "_mark, _ensure = _pl.Path({mark!r}), _c.ensure_time\n"
        "def _late(needed, what):\n"
        "    if {trigger!r} in what and not _mark.exists():  # the time is spent here, on the first machine only\n"
        "        _mark.write_text(what)\n        _c.enter(deadline=_t.time() - 1)\n"
        "    _ensure(needed, what)\n"
        "_c.ensure_time = _late\n\n")


def _stopping_at(notebook, trigger: str, mark) -> None:
    """``notebook`` (a file) made to find its deadline passed at the first check whose
    words hold ``trigger``, once: as if the time of a bounded invocation were spent there."""
    text = notebook.read_text()
    cut = text.index("# %%", text.index('# %% tags=["parameters"]') + 5)
    notebook.write_text(text[:cut] + LATE.format(mark=str(mark), trigger=trigger) + text[cut:])


def _science(rec: dict) -> dict:
    """What a run computed: its record less the times and where and when it ran."""
    rec = json.loads(json.dumps(rec))
    for k in ("wall_seconds", "started", "finished", "seal", "machine", "commit", "code", "fingerprint", "inputs",
              "upstream", "resources", "goals_by_machine", "params_file"):
        rec.pop(k, None)
    drop = ("seconds", "machine", "fps", "ms_per", "trained_here")  # times, and which machine trained a model

    def clean(v):
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items() if not any(d in k for d in drop)}
        return [clean(x) for x in v] if isinstance(v, list) else v
    return clean(rec)


def test_three_bounded_invocations_on_three_machines_end_with_the_records_of_one_unbroken_run(smoke, root, tmp_path,
                                                                                               monkeypatch):
    """a1 and a2 of reach (seed 0), gone from a copy of the smoke results with the
    models they kept, made again as three bounded invocations, each on a "machine" of
    its own (an empty cache, a fresh copy of the results the last one left): the
    first stops in a1's training (its checkpoint kept in the results), the second
    finishes a1 and stops a2 after two goals, the third finishes a2 from the results'
    models and goals. Their records are the unbroken smoke run's; nothing finished was
    computed twice. What the runner estimated before each invocation (from the records
    committed in the checkout, and what the last invocation kept) is within ``FACTOR`` of
    what was left then, in time and in bytes written to that machine's cache."""
    from mbold.study import scheduler
    from mbold.study.machine import label, machine

    study, records, out = smoke
    picked, results = (["a3_environments", "a1_distance", "a2_mpc"], ["reach"], [0]), tmp_path / "committed"
    shutil.copytree(out, results / "smoke")
    shutil.copytree(out / "records", root / "results" / "smoke" / "records")  # as committed in the checkout
    for notebook in ("a1_distance", "a2_mpc"):
        (results / "smoke" / "records" / f"{notebook}-reach-s0.json").unlink()
        for m in records[notebook, "reach"]["models"]:
            for gone in (results / "smoke" / m["path"], (results / "smoke" / m["path"]).with_suffix(".json")):
                gone.unlink(missing_ok=True)
    _stopping_at(root / "notebooks" / "a1_distance.py", "updates 5 to 6", tmp_path / "a1-stopped")
    _stopping_at(root / "notebooks" / "a2_mpc.py", "goal 2 of", tmp_path / "a2-stopped")
    left, got, said, took, wrote = [], {}, [], [], []
    for n in range(3):
        monkeypatch.setenv("MBOLD_CACHE", str(tmp_path / f"cache-{n}"))
        fresh = tmp_path / f"machine-{n}"
        shutil.copytree(results, fresh)
        study = Study(root, results=fresh)
        t0 = time.time()
        got.update({r["notebook"]: r for r in study.run("smoke", *picked, progress=False, jobs=2, seconds=3600)})
        took.append(time.time() - t0)
        said.append(study.estimate)
        wrote.append(sum(f.stat().st_size for f in (tmp_path / f"cache-{n}").rglob("*") if f.is_file()))
        left.append([r.notebook for r in study.left])
        results = fresh
        if n == 0:
            assert list((fresh / "smoke" / "models" / "distances").glob("q-reach-*.checkpoint.pt"))
    assert left == [["a1_distance", "a2_mpc"], ["a2_mpc"], []]
    assert set(got) == {"a1_distance", "a2_mpc"}
    for n, est in enumerate(said):  # the time estimated against the time left then, the bytes against those written
        assert not est.unknown, est.unknown
        assert 1 / FACTOR < est.seconds / sum(took[n:]) < FACTOR, (n, est.seconds, took)
        assert 1 / FACTOR < est.disk / wrote[n] < FACTOR, (n, est.disk, wrote)
    for notebook, rec in got.items():
        assert _science(rec) == _science(records[notebook, "reach"]), notebook
    a2 = got["a2_mpc"]  # its goals, played over two invocations, each named by the machine that played it
    [(played_on, n)] = a2["goals_by_machine"].items()
    threads = int(scheduler._threads(2))  # what each of two workers computes with
    assert played_on == label({**machine(), "torch_threads": threads})
    assert n >= sum(len(r["per_goal"]) for r in a2["runs"].values())
    # the Q-distance trained once over two machines, the video model once: each kept, read by what came later
    assert [m["trained_here"] for m in got["a1_distance"]["models"]] == [True]
    assert {m["path"].split("/")[1]: m["trained_here"] for m in a2["models"]} == {"distances": False, "video": False}
    assert not list((results / "smoke" / "models").rglob("*.checkpoint.pt"))
    assert not (results / "smoke" / "progress" / "a2_mpc-reach-s0").exists()
    # each invocation's log names the run its bound stopped and how long it had run
    logged = json.loads((results / "smoke" / "runner.json").read_text())["invocations"][-3:]
    assert [sorted(i.get("stopped", {})) for i in logged] == [["a1_distance-reach-s0"], ["a2_mpc-reach-s0"], []]
    assert all(s > 0 for i in logged for s in i.get("stopped", {}).values())
    # and the machine and compute path its runs ran on (a local cluster: this machine)
    here = machine()
    assert {i["machine"] for i in logged} == {f"{here['cpu']} (cpu, {here['aten_capability']}, {here['auto_precision']})"}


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


def test_the_findings_page_renders_each_runs_sentences_as_its_notebook_printed_them(smoke):
    import sys

    from mbold.study.manifest import NOTEBOOK

    study, records, out = smoke
    sys.path.insert(0, str(ROOT / "docs"))
    try:
        import build
    finally:
        sys.path.remove(str(ROOT / "docs"))
    page = build.findings(out, "smoke")
    assert "not rendered" not in page
    sealed = {p.stem: json.loads(p.read_text()) for p in (out / "records").glob("*.json")}
    sayers = {name for name in study.parameters.notebooks("smoke") if NOTEBOOK[name].said}
    judged = {stem: r for stem, r in sealed.items() if r.get("notebook") in sayers}
    assert {r["notebook"] for r in judged.values()} == sayers
    verdicts = 0
    for stem, r in judged.items():
        assert "summary" not in r  # the sentences are the findings', rendered from the record
        cells = json.loads((out / "notebooks" / f"{stem}.ipynb").read_text())["cells"]
        printed = "".join("".join(o.get("text", "")) for c in cells for o in c.get("outputs", ()))
        said = NOTEBOOK[r["notebook"]].said(r["task"], r, {up.split("-")[0]: sealed[up] for up in r["upstream"]})
        assert said and all(s in printed for s in said), (stem, said, printed[-2000:])
        assert f"- **{r['notebook']}, {r['task']}, seed {r['seed']}**: " + " ".join(said) in page.splitlines()
        verdicts += sum(s.count('": ') for s in said)
    assert verdicts >= len(judged)  # every judged run's own verdicts, a2's on seed 0 only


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
    assert runs(planned) == runs(before) and len(runs(planned)) == len(runs(before)) > 40, planned
    order = [s.split()[1] for s in lines if s.startswith(("done", "todo"))]
    assert order.index("z_toy-reach-s0") > order.index("a3_environments-reach-s0")
