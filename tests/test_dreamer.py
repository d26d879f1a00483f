"""B.2: Dreamer's KL with free nats, the lambda-return, one training step, its data."""
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from mbold.policies import dreamer


def test_the_kl_of_hand_made_gaussians_and_the_free_nats():
    # KL(N(1, 1) || N(0, 2)) per dimension: log 2 + (1 + 1) / 8 - 1/2 = 0.4431...
    q_mean, q_std = torch.ones(2, 3), torch.ones(2, 3)
    p_mean, p_std = torch.zeros(2, 3), torch.full((2, 3), 2.0)
    per_dim = np.log(2.0) + 2.0 / 8.0 - 0.5
    bounded, kl = dreamer.kl_with_free_nats(q_mean, q_std, p_mean, p_std, free_nats=3.0)
    assert kl.item() == pytest.approx(3 * per_dim, rel=1e-6)  # summed over dimensions, averaged over the batch
    assert bounded.item() == pytest.approx(3.0)  # 1.33 nats < 3: the free nats hold it
    q_mean.requires_grad_(True)
    bounded, kl = dreamer.kl_with_free_nats(q_mean, q_std, p_mean, p_std, free_nats=3.0)
    bounded.backward()
    assert torch.all(q_mean.grad == 0)  # no gradient below the free nats
    bounded, kl = dreamer.kl_with_free_nats(q_mean * 0 + 4.0, q_std, p_mean, p_std, free_nats=3.0)
    assert bounded.item() == pytest.approx(kl.item()) and kl.item() > 3.0
    same, _ = dreamer.kl_with_free_nats(p_mean, p_std, p_mean, p_std, free_nats=0.0)
    assert same.item() == pytest.approx(0.0, abs=1e-7)


def test_the_lambda_return_of_a_hand_made_sequence():
    reward = torch.tensor([1.0, 0.0, 2.0])
    value = torch.tensor([10.0, 4.0, 6.0])
    bootstrap = torch.tensor(8.0)
    g, lam = 0.5, 0.5
    # backwards: R_2 = 2 + g((1-lam) 8 + lam 8) = 6; R_1 = 0 + g((1-lam) 6 + lam 6) = 3;
    # R_0 = 1 + g((1-lam) 4 + lam 3) = 2.75
    out = dreamer.lambda_return(reward, value, bootstrap, g, lam)
    torch.testing.assert_close(out, torch.tensor([2.75, 3.0, 6.0]))
    # lam = 1: the discounted sum of rewards with the bootstrap at the end
    mc = dreamer.lambda_return(reward, value, bootstrap, g, 1.0)
    assert mc[0].item() == pytest.approx(1 + 0.5 * 0 + 0.25 * 2 + 0.125 * 8)
    # lam = 0: one-step targets
    td = dreamer.lambda_return(reward, value, bootstrap, g, 0.0)
    torch.testing.assert_close(td, torch.tensor([1 + 0.5 * 4, 0 + 0.5 * 6, 2 + 0.5 * 8]))


def tiny_dataset(task="reach", n=6):
    rng = np.random.default_rng(0)
    images = rng.integers(0, 255, (n, dreamer.FRAMES, 64, 64, 3), dtype=np.uint8)
    return SimpleNamespace(task=task, images=images, actions=rng.uniform(-1, 1, (n, 30, 4)).astype(np.float32),
                           ee_pos=rng.normal(size=(n, dreamer.FRAMES, 3)), split=lambda name: np.arange(n))


def test_sequences_carry_the_action_before_each_frame_and_rewards_to_a_frame_of_their_trajectory():
    ds = tiny_dataset()
    b = dreamer.sequences(ds, "train", np.random.default_rng(1), 5, 31, "pixel_mse")
    assert b["obs"].shape == (5, 31, 64, 64, 3) and b["prev_action"].shape == (5, 31, 4)
    assert np.all(b["prev_action"][:, 0] == 0)
    for i in range(5):
        traj = next(k for k in range(6) if np.array_equal(ds.images[k], b["obs"][i]))
        np.testing.assert_array_equal(b["prev_action"][i, 1:], ds.actions[traj])
        g = next(t for t in range(31) if np.array_equal(ds.images[traj, t], b["goal"][i]))
        assert b["reward"][i, g] == 0.0 and np.all(b["reward"][i] <= 0)
        expect = -((ds.images[traj] / 255.0 - ds.images[traj, g] / 255.0) ** 2).mean((1, 2, 3))
        np.testing.assert_allclose(b["reward"][i], expect, rtol=1e-5)
    e = dreamer.sequences(ds, "train", np.random.default_rng(1), 5, 31, "ee_distance")
    traj = next(k for k in range(6) if np.array_equal(ds.images[k], e["obs"][0]))
    g = next(t for t in range(31) if np.array_equal(ds.images[traj, t], e["goal"][0]))
    np.testing.assert_allclose(e["reward"][0], -np.linalg.norm(ds.ee_pos[traj] - ds.ee_pos[traj, g], axis=1), rtol=1e-5)


def test_one_training_step_lowers_the_model_loss_on_a_fixed_batch():
    torch.manual_seed(0)
    cfg = dreamer.DreamerConfig(batch_size=4, batch_length=8, imagine_starts=16, precision="float32",
                                units=32, value_layers=2, actor_layers=2)
    learner = dreamer.Dreamer(cfg)
    batch = dreamer.sequences(tiny_dataset(), "train", np.random.default_rng(0), 4, 8, "pixel_mse")
    before = [p.detach().clone() for p in learner.actor.net.parameters()]
    first = learner.update(batch)
    after_one = learner.model_loss(learner.tensors(batch))[1]["model/loss"]
    assert after_one < first["model/loss"]
    assert all(np.isfinite(v) for v in first.values())
    assert any(not torch.equal(a, b) for a, b in zip(before, learner.actor.net.parameters()))  # the actor learns too
    assert learner.updates == 1


def test_the_actor_loss_leaves_the_world_model_and_the_value_alone():
    torch.manual_seed(0)
    cfg = dreamer.DreamerConfig(batch_size=2, batch_length=4, horizon=3, units=16, value_layers=1, actor_layers=1)
    learner = dreamer.Dreamer(cfg)
    b = learner.tensors(dreamer.sequences(tiny_dataset(), "train", np.random.default_rng(0), 2, 4, "pixel_mse"))
    _, _, post = learner.model_loss(b)
    actor_loss, _, _ = learner.behaviour(post, b["goal"])
    actor_loss.backward()
    assert all(p.grad is None for p in learner.model.parameters())
    assert all(p.grad is None for p in learner.value.parameters())
    assert any(p.grad is not None and p.grad.abs().sum() > 0 for p in learner.actor.parameters())
    assert all(p.requires_grad for p in learner.model.parameters())  # unfrozen afterwards


def test_the_policy_acts_within_the_action_bounds_and_without_drawing_noise():
    torch.manual_seed(0)
    learner = dreamer.Dreamer(dreamer.DreamerConfig(units=16, value_layers=1, actor_layers=1))
    policy = dreamer.DreamerPolicy(learner)
    frames = tiny_dataset().images[0]
    policy.reset(None, {"goal_image": frames[-1]})
    state = torch.get_rng_state()
    actions = [policy.act(frames[t], {}) for t in range(3)]
    assert torch.equal(state, torch.get_rng_state())
    assert all(a.shape == (4,) and np.all(np.abs(a) <= 1) for a in actions)


@pytest.mark.parametrize("bad", [{"reward": "pixel"}, {"batch_length": 40}, {"horizon": 1}, {"gamma": 0.0}])
def test_bad_settings_are_refused_with_their_name(bad):
    with pytest.raises(ValueError, match=next(iter(bad))):
        dreamer.DreamerConfig(**bad)


def test_updates_flush_subnormal_floats_and_leave_the_mode_as_it_was():
    tiny = torch.tensor([1e-39])  # subnormal in float32
    with dreamer.denormals_flushed():
        assert (tiny * 1.0).item() == 0.0
    assert (tiny * 1.0).item() > 0.0
