"""B.1: RIG's latent MDP (reward, prior goals, relabeling with the final latent) and SAC."""
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from mbold.policies import rig


@dataclass
class CodeConfig:
    latent: int = 8
    precision: str = "float32"


class PixelCode:
    """A stand-in VAE: the code of a frame is its mean pixel value in 8 row bands."""

    cfg = CodeConfig()

    def embed(self, frames):
        x = torch.as_tensor(np.asarray(frames)).float() / 255.0
        return x.reshape(len(x), 8, -1).mean(-1)


def test_the_reward_is_the_negative_latent_distance():
    env = rig.LatentGoalEnv("reach", PixelCode())
    achieved = np.array([[0.0] * 8, [1.0] * 8, [3.0, 4.0] + [0.0] * 6])
    desired = np.array([[0.0] * 8, [0.0] * 8, [0.0] * 8])
    np.testing.assert_allclose(env.compute_reward(achieved, desired, None), [0.0, -np.sqrt(8.0), -5.0])
    goal = np.arange(8, dtype=np.float32) / 10.0
    obs, _ = env.reset(seed=0, options={"goal": goal})
    np.testing.assert_array_equal(obs["desired_goal"], goal)
    obs, reward, terminated, truncated, _ = env.step(np.array([1.0, 0.0, 0.0, 0.0]))
    code = PixelCode().embed(env.env.render()[None])[0].numpy()
    np.testing.assert_allclose(obs["observation"], code, rtol=1e-6)
    np.testing.assert_array_equal(obs["achieved_goal"], obs["observation"])
    assert reward == pytest.approx(-np.linalg.norm(code - goal), rel=1e-5)
    assert not terminated and not truncated
    env.close()


def test_goals_are_drawn_from_the_prior_at_each_reset():
    env = rig.LatentGoalEnv("reach", PixelCode())
    env.reset(seed=3)
    goals = np.array([env.reset()[0]["desired_goal"] for _ in range(300)])
    assert abs(goals.mean()) < 0.05 and abs(goals.std() - 1.0) < 0.05
    with pytest.raises(ValueError, match="goal of shape"):
        env.reset(options={"goal": np.zeros(3)})
    env.close()


def test_relabeled_transitions_take_the_final_latent_as_goal():
    env = rig.LatentGoalEnv("reach", PixelCode())
    cfg = rig.RIGConfig(env_steps=60, learning_starts=1000, eval_every=30, checkpoint_every=30)
    model = rig._sac(cfg, env, seed=0, device=torch.device("cpu"))
    model.learn(60)  # two episodes of random actions, no update
    buf = model.replay_buffer
    assert buf.pos == 60 and model._n_updates == 0
    prior = buf.observations["desired_goal"][[0, 30], 0]  # each episode's goal from the prior
    final = buf.next_observations["achieved_goal"][[29, 59], 0]  # the latent each episode ends in
    assert np.all(buf.observations["desired_goal"][:30, 0] == prior[0])
    s = buf.sample(400)
    desired, achieved_next = s.observations["desired_goal"].numpy(), s.next_observations["achieved_goal"].numpy()
    is_final = np.array([np.any(np.all(np.isclose(d, final), axis=1)) for d in desired])
    is_prior = np.array([np.any(np.all(np.isclose(d, prior), axis=1)) for d in desired])
    assert np.all(is_final | is_prior)
    assert 0.35 < is_final.mean() < 0.65  # one relabeled copy per real transition
    np.testing.assert_allclose(s.rewards.numpy()[:, 0], -np.linalg.norm(achieved_next - desired, axis=1), rtol=1e-5)
    env.close()


def test_one_sac_update_changes_the_policy_and_its_losses_are_finite():
    env = rig.LatentGoalEnv("reach", PixelCode())
    cfg = rig.RIGConfig(env_steps=62, learning_starts=60, layers=2, width=32, batch_size=16,
                        eval_every=30, checkpoint_every=30)
    model = rig._sac(cfg, env, seed=0, device=torch.device("cpu"))
    model.learn(60)
    before = [p.detach().clone() for p in model.actor.parameters()]
    model.learn(2, reset_num_timesteps=False)
    assert model._n_updates == 2
    assert any(not torch.equal(a, b) for a, b in zip(before, model.actor.parameters()))
    losses = {k: v for k, v in model.logger.name_to_value.items() if k.startswith("train/")}
    assert {"train/actor_loss", "train/critic_loss", "train/ent_coef"} <= set(losses)
    assert all(np.isfinite(v) for v in losses.values())
    assert len(model.actor.latent_pi) == 2 * 2  # two hidden layers, each Linear + ReLU
    env.close()


@pytest.mark.parametrize("bad", [{"eval_every": 45}, {"checkpoint_every": 100}, {"env_steps": 0}, {"gamma": 1.5}])
def test_bad_settings_are_refused_with_their_name(bad):
    with pytest.raises(ValueError, match=next(iter(bad))):
        rig.RIGConfig(**bad)


def test_sac_is_trained_by_the_study_loop_resumed_from_its_checkpoint_and_then_loaded(tmp_path, monkeypatch):
    from mbold.data.testgoals import GoalConfig, make_goals
    from mbold.envs import make
    from mbold.learning import sb3, train
    from mbold.study.session import LearnerCosts

    monkeypatch.setenv("MBOLD_CACHE", str(tmp_path))
    env = make("reach")
    goals = make_goals(GoalConfig(task="reach", n_goals=1), env)
    env.close()
    dataset = SimpleNamespace(task="reach", key={"stand-in": 1})
    cfg = rig.RIGConfig(env_steps=120, learning_starts=60, layers=2, width=32, batch_size=16, eval_every=60,
                        eval_goals=1, checkpoint_every=60)
    learn = sb3.SB3Learner.update
    calls = []

    def stop_after_one(self, batch=None):  # the machine goes away after the first checkpoint
        calls.append(self.model.num_timesteps)
        if len(calls) == 2 and not (tmp_path / "resumed").exists():
            raise KeyboardInterrupt
        return learn(self, batch)

    monkeypatch.setattr(sb3.SB3Learner, "update", stop_after_one)
    with pytest.raises(KeyboardInterrupt):
        rig.fit("reach", PixelCode(), dataset, goals, cfg)
    [run_dir] = (tmp_path / "policies").iterdir()
    assert (run_dir / "checkpoint.pt").exists() and not (run_dir / "model.pt").exists()
    (tmp_path / "resumed").touch()
    with LearnerCosts() as costs:
        policy, log = rig.fit("reach", PixelCode(), dataset, goals, cfg)
    assert calls[-1] == 60  # the second call started from the checkpoint's 60 steps
    assert list(log["env_steps"]) == [60, 120] and log["sac_updates"].iloc[-1] == 60
    assert {"critic_loss", "actor_loss", "test_success", "return"} <= set(log.columns)
    assert not (run_dir / "checkpoint.pt").exists()
    assert "buffer" not in train._load(run_dir / "model.pt", "cpu")["learner"]  # a finished model keeps no buffer
    with LearnerCosts() as again:
        loaded, log2 = rig.fit("reach", PixelCode(), dataset, goals, cfg)
    [first], [second] = costs.learners, again.learners
    assert first["trained_here"] and not second["trained_here"] and first["count"] == "env_steps"
    assert first["updates"] == second["updates"] == 120 and first["parameters"] == second["parameters"] > 0
    env = rig.LatentGoalEnv("reach", PixelCode())
    z, _ = env.reset(seed=0)
    a1 = policy.model.predict(z, deterministic=True)[0]
    a2 = loaded.model.predict(z, deterministic=True)[0]
    np.testing.assert_array_equal(a1, a2)
    # kept in a models folder (the policy's actor alone), then read on a machine whose cache is empty
    from mbold.core import context

    with context.using(models=str(tmp_path / "models")):
        rig.fit("reach", PixelCode(), dataset, goals, cfg)
        monkeypatch.setenv("MBOLD_CACHE", str(tmp_path / "empty"))
        with LearnerCosts() as third:
            elsewhere, _ = rig.fit("reach", PixelCode(), dataset, goals, cfg)
    assert not third.learners[0]["trained_here"] and not (tmp_path / "empty" / "policies").exists()
    np.testing.assert_array_equal(elsewhere.model.predict(z, deterministic=True)[0], a1)
    env.close()
