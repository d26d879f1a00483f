"""The tables on hand-made records: missing is missing, means and stds are right."""
import numpy as np
import pytest

from mbold.report import tables
from mbold.study import budget


def rec(notebook, task, seed, **fields):
    return {"notebook": notebook, "task": task, "seed": seed, **fields}


def vf(task, seed, rate, n=30):
    return rec("b5_visual_foresight", task, seed, success_rate=rate, n_goals=n)


def a2(task, seed, rate, rate13, n=30):
    return rec("a2_mpc", task, seed, planner={"execute": 6},
               runs={"mbold": {"execute": 6, "success_rate": rate, "n_goals": n},
                     "replan_13": {"execute": 13, "success_rate": rate13, "n_goals": n}},
               ladder={})


def test_means_and_stds_over_seeds():
    recs = [a2("reach", 0, 0.5, 0.4), a2("reach", 1, 0.7, 0.4), a2("reach", 2, 0.9, 0.4), vf("reach", 0, 0.2)]
    t = tables.success_table(tables.outcomes(recs))
    assert t.loc["MBOLD", ("reach", "mean")] == pytest.approx(0.7)
    assert t.loc["MBOLD", ("reach", "std")] == pytest.approx(0.2)  # sample std of 0.5, 0.7, 0.9
    assert t.loc["MBOLD", ("reach", "seeds")] == 3 and t.loc["MBOLD", ("reach", "goals")] == 30
    assert t.loc["MBOLD, replan every 13", ("reach", "std")] == 0.0
    assert np.isnan(t.loc["Visual Foresight", ("reach", "std")])  # one seed: no spread
    assert list(t.index[:2]) == ["MBOLD", "Visual Foresight"]  # main methods first
    # three seeds of the same 30 goals: the bootstrap over goals of each goal's mean (the records' rates
    # stand for the first goals reached: 15 goals in 3 seeds, 6 in 2, 6 in 1), a little narrower than
    # one seed's Wilson at 0.7 ([0.52, 0.83]): the goals, not the 90 goal-seed pairs, are the draws
    low, high = t.loc["MBOLD", ("reach", "low")], t.loc["MBOLD", ("reach", "high")]
    assert 0.55 < low < 0.6 and 0.8 < high < 0.85 and high - low < 0.31
    assert tables.markdown(t).splitlines()[2].startswith("| MBOLD | 0.70 ± 0.20 [0.58, 0.82] (3 x 30) |")


def test_the_interval_over_seeds_resamples_the_goals_the_seeds_share():
    from mbold.analysis import stats

    rng = np.random.default_rng(3)
    hits = [rng.random(40) < p for p in (0.3, 0.5, 0.7)]  # three seeds, each its own goals reached
    recs = [rec("b3_gcbc", "push", s, success_rate=float(h.mean()), n_goals=40,
                per_goal=[{"goal": g, "success": bool(x), "distance": 0.0} for g, x in enumerate(h)])
            for s, h in enumerate(hits)]
    t = tables.success_table(tables.outcomes(recs))
    want = stats.rate([h.astype(int).tolist() for h in hits])
    assert (t.loc["GCBC", ("push", "low")], t.loc["GCBC", ("push", "high")]) == (want["low"], want["high"])
    # the same counts with every seed's successes on the same goals: each goal all or nothing, a wider interval
    nested = tables.success_table(tables.outcomes([{**r, "per_goal": None} for r in recs]))
    assert nested.loc["GCBC", ("push", "high")] - nested.loc["GCBC", ("push", "low")] > want["high"] - want["low"]


def test_a_method_missing_a_task_is_missing_not_zero():
    recs = [a2("reach", 0, 0.5, 0.4), a2("push", 0, 0.0, 0.0), vf("reach", 0, 0.2)]
    t = tables.success_table(tables.outcomes(recs))
    assert np.isnan(t.loc["Visual Foresight", ("push", "mean")])
    assert t.loc["MBOLD", ("push", "mean")] == 0.0  # a real 0 stays 0
    assert np.isnan(t.loc["MBOLD", ("door", "mean")])  # no task run at all
    md = tables.markdown(t)
    row = next(line for line in md.splitlines() if line.startswith("| Visual Foresight"))
    assert row == "| Visual Foresight | 0.20 [0.10, 0.37] (1 x 30) | — | — |"  # Wilson's interval of 6 in 30
    assert "| MBOLD | 0.50 [0.33, 0.67] (1 x 30) | 0.00 [0.00, 0.11] (1 x 30) | — |" in md


def test_every_notebook_record_kind_is_read():
    recs = [
        rec("a3_environments", "door", 0, controllers={"noop": {"success_rate": 0.0, "n_goals": 100},
                                                       "scripted": {"success_rate": 0.93, "n_goals": 100}}),
        rec("b3_gcbc", "door", 0, success_rate=0.1, n_goals=100),
        rec("c1_vae_distance", "door", 0, success_rate=0.2, n_goals=30),
        rec("c2_temporal_distance", "door", 0, success_rate=0.3, n_goals=30),
        rec("c3_q_policy", "door", 0, runs={"q_policy": {"success_rate": 0.05, "n_goals": 100},
                                            "mbold_actor": {"success_rate": 0.0, "n_goals": 100}}),
        rec("a1_ablations", "door", 0, runs={"no_cql": {"success_rate": 0.4, "n_goals": 30},
                                             "rewards_0_1": {"success_rate": 0.5, "n_goals": 30}}),
    ]
    df = tables.outcomes(recs)
    assert set(df["method"]) == {"no-op", "scripted (true state)", "GCBC", "VAE distance",
                                 "temporal distance regression", "Q-function policy", "MBOLD's actor as policy",
                                 "MBOLD without CQL", "MBOLD, rewards (0, 1)"}
    assert df.set_index("method").loc["MBOLD without CQL", "success_rate"] == 0.4


def test_frame_markdown():
    import pandas as pd

    f = pd.DataFrame({"a": [0.12345, float("nan")], "b": ["x", "y"]}, index=pd.Index(["r1", "r2"], name="row"))
    assert tables.frame_markdown(f) == "| row | a | b |\n|---|---|---|\n| r1 | 0.123 | x |\n| r2 | — | y |\n"


def test_learning_curves_of_every_kind_of_record():
    c = {"metric": "critic/bellman", "update": [50, 100], "value": [2.0, 1.0]}
    recs = [rec("a1_distance", "door", 0, learning_curve=c),
            rec("a2_mpc", "door", 0, video={"learning_curve": {**c, "metric": "video/l1"}}),
            rec("a1_ablations", "door", 0, runs={"no_cql": {"learning_curve": c}}),
            rec("b5_visual_foresight", "door", 0, success_rate=0.1, n_goals=30)]
    lc = tables.learning_curves(recs)
    assert set(lc["model"]) == {"MBOLD Q-distance", "video model", "Q-distance, no_cql"}
    assert len(lc) == 6 and lc[lc["model"] == "video model"]["metric"].tolist() == ["video/l1"] * 2


def test_wall_times_sum_seeds_and_total_rows_and_columns():
    recs = [rec("a2_mpc", "reach", 0, wall_seconds=600), rec("a2_mpc", "reach", 1, wall_seconds=300),
            rec("a1_distance", "push", 0, wall_seconds=120), {"notebook": "tables", "wall_seconds": 6}]
    t = tables.wall_times(recs, order=["a1_distance", "a2_mpc", "tables"])
    assert list(t.index) == ["a1_distance", "a2_mpc", "tables", "total"]
    assert list(t.columns) == ["reach", "push", "all", "total"]
    assert t.loc["a2_mpc", "reach"] == 15.0 and np.isnan(t.loc["a2_mpc", "push"])
    assert t.loc["total", "total"] == pytest.approx(17.1)


def test_runner_time_sums_every_invocation_interrupted_ones_included():
    log = {"invocations": [{"jobs": 2, "seconds": 3000.0, "runs": {"a": 10.0, "b": 20.0}},
                           {"jobs": 2, "seconds": 600.0, "runs": {}},  # interrupted before a run finished
                           {"jobs": 1, "seconds": 1200.0, "runs": {"c": 5.0}}]}
    assert tables.runner_time(log) == {"minutes": 80.0, "invocations": 3, "jobs": [1, 2], "runs": 3,
                                       "superseded": {"minutes": 0.0, "invocations": 0}}


def test_the_study_time_is_of_the_invocations_that_made_todays_records():
    """Run a stopped in the first invocation and finished in the third; b finished in the
    first and made again in the fourth: today's records are of invocations 1, 3 and 4; the
    second (which finished only c, a run with no record now) is superseded."""
    log = {"invocations": [{"jobs": 2, "seconds": 600.0, "runs": {"b": 10.0}, "stopped": {"a": 500.0}},
                           {"jobs": 2, "seconds": 300.0, "runs": {"c": 5.0}},
                           {"jobs": 2, "seconds": 1200.0, "runs": {"a": 900.0}},
                           {"jobs": 1, "seconds": 60.0, "runs": {"b": 50.0}}]}
    records = [{"notebook": "a"}, {"notebook": "b"}]
    assert tables.runner_time(log, records) == {"minutes": 31.0, "invocations": 3, "jobs": [1, 2], "runs": 3,
                                                "superseded": {"minutes": 5.0, "invocations": 1}}


def test_mbold_and_its_replanning_ablation_are_read_by_their_keys_whatever_their_order():
    r = a2("push", 0, 0.1, 0.3)
    r["runs"] = dict(reversed(list(r["runs"].items())))  # records keep their keys sorted
    df = tables.outcomes([r]).set_index("method")
    assert df.loc["MBOLD", "success_rate"] == 0.1 and df.loc["MBOLD, replan every 13", "success_rate"] == 0.3


def test_the_ladder_joins_a2_and_b5_on_the_same_goals():
    goals = lambda *ok: [{"goal": i, "success": bool(x)} for i, x in enumerate(ok)]  # noqa: E731
    ladder = {"goals": 2, "simulator_true_cost": {"success_rate": 1.0, "n_goals": 2},
              "simulator_learned_distance": {"success_rate": 0.5, "n_goals": 2},
              "video_learned_distance": {"success_rate": 0.5, "n_goals": 2},
              "simulator_pixel_cost": {"success_rate": 0.0, "n_goals": 2}}
    a2rec = rec("a2_mpc", "push", 0, planner={"execute": 6}, ladder=ladder,
                runs={"mbold": {"execute": 6, "success_rate": 0.25, "n_goals": 4,
                                                 "per_goal": goals(1, 0, 0, 0)}})
    b5rec = rec("b5_visual_foresight", "push", 0, success_rate=0.5, n_goals=4, per_goal=goals(0, 0, 1, 1))
    t = tables.ladder_table([a2rec, b5rec])
    assert t[("push", "mean")].tolist() == [1.0, 0.5, 0.5, 0.0, 0.0]  # (iii) and (iv) on the first 2 goals only
    assert t.loc[tables.LADDER[4], ("push", "high")] == pytest.approx(0.658, abs=1e-3)  # Wilson's, 0 of 2
    del a2rec["ladder"]["simulator_pixel_cost"]  # a record from before rung (v)
    assert tables.ladder_table([a2rec, b5rec]).index[-1] == tables.LADDER[3]  # no row (v)


def test_every_method_of_a_task_is_scored_on_the_same_goals():
    goals = lambda hits: [{"goal": i, "success": h, "distance": 0.0} for i, h in enumerate(hits)]  # noqa: E731
    gcbc = rec("b3_gcbc", "push", 0, success_rate=0.4, n_goals=5, per_goal=goals([1, 0, 0, 1, 1]))
    recs = [a2("push", 0, 0.5, 0.5, n=2), gcbc, vf("reach", 0, 0.2, n=100)]
    recs[0]["ladder"] = {"simulator_true_cost": {"success_rate": 1.0, "n_goals": 1},
                         "simulator_learned_distance": {"success_rate": 0.0, "n_goals": 1}}
    df = tables.on_common_goals(tables.outcomes(recs))
    ceiling = df.set_index("method").loc["true simulator, true-state cost (the planner's ceiling)"]
    assert ceiling["n_goals"] == 1 and ceiling["success_rate"] == 1.0  # a diagnostic keeps its goals
    row = df.set_index(["method", "task"]).loc[("GCBC", "push")]
    assert row["n_goals"] == 2 and row["success_rate"] == 0.5  # goals 0 and 1 only
    assert df.set_index(["method", "task"]).loc[("Visual Foresight", "reach"), "n_goals"] == 100  # its own task
    assert tables.outcomes(recs).set_index("method").loc["GCBC", "success_rate"] == 0.4  # all goals untouched
    del gcbc["per_goal"]
    with pytest.raises(ValueError, match="GCBC on push .*5 goals without the per-goal outcomes of the first 2"):
        tables.on_common_goals(tables.outcomes(recs))


def test_an_ablation_on_fewer_goals_keeps_them_and_the_main_methods_keep_theirs():
    goals = lambda hits: [{"goal": i, "success": h} for i, h in enumerate(hits)]  # noqa: E731
    mbold = a2("door", 0, 0.5, 0.0, n=4)
    mbold["runs"]["mbold"]["per_goal"] = goals([1, 0, 1, 0])
    mbold["runs"]["replan_13"].update(n_goals=2, per_goal=goals([0, 0]))
    gcbc = rec("b3_gcbc", "door", 0, success_rate=0.25, n_goals=4, per_goal=goals([0, 0, 0, 1]))
    df = tables.on_common_goals(tables.outcomes([mbold, gcbc])).set_index("method")
    assert df.loc["MBOLD", "n_goals"] == df.loc["GCBC", "n_goals"] == 4
    assert df.loc["MBOLD, replan every 13", "n_goals"] == 2
    versus = tables.versus(tables.outcomes([mbold, gcbc]), "MBOLD", ["MBOLD", "GCBC"], ["door"])
    assert list(versus["method"]) == ["GCBC"] and versus["the paper says"][0] == "MBOLD beats GCBC"
    assert versus["difference"][0].startswith("+0.25 [") and "(1 x 4)" in versus["ours"][0]
    assert versus["verdict"][0] == "inconclusive"  # 2 goals only MBOLD reached, 1 only GCBC


def test_the_tables_refuse_a_record_edited_after_its_run_wrote_it(tmp_path):
    from fakes import runner_writes
    from mbold.study.records import read_record, read_records

    path = tmp_path / "records" / "a2_mpc-reach-s0.json"
    path.parent.mkdir()
    runner_writes(path, notebook="a2_mpc", task="reach", seed=0, success_rate=0.5)
    assert read_records(tmp_path)[0]["success_rate"] == 0.5
    path.write_text(path.read_text().replace('"success_rate": 0.5', '"success_rate": 0.95'))
    with pytest.raises(ValueError, match="a2_mpc-reach-s0.json: the record was changed after its run wrote it"):
        read_records(tmp_path)
    with pytest.raises(ValueError, match="changed after its run wrote it"):
        read_record(tmp_path, "a2_mpc", "reach", 0)


@pytest.mark.parametrize("text, message", [("not json {", "not a record .*Expecting value"),
                                           ("[1, 2]", r"not a record \(a list, not a mapping\)")])
def test_a_stray_file_among_the_records_is_named(tmp_path, text, message):
    from fakes import runner_writes
    from mbold.study.records import read_records

    (tmp_path / "records").mkdir()
    runner_writes(tmp_path / "records" / "a2_mpc-reach-s0.json", notebook="a2_mpc", task="reach", seed=0,
                  success_rate=0.5)
    (tmp_path / "records" / "notes.json").write_text(text)
    with pytest.raises(ValueError, match=rf"records/notes\.json: {message}"):
        read_records(tmp_path)


def test_the_projection_scales_each_learner_and_the_rest_to_the_base_preset():
    from mbold.study.session import ROOT

    def learner(config, rate, seconds):
        return {"learner": config, "config": config, "count": "iterations", "updates": 6, "seconds": seconds,
                "seconds_per_update": rate, "parameters": 10, "trained_here": True}

    def run(notebook, wall, learners, host=100.0):
        return rec(notebook, "reach", 0, preset="paper-dry", wall_seconds=wall,
                   resources={"learners": learners, "peak_host_mb": host, "peak_device_mb": None})

    a1 = run("a1_distance", 10.0, [learner("QConfig", 0.5, 3.0)])
    a2 = run("a2_mpc", 100.0, [learner("VideoConfig", 2.0, 12.0)], host=900.0)
    a2["seconds_per_plan"] = 9.0
    a2["runs"] = {"mbold": {"seconds": 50.0}, "replan_13": {"seconds": 30.0}}
    b4 = run("b4_sorb", 70.0, [learner("SoRBConfig", 0.25, 1.5)])
    b4.update(eval_seconds=8.0, graph={"distance_seconds": 60.0, "pairs_scored": 1000 ** 2})
    loaded = {**learner("QConfig", 0.5, 3.0), "trained_here": False}  # trained in a1's run, not counted again
    a2["resources"]["learners"].append(loaded)
    per_learner, per_nb = tables.projection([a1, a2, b4], ROOT, "paper-dry")
    assert per_learner["paper updates"].tolist()[:2] == [93_750, 110_000]  # Table 2; the reference notes
    hours = per_nb.set_index("notebook")["paper hours"]
    # a1: 15 paper runs (3 tasks x 5 seeds) of 93,750 updates x 0.5 s and 7 s of the rest, not planned
    assert hours["a1_distance"] == pytest.approx(15 * (93_750 * 0.5 + 7.0) / 3600)
    # a2: one video model per task; its planners' 80 s scaled by 100 goals against 1, the other 8 s as they were
    assert hours["a2_mpc"] == pytest.approx((3 * 110_000 * 2.0 + 15 * (80.0 * 100 + 8.0)) / 3600)
    # b4: its graph of 2,000 frames scores 4x the pairs of the dry run's 1,000
    b4_updates = per_learner["paper updates"].iloc[2]
    assert hours["b4_sorb"] == pytest.approx(15 * (b4_updates * 0.25 + 8.0 * 100 + 60.0 * 4 + 0.5) / 3600)
    assert hours["total"] == pytest.approx(hours["a1_distance"] + hours["a2_mpc"] + hours["b4_sorb"])
    per_plan = per_nb.set_index("notebook")["s per plan"]
    assert per_plan["a2_mpc"] == 9.0 and per_plan[["a1_distance", "total"]].isna().all()
    assert per_nb.set_index("notebook").loc["total", "peak host MB"] == 900.0
    with pytest.raises(ValueError, match="preset 'paper' derives from no other preset"):
        tables.projection([a1], ROOT, "paper")


def test_the_projection_names_every_machine_its_records_ran_on():
    amd = {"device": "cpu", "cpu": "AMD EPYC", "torch_threads": 1}
    one = [rec("a1_distance", t, 0, machine=amd) for t in ("reach", "push")]
    assert tables.machines(one) == "cpu (AMD EPYC, 1 thread)"
    mixed = one + [rec("a2_mpc", "reach", 0, machine={**amd, "torch_threads": 2})]
    assert tables.machines(mixed) == "cpu (AMD EPYC, 1 thread) for 2 records; cpu (AMD EPYC, 2 threads) for 1 record"


def test_the_tables_name_the_machines_that_played_each_runs_goals():
    a, b = "AMD EPYC (cpu, AVX512, bfloat16, 1 thread)", "Intel Xeon (cpu, AMX, bfloat16, 1 thread)"
    stopped_and_continued = rec("a2_mpc", "reach", 0, goals_by_machine={a: 40, b: 62})
    unbroken = rec("a2_mpc", "push", 0, goals_by_machine={a: 102})
    assert tables.goals_played_on([stopped_and_continued, unbroken]) == f"{a}: 142 goals; {b}: 62 goals"
    assert tables.goals_played_on([rec("a1_distance", "reach", 0)]) == ""


def test_a_runs_time_on_the_test_goals_is_the_one_its_record_names():
    assert budget.evaluation_seconds({"eval_seconds": 3.0, "runs": {"q": {"seconds": 9.0}}}) == 3.0
    assert budget.evaluation_seconds({"runs": {"every 6": {"seconds": 2.0}, "every 13": {"seconds": 3.0}}}) == 5.0
    assert budget.evaluation_seconds({"seconds": 4.0, "seconds_per_plan": 1.0}) == 4.0  # b5, c1, c2
    assert budget.evaluation_seconds({"wall_seconds": 4.0}) == 0.0


def test_a_runs_time_is_every_part_of_it_since_its_previous_finish_on_the_machine_each_part_ran_on():
    amd, intel = "AMD EPYC (cpu, AVX2, float32)", "Intel Xeon (cpu, AVX512, bfloat16)"
    log = {"invocations": [
        {"cores": 2, "jobs": 1, "runs": {"a2_mpc-push-s0": 100.0}},  # an older record of it, remade below
        {"cores": 2, "jobs": 2, "runs": {"a1_distance-push-s0": 360.0}, "stopped": {"a2_mpc-push-s0": 3600.0}},
        {"cores": 2, "jobs": 2, "machine": amd, "runs": {"a2_mpc-push-s0": 1800.0},
         "stopped": {"a2_mpc-door-s0": 720.0}},
    ]}
    records = [{"notebook": "a1_distance", "task": "push", "seed": 0, "machine": {
                    "cpu": "Intel Xeon", "device": "cpu", "aten_capability": "AVX512", "auto_precision": "bfloat16"}},
               {"notebook": "a2_mpc", "task": "push", "seed": 0}]
    t = tables.run_times(log, records, order=["a1_distance", "a2_mpc"])
    got = {(r["notebook"], r["machine"]): (r["runs"], round(r["hours"], 3), round(r["core-hours"], 3))
           for r in t.to_dict("records")}
    assert got == {
        ("a1_distance", intel): (1, 0.1, 0.1),  # its invocation names no machine: its record's
        ("a2_mpc", tables.UNNAMED): (1, 1.0, 1.0),  # stopped where no machine is named, then finished on the AMD
        ("a2_mpc", amd): (1, 0.5, 0.5),
        ("a2_mpc (unfinished)", amd): (1, 0.2, 0.2),
        ("total", intel): (1, 0.1, 0.1), ("total", tables.UNNAMED): (1, 1.0, 1.0),
        ("total", amd): (2, 0.7, 0.7)}
    # one job on two cores: two core-hours an hour
    one = tables.run_times({"invocations": [{"cores": 2, "jobs": 1, "runs": {"a2_mpc-push-s0": 3600.0}}]}, records)
    assert one["core-hours"].tolist() == [2.0, 2.0]
    assert tables.run_times({"invocations": []}, records).empty


def _rows(successes, path="cpu, AVX512, bfloat16, 1 thread"):
    return [{"goal": i, "success": bool(s), "distance": 0.0, "machine": f"AMD EPYC ({path})"}
            for i, s in enumerate(successes)]


def scale_rec(seed, ceiling, base_ii, ours_ii, base_iii, ours_iii, along=None, base_iii_path=None):
    return rec("a1_scale", "push", seed,
               rungs={"simulator_learned_distance": {"per_goal": _rows(ours_ii)},
                      "video_learned_distance": {"per_goal": _rows(ours_iii)}},
               base_rungs={"simulator_true_cost": {"per_goal": _rows(ceiling)},
                           "simulator_learned_distance": {"per_goal": _rows(base_ii)},
                           "video_learned_distance": {"per_goal": _rows(base_iii, *filter(None, [base_iii_path]))}},
               along_training=along or {},
               distances={"ours": {"iterations": 100, "episodes": 50, "spearman": 0.6},
                          "base": {"iterations": 10, "episodes": 20, "spearman": 0.5}})


def test_the_scale_table_pairs_each_rung_on_the_same_goals_and_seeds_and_says_the_share_recovered():
    """Two seeds of 8 goals: the base distance loses 4 goals a seed to the ceiling with the true
    simulator, this preset's recovers 2 of them (half), and one more with the video model; each
    rung on the goals all of a seed's rungs have (seed 1's base video rung ran 6, on another
    compute path than this preset's)."""
    ceiling, base_ii, ours_ii = [1] * 8, [1, 1, 1, 1, 0, 0, 0, 0], [1, 1, 1, 1, 1, 1, 0, 0]
    records = [scale_rec(0, ceiling, base_ii, ours_ii, [1, 0, 0, 0, 0, 0, 0, 0], [1, 1, 0, 0, 0, 0, 0, 0],
                         along={"5": {"per_goal": _rows(base_ii), "spearman": 0.55}}),
               scale_rec(1, ceiling, base_ii, ours_ii, [1, 0, 0, 0, 0, 0], [1, 1, 0, 0, 0, 0, 0, 0],
                         base_iii_path="cpu, AVX2, float32, 1 thread")]
    t = tables.scale_table(records).set_index("rung")
    assert list(t.index) == list(tables.SCALE_RUNGS.values()) and set(t["seeds"]) == {2}
    ii, iii = t.loc[tables.SCALE_RUNGS["simulator_learned_distance"]], t.loc[tables.SCALE_RUNGS["video_learned_distance"]]
    # each goal counts with its mean over the seeds that planned it: goals 6 and 7 are seed 0's alone
    assert (ii["base rate"], ii["this rate"], ii["this - base"]) == pytest.approx((4 / 8, 6 / 8, 2 / 8))
    assert ii["share recovered"] == pytest.approx(0.5) and ii["share low"] <= 0.5 <= ii["share high"] <= 1
    assert (iii["base rate"], iii["this - base"], iii["goals"]) == (pytest.approx(1 / 8), pytest.approx(1 / 8), 6)
    assert np.isnan(t.loc[tables.SCALE_RUNGS["simulator_true_cost"], "this - base"])
    assert (ii["goals on two paths"], iii["goals on two paths"]) == (0, 6)
    along = tables.scale_along_training(records)
    assert list(zip(along["update"], along["episodes"], along["spearman"])) == [(5, 50, 0.55), (100, 50, 0.6),
                                                                                (10, 20, 0.5)]
    assert list(along["rate"]) == [0.5, 0.75, 0.5]


def test_a_success_table_of_no_rows_is_empty_with_a_column_per_task():
    """A preset that runs none of the main methods (paper-distance) gets empty main tables."""
    import pandas as pd

    t = tables.success_table(pd.DataFrame(columns=["method", "task", "seed", "success_rate", "n_goals", "group"]))
    assert t.empty and list(dict.fromkeys(c for c, _ in t.columns)) == ["reach", "push", "door"]
    assert tables.markdown(t) == "| method | reach | push | door |\n|---|---|---|---|\n"
