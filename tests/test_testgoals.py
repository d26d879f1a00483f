"""Test goals: the rejection criteria on hand-made states, and drawn goals."""
import numpy as np
import pytest

from mbold.envs import TASKS, make
from mbold.data.testgoals import GoalConfig, accepts, make_goals


def meas(ee=(0.0, 0.6, 0.1), obj=()):
    return {"ee_pos": np.array(ee, float), "obj_pos": np.array(obj, float).reshape(-1, 3)}


def test_reach_needs_fifteen_centimetres():
    start = meas()
    assert not accepts("reach", start, meas((0.149, 0.6, 0.3)))  # z does not count
    assert accepts("reach", start, meas((0.0, 0.751, 0.1)))


BOXES = [[0.0, 0.6, 0.06], [0.1, 0.5, 0.06], [-0.1, 0.7, 0.06]]


FAR_HAND = (0.3, 0.3, 0.1)  # more than 0.125 m from every box


@pytest.mark.parametrize("moves,hand,ok", [
    ([[0.16, 0], [0, 0], [0, 0]], FAR_HAND, True),
    ([[0, 0], [0, 0.0], [0.1, 0.12]], FAR_HAND, True),  # 15.6 cm
    ([[0.14, 0], [0, 0], [0, 0]], FAR_HAND, False),  # not far enough: doing nothing would pass the mean criterion
    ([[0.16, 0], [0.02, 0], [0, 0]], FAR_HAND, False),  # a second box moved 2 cm
    ([[0.16, 0], [0.17, 0], [0, 0]], FAR_HAND, False),  # two boxes moved
    ([[0.16, 0], [0, 0], [0, 0]], (0.16, 0.7, 0.1), False),  # the hand ends 10 cm from the moved box
])
def test_push_needs_exactly_one_box_moved_far_and_the_hand_away_from_it(moves, hand, ok):
    start = meas(obj=BOXES)
    goal = np.array(BOXES)
    goal[:, :2] += moves
    assert accepts("push", start, meas(ee=hand, obj=goal)) is ok


def test_a_push_goal_cannot_be_met_by_doing_nothing():
    from mbold.envs import goal_distance, is_success

    cfg = GoalConfig(task="push")
    goal = np.array(BOXES)
    goal[0, 0] += cfg.push_min_move + 1e-3
    assert accepts("push", meas(obj=BOXES), meas(ee=FAR_HAND, obj=goal), cfg)
    assert not is_success("push", goal_distance("push", None, np.array(BOXES), None, goal))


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
