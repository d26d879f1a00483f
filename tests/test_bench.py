"""The benchmark scripts' tables, on hand-made records whose cells are known."""
from mbold.report import bench
from mbold.analysis import compare


def candidate(name, per_goal, iterations, overrides, val_l1):
    return {"task": "push", "candidate": name, "overrides": overrides, "config": {"iterations": iterations},
            "per_goal": per_goal, "n_goals": len(per_goal),
            "ranking": {"learned distance": {"mean_spearman": 0.5, "best_in_top_rate": 0.25, "starts": 8}},
            "psnr": [30.0, 24.04], "psnr_copy": [25.0, 19.0], "validation_curve": {"l1": val_l1},
            "train_seconds": 1830.0, "seconds_per_plan": 3.126,
            "visual_foresight": {"per_goal": [True] * 9 + [False] * 11}}


def test_video_candidates_table_gives_each_rate_its_interval_and_the_paired_difference():
    base = candidate("preset", [True] * 8 + [False] * 12, 4500, {}, [0.02, 0.0131])
    longer = candidate("k200-9000", [True] * 14 + [False] * 6, 9000, {"sampling_k": 200.0, "iterations": 9000}, [])
    longer["against_first"] = compare.paired([{"success": s} for s in longer["per_goal"]],
                                             [{"success": s} for s in base["per_goal"]])
    wired = candidate("actions", [True] * 8 + [False] * 12, 4500, {"actions_at": "every_layer"}, [0.0125])
    table = bench.video_candidates_table({"machine": {"cpu": "Some CPU", "cores": 2}, "rows": [longer, base, wired]})
    lines = table.splitlines()
    assert lines[0].startswith("Measured on Some CPU (2 cores")
    first, second, third = lines[4:7]  # the preset's row first, then by update count
    assert first.startswith("| push | preset (the preset's) | 0.40 [0.22, 0.61] (20) | — | 0.45 [0.26, 0.66] | — | "
                            "0.50 | 25% of 8 | 24.0 (19.0) | 0.0131 | 30 | 3.13 |")
    assert "k200-9000 (sampling_k 200, iterations 9000) | 0.70 [0.48, 0.85] (20) | +0.30 [" in third
    assert "| — | 30 | 3.13 |" in third  # no validation curve: a dash, not a dropped row
    assert "| push | actions (actions_at every_layer) | 0.40 [0.22, 0.61] (20) |" in second  # a choice by name


def test_planning_audit_table_reads_the_audit_by_iteration_step_and_outcome():
    def means(rate):
        return {"calls": 4, "mean_spearman": 0.6, "best_in_top_rate": rate, "median_rank": 12.0, "mean_regret": 0.1}

    row = {"task": "door", "per_goal": [{"success": s} for s in [True] * 4 + [False] * 16], "n_goals": 20,
           "top": 10, "samples": 200, "all": means(0.3),
           "by_iteration": {"0": means(0.2), "1": means(0.3), "2": means(0.4)},
           "by_step": {"1": means(0.5), "7": means(0.25), "25": means(0.125)},
           "by_outcome": {"reached": means(0.75), "missed": {"calls": 0}}}
    table = bench.planning_audit_table({"machine": {"cpu": "Some CPU", "cores": 2}, "rows": [row]})
    lines = table.splitlines()
    assert "by step 1 / 7 / 25 |" in lines[2] and "median rank of 200, iteration 1 / 2 / 3" in lines[2]
    assert lines[4] == ("| door | 0.20 [0.08, 0.42] (20) | 4 | 0.60 / 0.60 / 0.60 | 20% / 30% / 40% | 12 / 12 / 12 | "
                        "50% / 25% / 12% | 75% / — |")
