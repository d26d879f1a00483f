"""A.1: goal sampling, Bellman targets, the CQL term's direction, Q <-> steps,
and the shared training loop (resume, NaN stop)."""
import math

import numpy as np
import pandas as pd
import pytest
import torch
from torch import nn

from mbold.learning import compute, train
from mbold.distances import qfunction
from mbold.distances.qfunction import QConfig, QDistance, q_of_steps, steps
from mbold.data.goals import GoalSampler, future_goal_times

from fakes import FakeDataset, hand_batch, toy_batch


def test_future_goal_times_are_geometric_and_capped():
    rng = np.random.default_rng(0)
    t = np.zeros(200_000, int)
    tg = future_goal_times(rng, t, 0.3, t_last=10_000)
    assert tg.min() == 1
    assert abs((tg == 1).mean() - 0.3) < 0.005  # reached on this step with probability p
    assert abs(tg.mean() - 1 / 0.3) < 0.03  # 1 + Geometric(p) from 0 has mean 1/p
    t = np.full(1000, 28)
    assert future_goal_times(rng, t, 0.3).max() == 30  # capped at the episode's end


def test_sampler_batch_halves_and_future_goals_follow_the_state():
    ds = FakeDataset()
    s = GoalSampler(ds, "train", seed=0).sample(np.random.default_rng(1), 64)
    assert s["negative"].sum() == 32
    fut = ~s["negative"]
    assert np.all(s["goal_traj"][fut] == s["traj"][fut])
    assert np.all(s["goal_t"][fut] > s["t"][fut]) and s["goal_t"].max() <= 30
    assert np.array_equal(s["reached"], fut & (s["goal_t"] == s["t"] + 1))
    assert np.all(np.isin(s["traj"], ds.split("train")))


def test_knn_negatives_are_the_nearest_arm_pose_of_another_trajectory():
    ds = FakeDataset()
    sampler = GoalSampler(ds, "train", seed=0)
    rng = np.random.default_rng(2)
    fut = sampler.future(rng, 50)
    neg = sampler.negative_of(fut, rng)
    assert not neg["reached"].any() and neg["negative"].all()
    assert np.all(neg["goal_traj"] != fut["traj"])
    train = ds.split("train")
    for i in range(50):
        q = ds.arm_qpos[fut["traj"][i], fut["goal_t"][i]]
        others = [j for j in train if j != fut["traj"][i]]
        d = np.linalg.norm(ds.arm_qpos[others] - q, axis=-1)  # (trajectories, frames)
        j, t = np.unravel_index(np.argmin(d), d.shape)
        assert (neg["goal_traj"][i], neg["goal_t"][i]) == (others[j], t)


def test_switching_a_strategy_off():
    ds = FakeDataset()
    rng = np.random.default_rng(0)
    assert GoalSampler(ds, negatives=False).sample(rng, 10)["negative"].sum() == 0
    assert GoalSampler(ds, future=False).sample(rng, 10)["negative"].all()
    with pytest.raises(ValueError, match="at least one"):
        GoalSampler(ds, future=False, negatives=False)


@pytest.mark.parametrize("rewards", [(1.0, 10.0), (0.0, 1.0)])
def test_q_to_steps_inverts_the_discounted_return(rewards):
    r_step, r_goal = rewards
    k = np.arange(1, 40)
    assert np.allclose(steps(q_of_steps(k, 0.8, r_step, r_goal), 0.8, r_step, r_goal), k)
    # the return of k - 1 steps of r_step and then r_goal, summed by hand
    for kk in (1, 2, 5):
        ret = sum(r_step * 0.8 ** i for i in range(kk - 1)) + r_goal * 0.8 ** (kk - 1)
        assert math.isclose(q_of_steps(kk, 0.8, r_step, r_goal), ret)
    assert steps(r_step / 0.2, 0.8, r_step, r_goal) == np.inf  # never reached
    assert steps(r_goal + 1, 0.8, r_step, r_goal) == 1.0


def test_paper_rewards_give_q_between_5_and_10():
    assert q_of_steps(1) == 10.0 and math.isclose(q_of_steps(2), 9.0)
    assert math.isclose(qfunction.q_far(0.8, 1.0), 5.0)


class ConstActor(nn.Module):
    def __init__(self, value):
        super().__init__()
        self.value = value

    def forward(self, x):
        return torch.full((len(x), 4), self.value)


class RecordingTwin(nn.Module):
    """Target critics whose values are given; remembers the actions it was asked about."""

    def __init__(self, q1, q2):
        super().__init__()
        self.q = torch.stack([torch.as_tensor(q1), torch.as_tensor(q2)]).float()

    def forward(self, x, action):
        self.action = action
        return self.q


def test_bellman_targets_on_a_hand_made_batch():
    q = QDistance("reach")
    q.actor_target = ConstActor(0.0)
    q.critic_target = RecordingTwin([7.0, 6.0, 9.0], [8.0, 9.0, 2.0])
    y = q.target(hand_batch([False, True, False]))
    # not reached: 1 + 0.8 * min of the target critics; reached: 10 and no bootstrap
    assert torch.allclose(y, torch.tensor([1 + 0.8 * 7.0, 10.0, 1 + 0.8 * 2.0]))
    q01 = QDistance("reach", QConfig(r_step=0.0, r_goal=1.0))
    q01.actor_target, q01.critic_target = q.actor_target, q.critic_target
    assert torch.allclose(q01.target(hand_batch([False, True, False])), torch.tensor([0.8 * 7.0, 1.0, 0.8 * 2.0]))


def test_clipped_targets_stay_within_the_values_a_return_can_take():
    """With clip_target a diverging target critic cannot drag the targets below Q_far
    (never reached: r_step / (1 - gamma) = 5) or above r_goal (10)."""
    q = QDistance("door", QConfig(clip_target=True))
    q.actor_target = ConstActor(0.0)
    q.critic_target = RecordingTwin([-116.0, 7.0, 50.0], [-120.0, 9.0, 60.0])
    y = q.target(hand_batch([False, False, False]))
    assert torch.allclose(y, torch.tensor([5.0, 1 + 0.8 * 7.0, 10.0]))
    q01 = QDistance("door", QConfig(clip_target=True, r_step=0.0, r_goal=1.0))
    q01.actor_target, q01.critic_target = q.actor_target, q.critic_target
    # rewards (0, 1): [0, 1]; 0.8 * 7 = 5.6 clipped to 1
    assert torch.allclose(q01.target(hand_batch([False, False, True])), torch.tensor([0.0, 1.0, 1.0]))
    unclipped = QDistance("door")
    unclipped.actor_target, unclipped.critic_target = q.actor_target, q.critic_target
    assert unclipped.target(hand_batch([False, False, False]))[0] == pytest.approx(1 + 0.8 * -120.0)


def test_target_policy_noise_is_clipped():
    q = QDistance("reach", QConfig(policy_noise=10.0))
    q.critic_target = RecordingTwin(np.zeros(500), np.zeros(500))
    q.actor_target = ConstActor(0.0)
    q.target(hand_batch(np.zeros(500, bool)))
    a = q.critic_target.action
    assert a.abs().max() <= 0.2 + 1e-6 and a.abs().max() > 0.19  # noise clipped at 0.2, and used
    q.actor_target = ConstActor(0.95)
    q.target(hand_batch(np.zeros(500, bool)))
    assert q.critic_target.action.max() <= 1.0 and q.critic_target.action.min() >= 0.75


def gap_after_training(cql: bool, updates: int = 80) -> float:
    """Q at dataset actions minus mean Q at random actions, after critic updates on
    one fixed batch with alpha held at 5."""
    torch.manual_seed(0)
    q = QDistance("reach", QConfig(cql=cql, alpha_lr=0.0, log_alpha_init=math.log(5.0), lr=1e-3))
    b = qfunction.to_tensors(toy_batch(), q.device)
    for _ in range(updates):
        loss, _ = q.critic_loss(b)
        q.critic_opt.zero_grad()
        loss.backward()
        q.critic_opt.step()
    q.eval()
    with torch.no_grad():
        from mbold.learning import nets

        x = nets.images_to_input(b["obs"], b["goal"])
        f = q.critic.encode(x)
        data = q.critic.head(f, b["action"]).mean()
        rand = q.critic.head(f.repeat_interleave(20, 1), torch.rand(20 * len(x), 4) * 2 - 1).mean()
    return float(data - rand)


def test_cql_lowers_q_of_random_actions_relative_to_dataset_actions():
    with_cql, without = gap_after_training(True), gap_after_training(False)
    assert with_cql > without + 0.2 and with_cql > 0.2, (with_cql, without)


def test_cql_multiplier_grows_while_the_gap_exceeds_tau():
    q = QDistance("reach")
    for gap, direction in ((q.tau + 2.0, 1), (q.tau - 2.0, -1)):
        before = q.log_alpha.item()
        loss = q.alpha_loss(torch.tensor(gap - q.tau))
        q.alpha_opt.zero_grad()
        loss.backward()
        q.alpha_opt.step()
        assert np.sign(q.log_alpha.item() - before) == direction


def test_update_reports_finite_diagnostics_and_moves_targets():
    torch.manual_seed(0)
    q = QDistance("door")
    before = [p.clone() for p in q.critic_target.parameters()]
    info = q.update(toy_batch())
    assert q.tau == 10.0
    assert all(math.isfinite(v) for v in info.values())
    assert {"critic/bellman", "cql/alpha", "cql/gap1", "actor/loss"} <= set(info)
    assert any(not torch.equal(a, b) for a, b in zip(before, q.critic_target.parameters()))


def test_cost_is_minus_q_and_batched():
    torch.manual_seed(0)
    q = QDistance("reach")
    b = toy_batch(8)
    c = q.cost(b["obs"], b["goal"][0])
    assert c.shape == (8,)
    assert torch.allclose(c, -q.q_value(b["obs"], np.repeat(b["goal"][:1], 8, 0)))
    assert torch.allclose(q.q_value(b["obs"], b["goal"][0], chunk=3), q.q_value(b["obs"], b["goal"][0]))


class Regression:
    """A toy learner for the training loop: SGD on a 1-D least-squares problem."""

    device = torch.device("cpu")

    def __init__(self, explode_at=None):
        self.w = torch.zeros(1, requires_grad=True)
        self.opt = torch.optim.SGD([self.w], lr=0.1)
        self.calls, self.explode_at = 0, explode_at

    def update(self, batch):
        self.calls += 1
        x = torch.as_tensor(batch) + torch.randn(len(batch)) * 0.01
        loss = ((self.w * x - 2 * x) ** 2).mean()
        if self.calls == self.explode_at:
            loss = loss * float("nan")
        self.opt.zero_grad()
        loss.backward()
        self.opt.step()
        return {"loss": loss.item(), "w": self.w.item()}

    def checkpoint(self):
        return {"w": self.w.detach().clone(), "opt": self.opt.state_dict()}

    def restore(self, c):
        with torch.no_grad():
            self.w.copy_(c["w"])
        self.opt.load_state_dict(c["opt"])


def batches(rng):
    return rng.normal(size=8).astype(np.float32)


def test_fit_resumes_exactly_where_it_stopped(tmp_path):
    whole = train.loop(Regression(), batches, 40, tmp_path / "a", seed=3, log_every=5,
                      checkpoint_every=10)
    with pytest.raises(FloatingPointError):  # interrupted at update 25: checkpoint at 20 kept
        train.loop(Regression(explode_at=25), batches, 40, tmp_path / "b", seed=3, log_every=5,
                  checkpoint_every=10)
    assert (tmp_path / "b" / "checkpoint.pt").exists()
    resumed_learner = Regression()
    resumed = train.loop(resumed_learner, batches, 40, tmp_path / "b", seed=3, log_every=5,
                        checkpoint_every=10)
    assert resumed_learner.calls == 20  # only the updates after the checkpoint
    pd.testing.assert_frame_equal(whole.drop(columns="seconds"), resumed.drop(columns="seconds"))
    assert list(pd.read_csv(tmp_path / "b" / "log.csv")["update"]) == list(range(5, 41, 5))


def test_fit_stops_on_nan_naming_the_update(tmp_path):
    with pytest.raises(FloatingPointError, match=r"loss = nan.*update 7"):
        train.loop(Regression(explode_at=7), batches, 20, tmp_path, log_every=5)


def test_finished_run_is_loaded_not_retrained(tmp_path):
    train.loop(Regression(), batches, 10, tmp_path, log_every=5)
    again = Regression()
    log = train.loop(again, batches, 10, tmp_path, log_every=5)
    assert again.calls == 0 and again.w.item() != 0 and len(log) == 2


def test_device_auto_is_cuda_only_when_available():
    assert compute.device("auto").type == ("cuda" if torch.cuda.is_available() else "cpu")


def test_curve_averages_the_log_into_bins_and_names_a_missing_column():
    log = pd.DataFrame({"update": np.arange(1, 11) * 5, "critic/bellman": np.arange(10.0)})
    c = train.curve(log, "critic/bellman", points=4)
    assert c["metric"] == "critic/bellman"
    assert c["update"] == [15, 30, 40, 50]  # the last update of each bin
    assert c["value"] == [1.0, 4.0, 6.5, 8.5]  # bins of 3, 3, 2, 2 rows
    assert train.curve(log, "critic/bellman", points=100)["value"] == list(np.arange(10.0))
    with pytest.raises(KeyError, match="no column 'actor/loss'"):
        train.curve(log, "actor/loss")


def test_an_unreadable_checkpoint_is_moved_aside_and_training_starts_again(tmp_path, caplog):
    with pytest.raises(FloatingPointError):
        train.loop(Regression(explode_at=25), batches, 40, tmp_path, seed=3, log_every=5, checkpoint_every=10)
    ckpt = tmp_path / "checkpoint.pt"
    ckpt.write_bytes(ckpt.read_bytes()[:50])  # truncated
    again = Regression()
    log = train.loop(again, batches, 40, tmp_path, seed=3, log_every=5, checkpoint_every=10)
    assert again.calls == 40 and len(log) == 8  # from the start
    assert (tmp_path / "checkpoint.pt.corrupt").exists() and "cannot be read" in caplog.text


class _Payload:
    """What a crafted checkpoint would hold: an object whose unpickling runs code."""

    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (open, (str(self.marker), "w"))


def test_a_checkpoint_that_would_run_code_is_refused_not_run(tmp_path, caplog):
    """A file written into a shared cache as ``checkpoint.pt`` cannot run code: loading
    allows weights and plain values only; the file is moved aside and training starts."""
    marker = tmp_path / "ran"
    torch.save({"learner": _Payload(marker), "iteration": 30}, tmp_path / "checkpoint.pt")
    assert not marker.exists()
    again = Regression()
    log = train.loop(again, batches, 20, tmp_path, log_every=5, checkpoint_every=10)
    assert not marker.exists(), "unpickling the crafted checkpoint ran its code"
    assert again.calls == 20 and len(log) == 4  # from the start
    assert (tmp_path / "checkpoint.pt.corrupt").exists() and "cannot be read" in caplog.text


def test_a_checkpoint_that_does_not_fit_on_the_disk_leaves_no_partial_file(tmpfs):
    import shutil

    from mbold.core import cache

    disk = tmpfs(256 << 10)
    (disk / "run").mkdir()
    (disk / "other").write_bytes(bytes(shutil.disk_usage(disk).free))  # the disk is full
    with pytest.raises(cache.DiskFull, match=f"{disk / 'run'}: the disk is full: (checkpoint.pt|log.csv)"):
        train.loop(Regression(), batches, 20, disk / "run", log_every=5, checkpoint_every=10)
    assert not list((disk / "run").iterdir())


def test_diagnostics_join_the_log_every_so_many_updates(tmp_path):
    calls = []

    def evaluate():
        calls.append(1)
        return {"diag/score": float(len(calls))}

    log = train.loop(Regression(), batches, 20, tmp_path, log_every=5, evaluate=evaluate,
                    evaluate_every=10)
    assert log["diag/score"].tolist()[1::2] == [1.0, 2.0] and log["diag/score"].isna().sum() == 2
    assert train.curve(log, "diag/score")["update"] == [10, 20]
    with pytest.raises(ValueError, match="multiple of log_every"):
        train.loop(Regression(), batches, 20, tmp_path / "b", log_every=5, evaluate=evaluate, evaluate_every=7)


def test_the_release_cql_gap_is_the_density_gap_less_log_n_and_4_log_2():
    """The two CQL gaps differ by log 10 + 4 log 2 per critic on the same Q-values."""
    torch.manual_seed(0)
    b = toy_batch(8)
    gaps = {}
    for form in ("release", "density"):
        torch.manual_seed(1)
        q = QDistance("reach", QConfig(cql_gap=form))
        q.critic_loss(qfunction.to_tensors(b, q.device))
        gaps[form] = q._excess.item() + (q.tau if form == "release" else 2 * q.tau)  # the gap before the slack
    assert gaps["density"] == pytest.approx(2 * (gaps["release"] + math.log(10) + 4 * math.log(2)), rel=1e-4)


def test_negatives_share_the_future_halfs_transitions():
    from mbold.data.goals import GoalSampler

    ds = FakeDataset()
    rng = np.random.default_rng(0)
    s = GoalSampler(ds, "train", seed=0, knn_frames=1000).sample(rng, 8)
    neg = s["negative"]
    assert np.array_equal(s["traj"][neg], s["traj"][~neg]) and np.array_equal(s["t"][neg], s["t"][~neg])
    assert not s["reached"][neg].any()
    apart = GoalSampler(ds, "train", seed=0, knn_frames=1000, shared=False).sample(np.random.default_rng(0), 64)
    assert not np.array_equal(apart["t"][apart["negative"]], apart["t"][~apart["negative"]])


def test_autocast_resolves_auto_and_rejects_unknown_precisions():
    with compute.autocast("bfloat16", "cpu"):
        assert torch.is_autocast_enabled("cpu") and torch.get_autocast_dtype("cpu") == torch.bfloat16
    with compute.autocast("float32", "cpu"):
        assert not torch.is_autocast_enabled("cpu")
    with compute.autocast("auto", "cpu"):
        assert torch.is_autocast_enabled("cpu") == (compute.fast_dtype(torch.device("cpu")) == torch.bfloat16)
    with pytest.raises(ValueError, match="precision must be one of"):
        compute.autocast("float16", "cpu")
    with pytest.raises(ValueError, match="QConfig.precision"):
        QConfig(precision="half")


def test_bfloat16_updates_follow_the_float32_ones():
    """From the same weights and draws, the critics' loss along 40 updates on one
    batch: bfloat16 autocast tracks float32 step by step while the loss falls. The
    two drift apart as rounding accumulates: on an Intel Xeon with AMX their relative
    difference is 0.9% on average and 5.2% at its largest (the 40th update), where an
    AMD EPYC stayed within 5% at every step; hence
    2% on average and 8% at any step."""
    curves = {}
    for precision in ("float32", "bfloat16"):
        torch.manual_seed(0)
        q = QDistance("push", QConfig(precision=precision))
        b = toy_batch()
        curves[precision] = np.array([q.update(b)["critic/bellman"] for _ in range(40)])
    ref, fast = curves["float32"], curves["bfloat16"]
    assert ref[-1] < 0.7 * ref[0]
    rel = np.abs(fast - ref) / ref
    assert rel.mean() < 0.02 and rel.max() < 0.08, rel


def test_the_neighbour_table_matches_a_direct_search():
    ds = FakeDataset()
    sampler = GoalSampler(ds, "train", seed=0)
    index, train_traj = sampler.index, ds.split("train")
    t = np.arange(ds.arm_qpos.shape[1])
    for traj in train_traj[:3]:
        d = np.linalg.norm(ds.arm_qpos[index.traj, index.time][None] - ds.arm_qpos[traj][:, None], axis=-1)
        nearest = np.argmin(d, axis=1)  # (frames,): the nearest indexed frame, its own trajectory included
        assert np.array_equal(index.table[index.row[traj], t, 0], nearest)


def test_a_distance_kept_in_the_results_is_read_on_a_fresh_machine_with_no_dataset_collected(tmp_path, monkeypatch):
    """The Q-distance is named by its dataset's key (``dataset.Pending``: known before the data)
    and builds its goal sampler at its first batch: a machine with an empty cache whose results
    keep the model reads it and collects nothing; the machine that trained it collected."""
    from mbold.core import context
    from mbold.data.dataset import CollectConfig, Pending

    cfg = QConfig(iterations=2, batch_size=4, log_every=1, checkpoint_every=2, knn_frames=60)
    data = CollectConfig(task="reach", episodes=3, shard_size=3)

    def fitted(machine):
        monkeypatch.setenv("MBOLD_CACHE", str(tmp_path / machine))
        pending = Pending(data, workers=1)
        with context.using(models=str(tmp_path / "results" / "models"), progress=False):
            q, log = qfunction.fit("reach", pending, cfg)
        return pending, q, log

    first, q1, log1 = fitted("machine-1")
    second, q2, log2 = fitted("machine-2")
    assert first._collected is not None and second._collected is None
    assert not (tmp_path / "machine-2" / "datasets").exists()
    kept, read = q1.weights(), q2.weights()
    assert log2.equals(log1) and kept.keys() == read.keys() and all(torch.equal(kept[k], read[k]) for k in kept)


def test_each_release_choice_changes_its_field_alone_and_one_that_trains_the_same_is_refused():
    """``Choices.configs``: each variant is the base config with its change and nothing else;
    a variant that trains on the task as the base does (reaching has no k-NN negatives, a base
    already without CQL) stops with its name before anything is trained."""
    from dataclasses import asdict

    from mbold.distances.choices import CHOICES, Choices

    base = asdict(QConfig(iterations=10, clip_target=True))
    made = Choices(variants=tuple(CHOICES)).configs(base, "push")
    for name, cfg in made.items():
        changed = {k: v for k, v in asdict(cfg).items() if base[k] != v}
        assert changed == CHOICES[name], name
    with pytest.raises(ValueError, match="'no_knn_negatives'.*trains as the base distance does on reach"):
        Choices(variants=("density_gap", "no_knn_negatives")).configs(base, "reach")
    with pytest.raises(ValueError, match="'no_cql'"):
        Choices(variants=("no_cql",)).configs({**base, "cql": False}, "door")
    for wrong in (("no_such",), (), ("rewards_0_1", "rewards_0_1")):
        with pytest.raises(ValueError, match="Choices.variants must be distinct names among"):
            Choices(variants=wrong)
