"""The whole smoke preset run once through the runner, as `make smoke` runs it, and
what its records, notebooks and a run stopped part way show (what its records give
when replayed, requalified or run again bounded, and read by a derived preset:
``test_smoke_replays.py``, ``test_smoke_bounded.py``, ``test_smoke_scale.py``)."""
import ast
import json
import os
import shutil

import pytest

from mbold.study.runner import ROOT, Study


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


BASELINES = ("b1_rig", "b2_dreamer", "b3_gcbc", "b4_sorb", "c1_vae_distance", "c2_temporal_distance", "c3_q_policy")


def test_baseline_and_ablation_notebooks_under_smoke_preset(smoke):
    study, records, out = smoke
    # the smoke preset runs these on reaching alone (params/smoke): none of them takes a path of its own per task
    assert {(nb, task) for nb, task in records if nb in BASELINES} == {(nb, "reach") for nb in BASELINES}
    for task in ("reach",):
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
    rig = main.split("| RIG |")[1].split("\n")[0]
    assert rig.count("(1 x 4)") == 1 and rig.endswith(" | — | — |")  # RIG: one seed, on reaching alone (params/smoke)
    claims = {c["the paper says"]: c for c in rec["claims"]}
    vf = claims["push: MBOLD beats Visual Foresight"]
    assert "(2 x 4)" in vf["ours"] and vf["verdict"] in ("holds", "does not hold", "inconclusive")
    assert "(2 x 2)" in claims["CQL raises door-sliding success (paper: 41% without, 58% with)"]["ours"]
    assert "(1 x 2)" in claims["door: replanning every 6 steps slightly better than every 13"]["ours"]
    assert "| RIG |" in main and "| SoRB |" in main and "| Dreamer |" in main
    assert "| Dreamer, end-effector reward |" in main
    assert any(c["the paper says"].startswith("CQL raises") for c in rec["claims"])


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


def test_up_to_date_runs_are_skipped(smoke, capsys, tmp_path):
    out = smoke[2]
    shutil.copytree(out, tmp_path / "results" / "smoke")  # the session's study is read by other files' tests
    study = Study(results=tmp_path / "results")
    assert study.run("smoke", ["a3_environments"], progress=False) == []
    capsys.readouterr()
    assert study.run("smoke", progress=False) == []  # the tables too: nothing changed
    [said] = capsys.readouterr().out.splitlines()  # one line, naming how to check the results and remake them
    assert said.startswith("preset smoke: all 31 runs are up to date") and "mbold verify --preset smoke" in said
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
