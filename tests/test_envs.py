"""The three tasks: gymnasium API, stored states, success checks (A.3, Table 4)."""
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from mbold.envs import SPECS, TASKS, goal_distance, is_success, make


@pytest.mark.parametrize("task", TASKS)
def test_gymnasium_checker(task):
    env = make(task)
    check_env(env, skip_render_check=False)
    env.close()


@pytest.mark.parametrize("task", TASKS)
def test_spaces_and_info(envs, task):
    env = envs[task]
    obs, info = env.reset(seed=3)
    assert obs.shape == (64, 64, 3) and obs.dtype == np.uint8
    assert env.action_space.shape == (4,)
    assert np.all(env.action_space.low == -1) and np.all(env.action_space.high == 1)
    assert info["ee_pos"].shape == (3,) and info["arm_qpos"].shape == (7,)
    assert info["obj_pos"].shape == (SPECS[task].n_objects, 3)
    assert obs.std() > 5  # an image of the scene, not a blank frame


@pytest.mark.parametrize("task", TASKS)
def test_stored_state_restores_image_and_measurements(envs, task):
    env = envs[task]
    env.reset(seed=11)
    rng = np.random.default_rng(0)
    for _ in range(8):
        obs, _, _, _, info = env.step(rng.uniform(-1, 1, 4))
    env.reset(seed=12)  # somewhere else
    again, info2 = env.reset(options={"state": info["state"]})
    assert np.array_equal(again, obs)
    for k in ("ee_pos", "arm_qpos", "obj_pos"):
        np.testing.assert_allclose(info2[k], info[k], atol=1e-9)
    assert np.array_equal(env.render_state(info["state"]), obs)


def test_bad_state_and_action_are_refused(envs):
    env = envs["reach"]
    env.reset(seed=0)
    with pytest.raises(ValueError, match="state vector"):
        env.set_state_vector(np.zeros(3))
    with pytest.raises(ValueError, match="action"):
        env.step(np.zeros(3))


def test_unknown_task():
    with pytest.raises(ValueError, match="unknown task 'fly'"):
        make("fly")


def test_episode_is_thirty_steps(envs):
    env = envs["reach"]
    env.reset(seed=0)
    flags = [env.step(np.zeros(4))[3] for _ in range(30)]
    assert flags == [False] * 29 + [True]


def test_actions_move_the_hand_within_its_box(envs):
    env = envs["push"]
    env.reset(seed=1)
    for _ in range(30):
        info = env.simulate(np.array([1.0, 1.0, 1.0, 0.0]))
    spec = SPECS["push"]
    assert np.all(env.data.mocap_pos[0] <= np.array(spec.hand_high) + 1e-12)
    np.testing.assert_allclose(info["ee_pos"][:2], spec.hand_high[:2], atol=0.05)  # the weld lags a little


@pytest.mark.parametrize("task", TASKS)
def test_rollout_ends_where_stepping_ends(envs, task):
    """The native rollout steps each sequence as ``simulate`` does: out-of-range actions
    clipped, the hand held in its box (actions of 1.5 push it against the box's sides)."""
    env = envs[task]
    _, info = env.reset(seed=4)
    acts = np.random.default_rng(1).uniform(-1.5, 1.5, (3, 9, 4))
    finals = env.rollout(info["state"], acts)
    assert finals.shape == (3, env.state_size)
    np.testing.assert_array_equal(env.state_vector(), info["state"])  # left where it started
    for seq, final in zip(acts, finals):
        env.set_state_vector(info["state"])
        for a in seq:
            env.simulate(a)
        np.testing.assert_allclose(final, env.state_vector(), atol=1e-9)
    with pytest.raises(ValueError, match="expected \\(N, H, 4\\)"):
        env.rollout(info["state"], acts[0])


# --- success checks on hand-made states --------------------------------------
def test_reach_success_threshold():
    goal = np.array([0.0, 0.6, 0.1])
    near, far = goal + [0.049, 0, 0], goal + [0, 0.03, 0.041]  # 0.049 m and 0.0508 m
    d = goal_distance("reach", np.stack([near, far]), None, goal, None)
    assert is_success("reach", d).tolist() == [True, False]


def test_push_success_is_the_mean_over_boxes_and_every_box_is_recorded():
    goal = np.array([[0.0, 0.6, 0.06], [0.1, 0.6, 0.06], [-0.1, 0.6, 0.06]])
    one_off = goal + [[0.06, 0, 0], [0, 0, 0], [0, 0, 0]]  # one box 6 cm away
    far_off = goal + [[0.16, 0, 0], [0, 0, 0], [0, 0, 0]]  # one box 16 cm away
    all_close = goal + [[0.04, 0, 0], [0, -0.04, 0], [0.03, 0.03, 0]]
    all_close[:, 2] += 0.5  # height does not count
    d = goal_distance("push", None, np.stack([one_off, far_off, all_close]), None, goal)
    np.testing.assert_allclose(d, [0.02, 0.16 / 3, (0.08 + np.hypot(0.03, 0.03)) / 3])
    assert is_success("push", d).tolist() == [True, False, True]
    worst = goal_distance("push", None, np.stack([one_off, far_off, all_close]), None, goal, reduce="max")
    np.testing.assert_allclose(worst, [0.06, 0.16, np.hypot(0.03, 0.03)])
    assert is_success("push", worst).tolist() == [False, False, True]
    with pytest.raises(ValueError, match="reduce"):
        goal_distance("push", None, one_off, None, goal, reduce="median")


def test_door_success_uses_the_slide_position():
    goal = np.array([[0.1, 0.735, 0.08]])
    d = goal_distance("door", None, np.stack([goal + [0.07, 0.05, 0], goal + [-0.08, 0, 0]]), None, goal)
    np.testing.assert_allclose(d, [0.07, 0.08])
    assert is_success("door", d).tolist() == [True, False]
