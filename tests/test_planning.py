"""A.2: CEM finds a known optimum; the planner executes exactly k actions between
plans, never imagines past the episode's end, and the episode never exceeds 30
steps; the release's CEM options do what they say."""
import numpy as np
import pytest
import torch

from mbold.planning.cem import CLASSIC, RELEASE, CEMConfig, CEMPlanner, TrueCost, cem, pixel_cost


def test_cem_converges_on_a_quadratic():
    target = np.array([[0.5, -0.4, 0.3, 0.0], [0.6, -0.2, 0.0, 0.1], [0.7, 0.0, -0.3, 0.2]])
    cfg = CEMConfig(iterations=10, horizon=3, **CLASSIC)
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


def run_episode(execute, steps=30, **options):
    model = CountingModel()
    goal = {"goal_image": np.full((64, 64, 3), 255, np.uint8)}
    planner = CEMPlanner("reach", model, pixel_cost, CEMConfig(execute=execute, **{**CLASSIC, **options}), seed=0)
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


def test_no_plan_imagines_past_the_episode_end():
    _, model, _ = run_episode(6)
    horizons = [a.shape[1] for a in model.actions[::3]]  # one per plan
    assert horizons == [13, 13, 13, 12, 6]  # plans at steps 0, 6, 12, 18, 24 of 30
    _, model, _ = run_episode(6, clip_to_episode=False)
    assert [a.shape[1] for a in model.actions[::3]] == [13] * 5


def test_the_defaults_are_the_release_choices():
    assert RELEASE == {"executed": "best", "refit_std": False, "elite_weights": "exp", "zero_first_action": True}


def test_release_options_zero_first_action_and_fixed_std():
    planner, model, actions = run_episode(6, **RELEASE)
    assert np.array_equal(actions[0], np.zeros(4)) and len(actions) == 30
    assert [a.shape[1] for a in model.actions[::3]] == [13, 13, 13, 11, 5]  # plans at 1, 7, 13, 19, 25
    ctx, ctx_action, _ = model.calls[0]
    assert ctx[0, 0, 0, 0] == 0 and ctx[1, 0, 0, 0] == 1 and np.array_equal(ctx_action[0], np.zeros(4))
    third = model.actions[2]  # the last CEM iteration of the first plan: sampled with the initial std
    expected = np.sqrt(0.5 / 1.5) * np.array([0.6, 0.6, 0.3, 0.3])
    assert np.allclose((third - third.mean(0))[:, 4:].std(axis=(0, 1)), expected, rtol=0.15)


def test_executed_best_is_the_cheapest_sample_of_the_last_iteration():
    seen = []

    def score(a):
        seen.append(a)
        return ((a - 0.3) ** 2).sum((1, 2))

    cfg = CEMConfig(horizon=4, executed="best")
    plan, _ = cem(score, np.zeros((4, 4)), np.full((4, 4), 0.3), cfg, np.random.default_rng(0))
    last = seen[-1]
    assert np.array_equal(plan, last[np.argmin(score(last))])


def test_exp_elite_weights_favour_the_cheapest():
    calls = []

    def score(a):
        calls.append(a)
        c = np.arange(len(a), dtype=float) * 10.0  # sample 0 far cheaper than the rest
        return c

    cfg = CEMConfig(horizon=2, iterations=1, elite_weights="exp", executed="mean")
    mean, _ = cem(score, np.zeros((2, 4)), np.full((2, 4), 0.3), cfg, np.random.default_rng(0))
    assert np.allclose(mean, calls[0][0], atol=1e-3)  # weights exp(-10 k): all on the cheapest


def test_bad_cem_options_are_refused():
    with pytest.raises(ValueError, match="executed"):
        CEMConfig(executed="median")
    with pytest.raises(ValueError, match="elites"):
        CEMConfig(samples=5, elites=10)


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
    from mbold.planning.cem import SimulatorModel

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


def goal_one_plan_away(env) -> dict:
    """A test-goal set of one reaching goal: the frame and measurements 8 steps of one
    action from the start state, one plan away."""
    _, start = env.reset(seed=5)
    for _ in range(8):
        info = env.simulate(np.array([0.8, 0.5, 0.0, 0.0]))
    return {"start_state": start["state"][None], "goal_image": env.render()[None],
            "goal_ee_pos": info["ee_pos"][None], "goal_obj_pos": info["obj_pos"][None]}


def test_true_cost_plans_to_the_goal_state(envs):
    """The planner's ceiling: with the simulator's measurements and the success
    check's own distance, CEM reaches a reaching goal one plan away."""
    from mbold.evaluate import evaluate, summarise
    from mbold.planning.cem import SimulatorModel

    env = envs["reach"]
    goals = goal_one_plan_away(env)
    sim = SimulatorModel("reach", render=False)
    planner = CEMPlanner("reach", sim.imagine, TrueCost("reach"), CEMConfig(samples=60, iterations=2), seed=0,
                         observe=sim.observe)
    rows = evaluate("reach", planner, goals, env=env)
    assert summarise(rows)["success_rate"] == 1.0, rows


# Frames that agree to one 8-bit level in all but 1% of their 64 x 64 x 3 values give pixel
# costs within sqrt(0.01 * 12288) / 255 of each other (triangle inequality). Measured: 13 of
# about a million values differ, by one level, between rows of one batch that torch's two
# threads split (AMD EPYC, float32).
COST_TOLERANCE = np.sqrt(0.01 * 64 * 64 * 3) / 255


def test_imagined_costs_and_the_chosen_plan_do_not_depend_on_the_batch_or_threads():
    """The planner scores a batch of sequences through the video model: a sequence must
    get the same cost wherever it sits in the batch and however many threads split it,
    within COST_TOLERANCE, and the cheapest sequence must be the same."""
    from mbold.planning.video import VideoConfig, VideoLearner

    torch.manual_seed(0)
    v = VideoLearner(VideoConfig(width=4, cdna_kernels=2))
    rng = np.random.default_rng(0)
    context = rng.integers(0, 256, (2, 64, 64, 3)).astype(np.uint8)
    context_actions = rng.uniform(-1, 1, (1, 4)).astype(np.float32)
    acts = rng.uniform(-1, 1, (16, 13, 4)).astype(np.float32)
    batch = np.concatenate([acts, acts[::-1]])  # every sequence twice, at i and 31 - i
    goal = v.imagine(context, context_actions, acts[3:4])[0].numpy()  # sequence 3, imagined alone
    threads, costs = torch.get_num_threads(), []
    try:
        for n in (1, 2):
            torch.set_num_threads(n)
            costs.append(pixel_cost(v.imagine(context, context_actions, batch).numpy(), goal))
    finally:
        torch.set_num_threads(threads)
    for c in costs:
        assert np.abs(c[:16] - c[16:][::-1]).max() <= COST_TOLERANCE
        assert np.argmin(c) in (3, 28)
        assert np.sort(c)[2] - c[3] > 2 * COST_TOLERANCE  # the choice is not a near tie
    assert np.abs(costs[0] - costs[1]).max() <= COST_TOLERANCE


class _Trajectories:
    """A validation split of real reach trajectories, as ``ranking_agreement`` reads a dataset."""

    def __init__(self, env, n=2, steps=15, seed=0):
        rng = np.random.default_rng(seed)
        images, actions, states = [], [], []
        for i in range(n):
            obs, info = env.reset(seed=seed + i)
            traj, acts, st = [obs], rng.uniform(-1, 1, (steps, 4)), [info["state"]]
            for a in acts:
                obs, _, _, _, info = env.step(a)
                traj.append(obs), st.append(info["state"])
            images.append(traj), actions.append(acts), states.append(st)
        self.images, self.actions, self.state = np.array(images), np.array(actions), np.array(states)

    def split(self, name):
        return np.arange(len(self.images))


def test_ranking_agreement_tells_a_perfect_model_from_a_shuffled_one(envs):
    from mbold.planning.cem import SimulatorModel, ranking_agreement

    ds, sim = _Trajectories(envs["reach"]), SimulatorModel("reach")

    def perfect(ctx, ctx_actions, acts):  # the simulator itself, from the state the context frames came from
        i, t = np.argwhere((ds.images == ctx[1]).all(axis=(2, 3, 4)))[0]
        sim.observe({"state": ds.state[i, t]})
        return sim.imagine(None, None, acts)

    shuffle = np.random.default_rng(1).permutation(40)
    cfg = CEMConfig(samples=40, elites=4)
    good = ranking_agreement("reach", perfect, {"pixel": pixel_cost}, ds, cfg, starts=2)["pixel"]
    assert good["spearman"] == [1.0, 1.0] and good["best_in_top"] == [True, True] and good["top"] == 4
    bad = ranking_agreement("reach", lambda *a: perfect(*a)[shuffle], {"pixel": pixel_cost}, ds, cfg, starts=2)["pixel"]
    assert bad["mean_spearman"] < 0.5


def test_the_audit_finds_a_perfect_model_perfect_and_a_shuffled_one_not(envs):
    """Along the planner's own episodes, a model that is the simulator ranks every
    call's samples as the simulator does; one that returns them shuffled does not;
    and the audit leaves the episodes as an unaudited planner's."""
    from mbold.evaluate import evaluate
    from mbold.planning.cem import SimulatorModel, audit_on_goals

    env = envs["reach"]
    goals = goal_one_plan_away(env)
    cfg = CEMConfig(samples=20, iterations=2, elites=4)
    twin = SimulatorModel("reach")
    good = audit_on_goals("reach", twin.imagine, pixel_cost, goals, cfg, env=env, observe=twin.observe)
    assert good["all"]["calls"] == 10 and good["by_iteration"]["1"]["calls"] == 5  # 5 plans of 2 iterations
    assert good["all"]["mean_spearman"] == 1.0 and good["all"]["best_in_top_rate"] == 1.0
    assert good["all"]["mean_regret"] == 0.0 and {r["step"] for r in good["audit"]} == {1, 7, 13, 19, 25}
    plain = evaluate("reach", CEMPlanner("reach", twin.imagine, pixel_cost, cfg, observe=twin.observe), goals, env=env)
    # the same episode: its final distance to rounding (the simulator's warm start carries the last episode's)
    assert np.allclose([r["distance"] for r in plain], [r["distance"] for r in good["per_goal"]], rtol=0, atol=1e-9)
    shuffle = np.random.default_rng(1).permutation(20)
    bad = audit_on_goals("reach", lambda *a: twin.imagine(*a)[shuffle], pixel_cost, goals, cfg, env=env,
                         observe=twin.observe)
    assert bad["all"]["mean_spearman"] < 0.5 and bad["all"]["mean_regret"] > 0
