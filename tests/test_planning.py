"""A.2: CEM finds a known optimum; the planner executes exactly k actions between
plans and the episode never exceeds 30 steps."""
import numpy as np

from mbold.planning import CEMConfig, CEMPlanner, cem, pixel_cost


def test_cem_converges_on_a_quadratic():
    target = np.array([[0.5, -0.4, 0.3, 0.0], [0.6, -0.2, 0.0, 0.1], [0.7, 0.0, -0.3, 0.2]])
    cfg = CEMConfig(iterations=10, horizon=3)
    rng = np.random.default_rng(0)
    score = lambda a: ((a - target) ** 2).sum((1, 2))  # noqa: E731
    start = score(np.zeros((1, 3, 4)))[0]
    mean, info = cem(score, np.zeros((3, 4)), np.full((3, 4), 0.6), cfg, rng)
    assert score(mean[None])[0] < 0.05 * start
    bests = [it["best"] for it in info["iterations"]]
    assert bests[-1] < bests[0]


def test_cem_samples_are_clipped():
    seen = []

    def score(a):
        seen.append(a)
        return -a.sum((1, 2))  # wants every action as large as possible

    cem(score, np.full((13, 4), 0.9), np.full((13, 4), 5.0), CEMConfig(), np.random.default_rng(1))
    allx = np.concatenate(seen)
    assert allx.max() <= 1.0 and allx.min() >= -1.0 and allx.shape[1:] == (13, 4)


class CountingModel:
    """A fake video model: the 'final frame' encodes the sum of the planned actions."""

    def __init__(self):
        self.calls, self.actions = [], []

    def __call__(self, context, context_actions, actions):
        self.calls.append((np.array(context), np.array(context_actions), len(actions)))
        self.actions.append(np.array(actions))
        v = np.clip(128 + 40 * actions[..., 0].sum(1), 0, 255).astype(np.uint8)
        return np.broadcast_to(v[:, None, None, None], (len(actions), 64, 64, 3))


def run_episode(execute, steps=30):
    model = CountingModel()
    goal = {"goal_image": np.full((64, 64, 3), 255, np.uint8)}
    planner = CEMPlanner("reach", model, pixel_cost, CEMConfig(execute=execute), seed=0)
    planner.reset(None, goal)
    actions = []
    for t in range(steps):
        obs = np.full((64, 64, 3), t, np.uint8)
        actions.append(planner.act(obs, {}))
    return planner, model, np.array(actions)


def test_planner_replans_every_k_steps():
    for k, plans in ((6, 5), (13, 3)):
        planner, model, actions = run_episode(k)
        assert planner.plans == plans  # steps 0, k, 2k, ... below 30
        assert len(planner.plan_seconds) == plans and min(planner.plan_seconds) > 0
        assert len(model.calls) == plans * 3  # 3 CEM iterations per plan
        assert len(actions) == 30
    # the context of the second plan is the two latest real frames and the action between them
    planner, model, actions = run_episode(6)
    ctx, ctx_action, n = model.calls[3]
    assert n == 200 and ctx[0, 0, 0, 0] == 5 and ctx[1, 0, 0, 0] == 6
    assert np.allclose(ctx_action[0], actions[5])
    assert model.calls[0][0][0, 0, 0, 0] == model.calls[0][0][1, 0, 0, 0] == 0  # first frame twice


def test_planner_follows_the_cost():
    _, _, actions = run_episode(6)
    assert actions[:, 0].mean() > 0.3  # a brighter final frame is closer to the white goal


def test_pixel_cost():
    goal = np.zeros((64, 64, 3), np.uint8)
    frames = np.stack([goal, np.full_like(goal, 255)])
    assert np.allclose(pixel_cost(frames, goal), [0.0, np.sqrt(64 * 64 * 3)])


def test_first_samples_are_distributed_as_the_random_policy():
    _, model, _ = run_episode(6)
    first = model.actions[0]  # (200, 13, 4) of the first CEM iteration
    expected = np.sqrt(0.5 / 1.5) * np.array([0.6, 0.6, 0.3, 0.3])  # filtered noise, Table 4's reach std
    assert np.allclose(first[:, 4:].std(axis=(0, 1)), expected, rtol=0.1)
    assert abs(first.mean()) < 0.05


def test_simulator_model_imagines_what_the_env_does(envs):
    from mbold.planning import SimulatorModel

    env = envs["push"]
    obs, info = env.reset(seed=3)
    sim = SimulatorModel("push")
    sim.observe(info)
    acts = np.random.default_rng(0).uniform(-1, 1, (2, 13, 4))
    finals = sim.imagine(None, None, acts)
    assert finals.shape == (2, 64, 64, 3)
    for a in acts[0]:
        obs, _, _, _, _ = env.step(a)
    assert np.array_equal(finals[0], obs)
    assert not np.array_equal(finals[0], finals[1])
