"""Records beside their earlier versions in git, goal by goal (mbold.report.history)."""
import json
import subprocess

from mbold.report import history


def goals(*hits):
    return [{"goal": g, "success": bool(h), "distance": 0.0} for g, h in enumerate(hits)]


def a2(runs, fingerprint):
    return {"notebook": "a2_mpc", "task": "push", "seed": 0, "fingerprint": fingerprint, "planner": {"execute": 6},
            "runs": runs, "ladder": {}}


def git(root, *args):
    subprocess.run(["git", "-C", str(root), *args], check=True, capture_output=True)


def test_a_record_is_compared_goal_by_goal_with_its_version_at_a_revision(tmp_path):
    records = tmp_path / "results" / "cpu" / "records"
    records.mkdir(parents=True)
    path = records / "a2_mpc-push-s0.json"
    # the older record names MBOLD's run by its replanning, and played 20 goals
    old = a2({"mbold (replan every 6)": {"success_rate": 0.5, "n_goals": 20, "per_goal": goals(*[1] * 10 + [0] * 10)}},
             "old")
    path.write_text(json.dumps(old))
    (records / "tables.json").write_text(json.dumps({"notebook": "tables", "fingerprint": "t"}))
    git(tmp_path, "init", "-q")
    git(tmp_path, "-c", "user.name=t", "-c", "user.email=t@t", "add", "-A")
    git(tmp_path, "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "old")
    # today's: 100 goals, of the first 20 the same outcome on 12 (8 successes lost)
    path.write_text(json.dumps(a2({"mbold": {"success_rate": 0.2, "n_goals": 100,
                                             "per_goal": goals(*[1] * 2 + [0] * 98)}}, "new")))
    frame = history.history(tmp_path / "results" / "cpu", "HEAD", root=tmp_path)
    assert len(frame) == 1
    row = frame.iloc[0]
    assert (row["run"], row["method"], row["goals"], row["same outcome"]) == ("a2_mpc-push-s0", "MBOLD", 20, 12)
    assert (row["then"], row["now"]) == (0.5, 0.1)
    assert row["now - then"].startswith("-0.40") and row["p"] < 0.01 and row["beyond the interval"] == "yes"
    # a record the revision holds unchanged, or does not hold, is not compared
    git(tmp_path, "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qam", "new")
    assert history.history(tmp_path / "results" / "cpu", "HEAD", root=tmp_path).empty
    assert history.history(tmp_path / "results" / "cpu", "HEAD~1", root=tmp_path).iloc[0]["goals"] == 20
    (records / "b3_gcbc-push-s0.json").write_text(json.dumps({"notebook": "b3_gcbc", "task": "push", "seed": 0}))
    assert len(history.history(tmp_path / "results" / "cpu", "HEAD~1", root=tmp_path)) == 1
