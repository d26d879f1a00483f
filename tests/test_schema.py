"""Each notebook's record against its schema (its declaration's ``record``, built of
mbold/study/schema.py's blocks)."""
import pytest

from mbold.study import schema
from mbold.study.manifest import NOTEBOOK


def rows(*hits):
    return [{"goal": i, "success": bool(h), "distance": 0.1} for i, h in enumerate(hits)]


def outcome(*hits):
    return {"success_rate": sum(hits) / len(hits), "n_goals": len(hits), "mean_final_distance": 0.1,
            "per_goal": rows(*hits)}


def b3_record(**changes):
    rec = {**outcome(1, 0), "config": {}, "train_seconds": 1.0, "eval_seconds": 2, "learning_curve": {},
           "action_error": {}, "figures": [], "resources": {}, "models": []}
    return {**rec, **changes}


def test_every_notebook_has_a_schema_and_every_outcome_a_place_in_it():
    for name, nb in NOTEBOOK.items():
        assert nb.record, f"{name}: its declaration names no record"
        for method, (path, _) in nb.outcomes.items():
            top = path.split(".")[0]
            assert path == "" or top in nb.record, f"{name}: {method} lies at {path}, not in its schema"


def test_a_record_as_its_notebook_writes_it_passes():
    schema.check("b3_gcbc", b3_record())
    schema.check("b3_gcbc", b3_record(success_rate_every_box=0.5))  # pushing's
    schema.check("a2_mpc", {"success_rate": 0.5, "n_goals": 2, "mean_final_distance": 0.1, "seconds_per_plan": 3.0,
                            "planner": {}, "runs": {"mbold": outcome(1, 0)}, "ladder": {}, "video": {},
                            "distance_record": "a1_distance-reach-s0", "figures": [],
                            "resources": {}, "models": []})  # no replanning ablation, no ladder: a seed without diagnostics


@pytest.mark.parametrize("changes, says", [
    ({"action_error": None}, "'action_error' is a NoneType, not dict"),
    ({"summary": "GCBC reaches 50%."}, "'summary' is not in the schema"),  # the sentences are findings', not a run's
    ({"n_goals": 2.0}, "'n_goals' is a float, not int"),
    ({"n_goals": True}, "'n_goals' is a bool, not int"),
    ({"success": 0.5}, "'success' is not in the schema"),
    ({"per_goal": [{"goal": 0, "success": 1}]}, r"the record \(GCBC\): per_goal\[0\] has no boolean 'success'"),
    ({"per_goal": [{"success": True}]}, r"per_goal\[0\] has no integer 'goal'"),
])
def test_a_wrong_value_or_key_is_named(changes, says):
    with pytest.raises(schema.RecordError, match=says):
        schema.check("b3_gcbc", b3_record(**changes))


def test_missing_keys_and_a_wrong_outcome_deep_in_the_record_are_named():
    rec = b3_record()
    del rec["config"], rec["figures"]
    with pytest.raises(schema.RecordError, match="b3_gcbc's record .*'config' is missing; 'figures' is missing"):
        schema.check("b3_gcbc", rec)
    a2 = {"success_rate": 0.5, "n_goals": 2, "mean_final_distance": 0.1, "seconds_per_plan": 3.0, "planner": {},
          "runs": {"mbold": outcome(1, 0), "replan_13": {"n_goals": 2}}, "ladder": {}, "video": {},
          "distance_record": "", "figures": [], "resources": {}, "models": []}
    with pytest.raises(schema.RecordError, match=r"runs.replan_13 \(MBOLD, replan every 13\): 'success_rate' is missing"):
        schema.check("a2_mpc", a2)


def test_an_a2_record_of_older_code_is_read_with_todays_keys():
    old = {"notebook": "a2_mpc", "planner": {"execute": 6},
           "runs": {"mbold (replan every 13)": {"execute": 13}, "mbold (replan every 6)": {"execute": 6}}}
    assert schema.today(old)["runs"] == {"replan_13": {"execute": 13}, "mbold": {"execute": 6}}
    new = {"notebook": "a2_mpc", "runs": {"mbold": {"execute": 6}}}
    assert schema.today(new) is new and schema.today({"notebook": "b5_visual_foresight"})
