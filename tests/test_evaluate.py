"""mbold.evaluate: a stopped evaluation goes on from its last finished goal to the very
rows an unstopped one gives; an episode's draws depend on the controller's seed and
the goal alone; a file kept for another evaluation, or one that cannot be read, is
refused; the runner keeps a stopped run's goals for the same run on the same kind of
machine and clears them otherwise."""
import json

import numpy as np
import pytest

from mbold.evaluate import evaluate
from mbold.planning.cem import CEMConfig, CEMPlanner, SimulatorModel, TrueCost


def reach_goals(env, n=4) -> dict:
    """``n`` reaching goals: each the frame and measurements 8 random steps from a
    random start state."""
    out = {k: [] for k in ("start_state", "goal_image", "goal_ee_pos", "goal_obj_pos")}
    rng = np.random.default_rng(0)
    for i in range(n):
        _, start = env.reset(seed=10 + i)
        for _ in range(8):
            info = env.simulate(rng.uniform(-1, 1, 4))
        for k, v in (("start_state", start["state"]), ("goal_image", env.render()),
                     ("goal_ee_pos", info["ee_pos"]), ("goal_obj_pos", info["obj_pos"])):
            out[k].append(v)
    return {k: np.stack(v) for k, v in out.items()}


class Planner(CEMPlanner):
    """CEM with the true simulator and cost, few samples (so that the draws matter),
    that can be made to stop when it meets goal ``stop_at``."""

    def __init__(self, stop_at=None, seed=0):
        self.sim, self.stop_at, self.resets = SimulatorModel("reach", render=False), stop_at, []
        super().__init__("reach", self.sim.imagine, TrueCost("reach"), CEMConfig(samples=12, iterations=1),
                         seed=seed, observe=self.sim.observe)

    def reset(self, env, goal):
        if goal["index"] == self.stop_at:
            raise KeyboardInterrupt("stopped")
        self.resets.append(goal["index"])
        super().reset(env, goal)


@pytest.fixture(scope="module")
def goals(envs):
    return reach_goals(envs["reach"])


def test_a_stopped_evaluation_goes_on_to_the_rows_of_an_unstopped_one(envs, goals, tmp_path):
    env, kept = envs["reach"], tmp_path / "kept.json"
    whole = evaluate("reach", Planner(), goals, env=env)
    assert len({r["distance"] for r in whole}) == 4
    with pytest.raises(KeyboardInterrupt):
        evaluate("reach", Planner(stop_at=2), goals, env=env, resume=kept)
    assert [e["row"] for e in json.loads(kept.read_text())["entries"]] == whole[:2]
    again, timing = Planner(), {}
    assert evaluate("reach", again, goals, env=env, resume=kept, timing=timing) == whole
    assert again.resets == [2, 3]  # the kept goals are not played again
    assert len(timing["episode_seconds"]) == 4 and len(timing["plan_seconds"]) == 4 * 5  # 5 plans an episode
    # a finished file is read, not played again
    done = Planner()
    assert evaluate("reach", done, goals, env=env, resume=kept) == whole and done.resets == []


def test_an_episode_draws_from_its_goal_and_the_seed_alone(envs, goals):
    env = envs["reach"]
    whole = evaluate("reach", Planner(), goals, env=env)
    assert evaluate("reach", Planner(), goals, env=env, limit=2) == whole[:2]
    last = {k: v[3:] for k, v in goals.items()}  # goal 3 alone is goal 0 of this set: other draws
    assert evaluate("reach", Planner(), last, env=env)[0]["distance"] != whole[3]["distance"]
    assert evaluate("reach", Planner(seed=1), goals, env=env) != whole


def test_a_file_of_another_evaluation_or_an_unreadable_one_is_refused(envs, goals, tmp_path):
    env, kept = envs["reach"], tmp_path / "kept.json"
    evaluate("reach", Planner(), goals, env=env, limit=1, resume=kept)
    other = Planner()
    other.name = "another"
    with pytest.raises(ValueError, match=r"kept\.json keeps the goals of .*'cem'.* not of .*'another'"):
        evaluate("reach", other, goals, env=env, resume=kept)
    kept.write_text('{"what": ')
    with pytest.raises(ValueError, match=r"kept\.json: the kept goals of an evaluation cannot be read"):
        evaluate("reach", Planner(), goals, env=env, resume=kept)


def edit(path, change):
    """The kept file at ``path`` with ``change(saved)`` applied to what it holds."""
    saved = json.loads(path.read_text())
    change(saved)
    path.write_text(json.dumps(saved))


@pytest.mark.parametrize("change, message", [
    (lambda s: s["entries"][1]["row"].update(success=True, distance=0.001), r"entry 1 \(goal 1\) does not match its check"),
    (lambda s: s["entries"].__setitem__(1, s["entries"][0]), r"entry 1 is goal 0 where goal 1 comes"),
    (lambda s: s["entries"].pop(0), r"entry 0 is goal 1 where goal 0 comes"),
    (lambda s: s["entries"][0]["row"].update(distance=float("inf")), r"entry 0 \(goal 0\) has a value that is not a finite number: distance"),
    (lambda s: s["entries"][1].update(episode_seconds=float("nan")), r"entry 1 \(goal 1\) has a value that is not a finite number: episode_seconds"),
])
def test_an_edited_duplicated_or_not_finite_kept_goal_is_refused_naming_the_file(envs, goals, tmp_path, change, message):
    env, kept = envs["reach"], tmp_path / "kept.json"
    evaluate("reach", Planner(), goals, env=env, limit=2, resume=kept)
    before = kept.read_text()
    assert evaluate("reach", Planner(), goals, env=env, limit=2, resume=kept)  # as kept, it is resumed
    edit(kept, change)
    with pytest.raises(ValueError, match=rf"kept\.json: kept {message}.*nothing was resumed"):
        evaluate("reach", Planner(), goals, env=env, resume=kept)
    assert kept.read_text() != before  # the file is left as it was found, for whoever looks


def test_a_kept_goal_is_bound_to_its_run_and_models(envs, goals, tmp_path):
    env = envs["reach"]
    (tmp_path / "a").mkdir(), (tmp_path / "b").mkdir()
    (tmp_path / "a" / "key.json").write_text('{"fingerprint": "one"}')
    (tmp_path / "b" / "key.json").write_text('{"fingerprint": "two"}')
    evaluate("reach", Planner(), goals, env=env, limit=1, resume=tmp_path / "a" / "mbold.m1.json")
    moved = tmp_path / "b" / "mbold.m1.json"  # the same file in another run's progress
    moved.write_text((tmp_path / "a" / "mbold.m1.json").read_text())
    with pytest.raises(ValueError, match="does not match its check"):
        evaluate("reach", Planner(), goals, env=env, resume=moved)
    renamed = tmp_path / "a" / "mbold.m2.json"  # kept for other models
    renamed.write_text((tmp_path / "a" / "mbold.m1.json").read_text())
    with pytest.raises(ValueError, match="does not match its check"):
        evaluate("reach", Planner(), goals, env=env, resume=renamed)


def test_the_runner_keeps_a_runs_goals_only_for_the_same_run_on_any_machine(tmp_path):
    from mbold.study.execution import resumable

    folder, key = tmp_path / "progress" / "a2_mpc-reach-s0", {"fingerprint": "f1", "upstream": {"a": "u"}}
    resumable(folder, key)
    (folder / "mbold.json").write_text("{}")
    resumable(folder, json.loads(json.dumps(key)))  # the same run again, wherever: kept
    assert (folder / "mbold.json").exists()
    for changed in ({**key, "fingerprint": "f2"}, {**key, "upstream": {"a": "v"}}):
        resumable(folder, key)
        (folder / "mbold.json").write_text("{}")
        resumable(folder, changed)
        assert not (folder / "mbold.json").exists()
        assert json.loads((folder / "key.json").read_text()) == changed
    (folder / "key.json").unlink()  # progress without a key is not trusted
    (folder / "mbold.json").write_text("{}")
    resumable(folder, key)
    assert not (folder / "mbold.json").exists()


def test_a_session_keeps_goals_only_when_a_runner_runs_it(tmp_path):
    from mbold.study.session import Session

    ran = Session("b3_gcbc", "reach", 1, "smoke", str(tmp_path / "smoke"), str(tmp_path / "r.json"))
    first = ran.progress("gcbc")
    assert first.parent == tmp_path / "smoke" / "progress" / "b3_gcbc-reach-s1" and first.name.startswith("gcbc.")
    assert Session("b3_gcbc", "reach", 1, "smoke", str(tmp_path / "smoke")).progress("gcbc") is None
    first.parent.mkdir(parents=True)
    first.write_text("{}")
    assert ran.progress("gcbc") == first  # the same models: resumed
    ran.kept.models.append({"path": "models/policies/gcbc-reach-x.safetensors", "sha256": "ab" * 32})
    again = ran.progress("gcbc")  # goals played with other models are not resumed
    assert again != first and not first.exists() and again.name.startswith("gcbc.")
    ran.close()
