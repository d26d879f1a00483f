"""B.1: RIG (Nair et al. 2018) as the appendix adapts it: soft actor-critic on the
latent codes of a beta-VAE that is trained offline and then frozen.

The VAE (``mbold.distances.vae`` with latent size 8 and beta = 1e-3, B.1) is trained
on frames of the offline dataset and encodes a frame s by its mean, z = mu(s). The
agent then learns online in the simulator, in an MDP whose observation is z, whose
goal z_g is drawn from the prior N(0, I) at each episode's start, and whose reward is

    r_t = -|| mu(s_{t+1}) - z_g ||_2,

over 30-step episodes from the task's random start states. Each transition is also
replayed with its goal replaced by the latent its episode ends in (B.1's relabeling:
Stable-Baselines3's ``HerReplayBuffer``, "final" strategy). SAC is Stable-Baselines3's
with every MLP 6 hidden layers wide 256 (B.1 makes RLKit's 2 layers 6) and
gamma = 0.95 (B.1); the rest are the library's defaults, which are RLKit's except
where ``RIGConfig`` says. Unlike the original RIG the VAE never sees online data
(B.1). At test time the goal is the goal image's latent mean and the policy acts
with its mean action.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
import pandas as pd

from mbold.core import context, settings
from mbold.learning import compute, train
from mbold.learning.sb3 import SB3Learner
from mbold.distances import vae
from mbold.envs import make
from mbold.evaluate import evaluate, summarise


@dataclass
class RIGConfig:
    """B.1's latent MDP and its SAC (Stable-Baselines3). The VAE is ``VAEConfig(latent=8,
    kl_weight=1e-3)``, trained by ``mbold.distances.vae.fit`` and passed in."""

    env_steps: int = settings.count(600_000)  # B.1: 600 epochs of RLKit's 1,000 exploration steps
    layers: int = settings.count(6)  # B.1: hidden layers of every MLP (RLKit: 2)
    width: int = settings.count(256)  # hidden units (RLKit and SB3: 256)
    gamma: float = settings.unit(0.95)  # B.1 (RLKit and SB3: 0.99)
    relabeled: int = settings.count(1)  # relabeled copies per real transition, goal = the episode's final latent (HER's n_sampled_goal)
    learning_starts: int = settings.natural(1000)  # random-action steps before the first update (RLKit's min_num_steps_before_training; SB3: 100)
    train_freq: int = settings.count(1)  # env steps per round of updates (SB3: 1; RLKit: 1,000, with as many updates)
    gradient_steps: int = settings.count(1)  # updates per round (one per env step, as RLKit's ratio)
    batch_size: int = settings.count(256)  # RLKit and SB3
    lr: float = settings.positive(3e-4)  # policy, critics and entropy temperature (RLKit and SB3)
    tau: float = settings.unit(0.005)  # Polyak rate of the target critics (RLKit and SB3)
    buffer_size: int = settings.count(1_000_000)  # RLKit and SB3
    eval_every: int = settings.count(20_010)  # env steps between learning-curve points (a multiple of 30)
    eval_goals: int = settings.count(20)  # test goals each learning-curve point acts on
    checkpoint_every: int = settings.count(10_020)  # env steps between checkpoints (a multiple of 30: an episode's end)

    def __post_init__(self):
        settings.check(self)
        for name in ("eval_every", "checkpoint_every"):
            if getattr(self, name) % EPISODE:
                raise ValueError(f"RIGConfig.{name} ({getattr(self, name)}) must be a multiple of the "
                                 f"{EPISODE}-step episode, so that points and checkpoints fall between episodes")


EPISODE = 30  # steps per episode (A.3)


@dataclass
class VAEConfig(vae.VAEConfig):
    """B.1's VAE: C.1's with a latent of 8 and a KL weight of 1e-3."""

    latent: int = 8
    kl_weight: float = 1e-3


def latent(vae, frames) -> np.ndarray:
    """Latent means (float32) of one uint8 frame (64, 64, 3) or of a batch of them."""
    frames = np.asarray(frames)
    one = frames.ndim == 3
    z = vae.embed(frames[None] if one else frames).float().cpu().numpy()
    return z[0] if one else z


class LatentGoalEnv(gym.Env):
    """A task seen through the frozen VAE: observation, achieved goal and desired goal
    are latent means; the goal is drawn from N(0, I) at reset unless ``options["goal"]``
    gives one; the other options go to the task (``state``: a start state)."""

    metadata = {"render_modes": []}

    def __init__(self, task: str, vae):
        self.task, self.vae, self.env = task, vae, make(task)
        self.dim = vae.cfg.latent
        box = gym.spaces.Box(-np.inf, np.inf, (self.dim,), np.float32)
        self.observation_space = gym.spaces.Dict({"observation": box, "achieved_goal": box, "desired_goal": box})
        self.action_space = self.env.action_space
        self.z = self.goal = np.zeros(self.dim, np.float32)

    def _obs(self) -> dict:
        return {"observation": self.z.copy(), "achieved_goal": self.z.copy(), "desired_goal": self.goal.copy()}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = dict(options or {})
        goal = options.pop("goal", None)
        frame, info = self.env.reset(seed=seed, options=options)
        self.z = latent(self.vae, frame)
        self.goal = np.asarray(self.np_random.standard_normal(self.dim) if goal is None else goal, np.float32)
        if self.goal.shape != (self.dim,):
            raise ValueError(f"LatentGoalEnv.reset: goal of shape {self.goal.shape}, expected ({self.dim},)")
        return self._obs(), info

    def step(self, action):
        frame, _, terminated, truncated, info = self.env.step(action)
        self.z = latent(self.vae, frame)
        return self._obs(), float(self.compute_reward(self.z, self.goal, info)), terminated, truncated, info

    def compute_reward(self, achieved_goal, desired_goal, info) -> np.ndarray:
        """B.1's reward, -||z - z_g||_2, over the last axis (HER calls it on batches)."""
        return -np.linalg.norm(np.asarray(achieved_goal) - np.asarray(desired_goal), axis=-1)

    def close(self):
        self.env.close()


class RIG:
    """The learned policy as a controller of ``mbold.evaluate``: the goal image and
    each frame encoded by the VAE, the SAC policy's mean action."""

    name = "rig"

    def __init__(self, model, vae):
        self.model, self.vae = model, vae
        self.goal = None

    def reset(self, env, goal: dict) -> None:
        self.goal = latent(self.vae, goal["goal_image"])

    def act(self, obs, info) -> np.ndarray:
        z = latent(self.vae, obs)
        action, _ = self.model.predict({"observation": z, "achieved_goal": z, "desired_goal": self.goal},
                                       deterministic=True)
        return action


def seconds_per_env_step(task: str, vae, steps: int = 300, seed: int = 0) -> float:
    """Wall seconds of one latent-MDP step without learning: physics, rendering and
    encoding, random actions."""
    env = LatentGoalEnv(task, vae)
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    t0 = time.perf_counter()
    for i in range(steps):
        _, _, _, truncated, _ = env.step(rng.uniform(-1.0, 1.0, 4))
        if truncated:
            env.reset()
    seconds = (time.perf_counter() - t0) / steps
    env.close()
    return seconds


def _sac(cfg: RIGConfig, env, seed: int, device):
    from stable_baselines3 import SAC, HerReplayBuffer

    # a buffer is allocated whole: one larger than the run's steps holds the same transitions, in more memory
    return SAC("MultiInputPolicy", env, learning_rate=cfg.lr, buffer_size=min(cfg.buffer_size, cfg.env_steps + 1),
               learning_starts=cfg.learning_starts, batch_size=cfg.batch_size, tau=cfg.tau, gamma=cfg.gamma,
               train_freq=cfg.train_freq, gradient_steps=cfg.gradient_steps,
               replay_buffer_class=HerReplayBuffer,
               replay_buffer_kwargs={"n_sampled_goal": cfg.relabeled, "goal_selection_strategy": "final"},
               policy_kwargs={"net_arch": [cfg.width] * cfg.layers, "optimizer_kwargs": {"fused": True}},
               seed=seed, device=device, verbose=0)


def fit(task: str, vae, dataset, goals: dict, cfg: RIGConfig | None = None, seed: int = 0) -> tuple[RIG, pd.DataFrame]:
    """SAC in the latent MDP of ``vae`` for ``cfg.env_steps`` steps, or the finished
    policy from the cache (keyed by ``cfg``, the VAE's config, the dataset and ``seed``),
    driven by ``mbold.learning.train`` (``mbold.learning.sb3``). Every ``eval_every``
    steps the log gets a row: env steps, SAC's updates, training seconds (the
    evaluations left out), the mean return of the last 10 episodes, the success rate
    on the first ``eval_goals`` test goals and SAC's last losses. A run stopped part
    way resumes from its last checkpoint (model and replay buffer); its later draws
    then differ from an uninterrupted run's."""
    cfg = cfg or RIGConfig()
    chunk = math.gcd(cfg.eval_every, cfg.checkpoint_every)  # env steps per update of the training loop
    eval_env = make(task)

    def test(learner) -> dict:
        with context.using(progress=False):
            rows = evaluate(task, RIG(learner.model, vae), goals, env=eval_env, limit=cfg.eval_goals)
        out = summarise(rows)
        return {**learner.steps(), "test_success": out["success_rate"], "test_goals": out["n_goals"]}

    learner, log = train.train(lambda dev: SB3Learner(_sac(cfg, LatentGoalEnv(task, vae), seed, dev), cfg.env_steps,
                                                      chunk),
                               lambda rng: None, cfg, dataset, seed, "policies", "rig", "RIG",
                               key={"vae": settings.keyed(vae.cfg), "vae_precision": compute.resolve(vae.cfg.precision,
                                                                                          compute.device())},
                               evaluate=test, evaluate_every=cfg.eval_every // chunk, code=__name__,
                               schedule=(-(-cfg.env_steps // chunk), cfg.eval_every // chunk,
                                         cfg.checkpoint_every // chunk))
    eval_env.close()
    return RIG(learner.model, vae), log
