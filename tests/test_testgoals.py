"""Test goals: the rejection criteria on hand-made states, and drawn goals."""
import numpy as np
import pytest

from mbold.envs import TASKS, make
from mbold.envs.testgoals import GoalConfig, accepts, make_goals


def meas(ee=(0.0, 0.6, 0.1), obj=()):
    return {"ee_pos": np.array(ee, float), "obj_pos": np.array(obj, float).reshape(-1, 3)}


def test_reach_needs_fifteen_centimetres():
    start = meas()
    assert not accepts("reach", start, meas((0.149, 0.6, 0.3)))  # z does not count
    assert accepts("reach", start, meas((0.0, 0.751, 0.1)))


BOXES = [[0.0, 0.6, 0.06], [0.1, 0.5, 0.06], [-0.1, 0.7, 0.06]]


@pytest.mark.parametrize("moves,ok", [
    ([[0.08, 0], [0, 0], [0, 0]], True),
    ([[0, 0], [0, 0.0], [0.05, 0.06]], True),  # 7.8 cm
    ([[0.07, 0], [0, 0], [0, 0]], False),  # not far enough
    ([[0.08, 0], [0.02, 0], [0, 0]], False),  # a second box moved 2 cm
    ([[0.08, 0], [0.09, 0], [0, 0]], False),  # two boxes moved
])
def test_push_needs_exactly_one_box_moved(moves, ok):
    start = meas(obj=BOXES)
    goal = np.array(BOXES)
    goal[:, :2] += moves
    assert accepts("push", start, meas(obj=goal)) is ok


def test_door_needs_thirty_centimetres():
    start = meas(obj=[[-0.2, 0.735, 0.08]])
    assert accepts("door", start, meas(obj=[[0.1, 0.735, 0.08]]))
    assert not accepts("door", start, meas(obj=[[0.09, 0.735, 0.08]]))


@pytest.mark.parametrize("task", TASKS)
def test_drawn_goals_meet_their_criterion_and_are_fixed_by_the_seed(task):
    env = make(task)
    cfg = GoalConfig(task=task, n_goals=3, seed=7)
    a, b = make_goals(cfg, env), make_goals(cfg, env)
    for k in a:
        assert np.array_equal(a[k], b[k]), k
    for i in range(3):
        start = {k: a[f"start_{k}"][i] for k in ("ee_pos", "obj_pos")}
        goal = {k: a[f"goal_{k}"][i] for k in ("ee_pos", "obj_pos")}
        assert accepts(task, start, goal)
    assert a["goal_image"].shape == (3, 64, 64, 3)
    assert not np.array_equal(a["start_image"][0], a["goal_image"][0])
    env.close()
