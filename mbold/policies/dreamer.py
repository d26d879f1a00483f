"""B.2: goal-conditioned Dreamer (Hafner et al. 2020), learned offline from the study's data.

World model (Dreamer's; not conditioned on the goal): a convolutional encoder
e_t = enc(o_t), a recurrent state-space model with deterministic state h_t (a GRU
of 200) and stochastic state s_t (a diagonal Gaussian of 30),

    h_t = GRU(h_{t-1}, [s_{t-1}, a_{t-1}]),   prior p(s_t | h_t),   posterior q(s_t | h_t, e_t),

a decoder p(o_t | h_t, s_t) (unit-variance Gaussian over pixels in [-0.5, 0.5]) and
a reward head p(r_t | h_t, s_t, g) (unit-variance Gaussian), trained on sequences of
the offline dataset with

    L_model = kl_scale * max(KL(q || p), free_nats) - log p(o_t | h_t, s_t) - log p(r_t | h_t, s_t, g),

the KL summed over the state's dimensions and everything averaged over batch and
time. Behaviour: from every posterior state of the batch the actor (tanh-Gaussian)
imagines `horizon` steps through the prior; the reward head and the value v(h, s, g)
score them and the lambda-return

    R_t = r_t + gamma * ((1 - lambda) * v_{t+1} + lambda * R_{t+1}),   R_H = v_H,

is maximised by the actor through the model's dynamics (its parameters held fixed)
and regressed by the value, both weighted by gamma^t. Goal conditioning (B.2): the
reward, value and actor networks each have their own convolutional goal encoder
([32, 64, 128, 256] filters, kernel 4) whose features join the network's input;
the value and the actor have 10 fully connected layers; gamma = 0.95. Each
sequence's goal is a frame of its own trajectory drawn uniformly (B.2), and the
reward is the negative pixel MSE to the goal image (B.2's default) or, on
reaching, the negative distance of the end effector to the goal's (B.2's second
variant). Everything else is Dreamer's public defaults (``DreamerConfig``).

The RSSM's prior and posterior, the encoder and the decoder are TorchRL's Dreamer
modules; they follow Dreamer's except that the state's standard deviation is
softplus clamped at 0.1 (Dreamer: softplus + 0.1) and the decoder's first linear
layer is followed by a ReLU. At test time the agent filters each frame through the
posterior (its mean) and acts with tanh of the actor's mean.
"""
from __future__ import annotations

import contextlib
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from mbold.core import context, settings
from mbold.envs import make
from mbold.evaluate import evaluate, summarise
from mbold.learning import compute, train

ACTION = 4  # the tasks' action size
FRAMES = 31  # frames per dataset trajectory (30 steps)
REWARDS = ("pixel_mse", "ee_distance")


@dataclass
class DreamerConfig(train.Schedule):
    """B.2's goal-conditioned Dreamer; the rest Dreamer's defaults (danijar/dreamer)."""

    reward: str = settings.one_of(REWARDS, "pixel_mse")  # B.2: "pixel_mse" (default) or "ee_distance" (reaching only)
    iterations: int = settings.count(2000)  # B.2: each one update of the model, the actor and the value on one batch
    batch_size: int = settings.count(50)  # Dreamer
    batch_length: int = 30  # steps per training sequence (Dreamer: 50; the dataset's trajectories have 30)
    deter: int = settings.count(200)  # Dreamer: GRU state
    stoch: int = settings.count(30)  # Dreamer: stochastic state
    hidden: int = settings.count(200)  # Dreamer: the RSSM's hidden layers
    units: int = settings.count(400)  # Dreamer: width of the reward, value and actor MLPs
    reward_layers: int = settings.count(2)  # Dreamer
    value_layers: int = settings.count(10)  # B.2 (Dreamer: 3)
    actor_layers: int = settings.count(10)  # B.2 (Dreamer: 4)
    depth: int = settings.count(32)  # Dreamer: filters of the first conv layer (32, 64, 128, 256; B.2's goal encoders too)
    free_nats: float = settings.natural(3.0)  # Dreamer
    kl_scale: float = settings.positive(1.0)  # Dreamer
    model_lr: float = settings.positive(6e-4)  # Dreamer
    actor_lr: float = settings.positive(8e-5)  # Dreamer
    value_lr: float = settings.positive(8e-5)  # Dreamer
    grad_clip: float = settings.positive(100.0)  # Dreamer: gradient norm clip of each optimiser
    horizon: int = settings.count(15, at_least=2)  # Dreamer: imagination steps
    gamma: float = settings.unit(0.95)  # B.2 (Dreamer: 0.99)
    lam: float = 0.95  # Dreamer: lambda of the return, in [0, 1]
    action_init_std: float = settings.positive(5.0)  # Dreamer: the actor's initial std before tanh
    imagine_starts: int = settings.natural(0)  # posterior states imagination starts from (0: every one of the batch, as Dreamer)
    log_every: int = settings.count(10)  # updates per row of the training log
    checkpoint_every: int = settings.count(100)  # updates per checkpoint

    def __post_init__(self):
        settings.check(self)
        if not 2 <= self.batch_length <= FRAMES:
            raise ValueError(f"DreamerConfig.batch_length must lie in [2, {FRAMES}], got {self.batch_length}")
        if not 0.0 <= self.lam <= 1.0:
            raise ValueError(f"DreamerConfig.lam must lie in [0, 1], got {self.lam}")


# --- the two pieces of mathematics ----------------------------------------------------
def kl_with_free_nats(post_mean, post_std, prior_mean, prior_std, free_nats: float):
    """(max(KL, free_nats), KL): KL(q || p) of diagonal Gaussians summed over the last
    axis and averaged over the rest; below ``free_nats`` the first has no gradient."""
    kl = (torch.log(prior_std / post_std) + (post_std ** 2 + (post_mean - prior_mean) ** 2) / (2 * prior_std ** 2)
          - 0.5).sum(-1).mean()
    return kl.clamp_min(free_nats), kl


def lambda_return(reward, value, bootstrap, gamma: float, lam: float):
    """R_t = r_t + gamma * ((1 - lam) * v_{t+1} + lam * R_{t+1}) over the first axis,
    with v_T = R_T = ``bootstrap`` after the last step."""
    next_value = torch.cat([value[1:], bootstrap[None]], 0)
    last, out = bootstrap, []
    for t in reversed(range(len(reward))):
        last = reward[t] + gamma * ((1.0 - lam) * next_value[t] + lam * last)
        out.append(last)
    return torch.stack(out[::-1])


# --- networks ---------------------------------------------------------------------------
def to_input(frames: torch.Tensor) -> torch.Tensor:
    """(..., 64, 64, 3) uint8 -> (..., 3, 64, 64) float in [-0.5, 0.5] (Dreamer's scaling)."""
    return frames.movedim(-1, -3).float().div(255.0).sub(0.5)


def mlp(inputs: int, layers: int, units: int, outputs: int) -> nn.Sequential:
    mods: list[nn.Module] = []
    for i in range(layers):
        mods += [nn.Linear(inputs if i == 0 else units, units), nn.ELU()]
    mods.append(nn.Linear(units if layers else inputs, outputs))
    return nn.Sequential(*mods)


class GoalNet(nn.Module):
    """An MLP on the model state and the features of a goal image from its own
    convolutional encoder (B.2)."""

    def __init__(self, cfg: DreamerConfig, layers: int, outputs: int):
        from torchrl.modules.models.model_based import ObsEncoder

        super().__init__()
        self.goal_encoder = ObsEncoder(channels=cfg.depth, num_layers=4, in_channels=3)
        self.net = mlp(cfg.stoch + cfg.deter + 32 * cfg.depth, layers, cfg.units, outputs)

    def goal(self, image: torch.Tensor) -> torch.Tensor:
        return self.goal_encoder(image)

    def forward(self, feat: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        return self.net(torch.cat([feat, goal], -1))


class Actor(GoalNet):
    """Dreamer's tanh-Gaussian action model, goal-conditioned."""

    def __init__(self, cfg: DreamerConfig):
        super().__init__(cfg, cfg.actor_layers, 2 * ACTION)
        self.raw_init_std = float(np.log(np.expm1(cfg.action_init_std)))

    def dist(self, feat, goal) -> tuple[torch.Tensor, torch.Tensor]:
        mean, std = self(feat, goal).chunk(2, -1)
        return 5.0 * torch.tanh(mean / 5.0), nn.functional.softplus(std + self.raw_init_std) + 1e-4

    def sample(self, feat, goal) -> torch.Tensor:
        mean, std = self.dist(feat, goal)
        return torch.tanh(mean + std * torch.randn_like(std))

    def mode(self, feat, goal) -> torch.Tensor:
        return torch.tanh(self.dist(feat, goal)[0])


class WorldModel(nn.Module):
    """Encoder, RSSM (prior and posterior), decoder (TorchRL's Dreamer modules) and the
    goal-conditioned reward head."""

    def __init__(self, cfg: DreamerConfig):
        from torchrl.data import Bounded
        from torchrl.modules.models.model_based import ObsDecoder, ObsEncoder, RSSMPosterior, RSSMPrior

        super().__init__()
        self.cfg = cfg
        self.encoder = ObsEncoder(channels=cfg.depth, num_layers=4, in_channels=3)
        self.prior = RSSMPrior(Bounded(-1.0, 1.0, shape=(ACTION,)), hidden_dim=cfg.hidden, rnn_hidden_dim=cfg.deter,
                               state_dim=cfg.stoch, action_dim=ACTION)
        self.posterior = RSSMPosterior(hidden_dim=cfg.hidden, state_dim=cfg.stoch, rnn_hidden_dim=cfg.deter,
                                       obs_embed_dim=32 * cfg.depth)
        self.decoder = ObsDecoder(channels=cfg.depth, num_layers=4, latent_dim=cfg.stoch + cfg.deter)
        self.reward = GoalNet(cfg, cfg.reward_layers, 1)

    def initial(self, n: int, device) -> tuple[torch.Tensor, torch.Tensor]:
        return torch.zeros(n, self.cfg.stoch, device=device), torch.zeros(n, self.cfg.deter, device=device)

    def observe(self, embed: torch.Tensor, prev_action: torch.Tensor, mean: bool = False) -> dict:
        """Filter time-major embeddings (T, B, E) and the actions before each frame
        (T, B, 4) from the zero state; ``mean``: the posterior's mean as the state."""
        s, h = self.initial(embed.shape[1], embed.device)
        keys = ("prior_mean", "prior_std", "post_mean", "post_std", "stoch", "deter")
        out: dict = {k: [] for k in keys}
        for t in range(len(embed)):
            pm, ps, _, h = self.prior(s, h, prev_action[t])
            qm, qs, s = self.posterior(h, embed[t], noise=torch.zeros_like(pm) if mean else None)
            for k, v in zip(keys, (pm, ps, qm, qs, s, h)):
                out[k].append(v)
        return {k: torch.stack(v) for k, v in out.items()}

    def imagine(self, s, h, actions: torch.Tensor, mean: bool = False) -> tuple[torch.Tensor, torch.Tensor]:
        """Prior rollout from (s, h) with given actions (T, B, 4): the states (T, B, .)."""
        ss, hs = [], []
        for a in actions:
            pm, _, s, h = self.prior(s, h, a)
            if mean:
                s = pm
            ss.append(s), hs.append(h)
        return torch.stack(ss), torch.stack(hs)


@contextlib.contextmanager
def denormals_flushed():
    """Subnormal floats computed as zero within (the CPU's flush-to-zero mode): the
    model's tiny rewards and gradients otherwise turn subnormal during training and
    an update on the CPU becomes about five times slower."""
    torch.set_flush_denormal(True)
    try:
        yield
    finally:
        torch.set_flush_denormal(False)


@contextlib.contextmanager
def frozen(*modules: nn.Module):
    """Gradients flow through these modules but none accumulate on their parameters."""
    params = [p for m in modules for p in m.parameters() if p.requires_grad]
    for p in params:
        p.requires_grad_(False)
    try:
        yield
    finally:
        for p in params:
            p.requires_grad_(True)


# --- the learner ------------------------------------------------------------------------
class Dreamer:
    """World model, actor and value with their three optimisers, in the shape
    ``mbold.learning.train.loop`` drives (``update``, ``checkpoint``, ``restore``)."""

    def __init__(self, cfg: DreamerConfig | None = None, device=None):
        self.cfg = cfg or DreamerConfig()
        self.device = torch.device(device or "cpu")
        self.model = WorldModel(self.cfg).to(self.device)
        self.actor = Actor(self.cfg).to(self.device)
        self.value = GoalNet(self.cfg, self.cfg.value_layers, 1).to(self.device)
        self.net = nn.ModuleDict({"model": self.model, "actor": self.actor, "value": self.value})
        self.opts = {name: torch.optim.Adam(m.parameters(), lr=lr, fused=True)
                     for name, m, lr in (("model", self.model, self.cfg.model_lr), ("actor", self.actor, self.cfg.actor_lr),
                                         ("value", self.value, self.cfg.value_lr))}
        self.updates = 0

    def tensors(self, batch: dict) -> dict:
        return {k: torch.as_tensor(np.asarray(v), device=self.device) for k, v in batch.items()}

    def _step(self, name: str, loss: torch.Tensor) -> float:
        opt = self.opts[name]
        opt.zero_grad(set_to_none=True)
        loss.backward()
        norm = torch.nn.utils.clip_grad_norm_(self.net[name].parameters(), self.cfg.grad_clip)
        opt.step()
        return float(norm)

    def model_loss(self, b: dict) -> tuple[torch.Tensor, dict, dict]:
        cfg = self.cfg
        obs = to_input(b["obs"]).transpose(0, 1)  # (T, B, 3, 64, 64)
        post = self.model.observe(self.model.encoder(obs), b["prev_action"].float().transpose(0, 1))
        recon = self.model.decoder(post["stoch"], post["deter"])
        image_nll = 0.5 * ((recon.float() - obs) ** 2).sum((2, 3, 4)).mean()
        feat = torch.cat([post["stoch"], post["deter"]], -1)
        goal = self.model.reward.goal(to_input(b["goal"]))
        reward = self.model.reward(feat, goal.expand(len(feat), -1, -1)).squeeze(-1).float()
        reward_nll = 0.5 * ((reward - b["reward"].float().transpose(0, 1)) ** 2).mean()
        div, kl = kl_with_free_nats(post["post_mean"].float(), post["post_std"].float(), post["prior_mean"].float(),
                                    post["prior_std"].float(), cfg.free_nats)
        loss = cfg.kl_scale * div + image_nll + reward_nll
        info = {"model/loss": loss.item(), "model/image_nll": image_nll.item(), "model/reward_nll": reward_nll.item(),
                "model/kl": kl.item()}
        return loss, info, post

    def behaviour(self, post: dict, goal_images: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, dict]:
        """Imagination from the (detached) posterior states: the actor's loss, the value's
        features and targets."""
        cfg = self.cfg
        T, B = post["stoch"].shape[:2]
        s, h = post["stoch"].detach().float().reshape(T * B, -1), post["deter"].detach().float().reshape(T * B, -1)
        rows = torch.arange(T * B, device=self.device) % B  # (t, b) flattened row-major: the goal of sequence b
        if cfg.imagine_starts and cfg.imagine_starts < T * B:
            keep = torch.randperm(T * B, device=self.device)[:cfg.imagine_starts]
            s, h, rows = s[keep], h[keep], rows[keep]
        goal_in = to_input(goal_images)
        with frozen(self.model, self.value):
            g_actor = self.actor.goal(goal_in)[rows]
            g_reward, g_value = self.model.reward.goal(goal_in)[rows], self.value.goal(goal_in)[rows]
            feats = []
            for _ in range(cfg.horizon):
                a = self.actor.sample(torch.cat([s, h], -1).detach(), g_actor)
                _, _, s, h = self.model.prior(s, h, a)
                feats.append(torch.cat([s, h], -1))
            imag = torch.stack(feats)  # (H, N, stoch + deter)
            reward = self.model.reward(imag, g_reward.expand(len(imag), -1, -1)).squeeze(-1)
            value = self.value(imag, g_value.expand(len(imag), -1, -1)).squeeze(-1)
            returns = lambda_return(reward[:-1], value[:-1], value[-1], cfg.gamma, cfg.lam)
            weight = cfg.gamma ** torch.arange(cfg.horizon - 1, device=self.device, dtype=returns.dtype)[:, None]
            actor_loss = -(weight * returns).mean()
        info = {"actor/loss": actor_loss.item(), "imagined/return": returns[0].mean().item(),
                "imagined/reward": reward.mean().item()}
        return actor_loss, (imag.detach(), rows, returns.detach(), weight), info

    def update(self, batch: dict) -> dict:
        with denormals_flushed():
            return self._update(batch)

    def _update(self, batch: dict) -> dict:
        b = self.tensors(batch)
        self.net.train()
        with compute.autocast(self.cfg.precision, self.device):
            loss, info, post = self.model_loss(b)
        info["model/grad_norm"] = self._step("model", loss)
        actor_loss, (imag, rows, returns, weight), more = self.behaviour(post, b["goal"])
        info.update(more, **{"actor/grad_norm": self._step("actor", actor_loss)})
        g_value = self.value.goal(to_input(b["goal"]))[rows]
        pred = self.value(imag[:-1], g_value.expand(len(imag) - 1, -1, -1)).squeeze(-1)
        value_loss = 0.5 * (weight * (pred - returns) ** 2).mean()
        info["value/loss"] = value_loss.item()
        info["value/grad_norm"] = self._step("value", value_loss)
        self.updates += 1
        return info

    def checkpoint(self) -> dict:
        return {"net": self.net.state_dict(), "opts": {k: o.state_dict() for k, o in self.opts.items()},
                "updates": self.updates}

    def restore(self, ckpt: dict) -> None:
        self.net.load_state_dict(ckpt["net"])
        for k, o in self.opts.items():
            o.load_state_dict(ckpt["opts"][k])
        self.updates = ckpt["updates"]

    def eval(self):
        self.net.eval()
        return self

    # no ``weights``: Dreamer (11.7M parameters at B.2's sizes, 47 MB) is trained and evaluated within one b2
    # run, and stays in the cache alone

    # --- what the notebook shows ----------------------------------------------------------
    @torch.no_grad()
    def open_loop(self, obs, prev_action, context: int = 5) -> np.ndarray:
        """Frames (B, T, 64, 64, 3) uint8: reconstructions of the first ``context``
        frames, then the prior's predictions from the dataset's actions (means)."""
        self.net.eval()
        b = self.tensors({"obs": obs, "prev_action": prev_action})
        x = to_input(b["obs"]).transpose(0, 1)
        a = b["prev_action"].float().transpose(0, 1)
        post = self.model.observe(self.model.encoder(x[:context]), a[:context], mean=True)
        s, h = self.model.imagine(post["stoch"][-1], post["deter"][-1], a[context:], mean=True)
        stoch, deter = torch.cat([post["stoch"], s]), torch.cat([post["deter"], h])
        frames = self.model.decoder(stoch, deter).float().add(0.5).clamp(0, 1).mul(255).round()
        return frames.to(torch.uint8).movedim(-3, -1).transpose(0, 1).cpu().numpy()


class DreamerPolicy:
    """The controller of ``mbold.evaluate``: each frame filtered through the posterior
    (its mean), the action tanh of the actor's mean towards the goal image."""

    name = "dreamer"

    def __init__(self, learner: Dreamer):
        self.learner = learner

    @torch.no_grad()
    def reset(self, env, goal: dict) -> None:
        lr = self.learner
        lr.net.eval()
        self.s, self.h = lr.model.initial(1, lr.device)
        self.a = torch.zeros(1, ACTION, device=lr.device)
        self.g = lr.actor.goal(to_input(torch.as_tensor(goal["goal_image"][None], device=lr.device)))

    @torch.no_grad()
    def act(self, obs, info) -> np.ndarray:
        m = self.learner.model
        e = m.encoder(to_input(torch.as_tensor(np.asarray(obs)[None], device=self.learner.device)))
        still = torch.zeros_like(self.s)  # no draw: the posterior's mean is the state
        _, _, _, self.h = m.prior(self.s, self.h, self.a, noise=still)
        _, _, self.s = m.posterior(self.h, e, noise=still)
        self.a = self.learner.actor.mode(torch.cat([self.s, self.h], -1), self.g)
        return self.a[0].cpu().numpy().astype(np.float64)


# --- data and training ------------------------------------------------------------------
def sequences(dataset, split: str, rng: np.random.Generator, n: int, length: int, reward: str) -> dict:
    """``n`` training sequences of ``length`` frames from trajectories of ``split``:
    frames, the action before each frame (zero before the first), a goal frame of the
    same trajectory drawn uniformly, and each frame's reward towards it."""
    traj = rng.choice(dataset.split(split), size=n)
    t0 = rng.integers(0, FRAMES - length + 1, size=n)
    idx = t0[:, None] + np.arange(length)
    obs = dataset.images[traj[:, None], idx]
    actions = np.asarray(dataset.actions[traj], np.float32)  # (n, 30, 4)
    prev = np.concatenate([np.zeros((n, 1, ACTION), np.float32), actions], 1)[np.arange(n)[:, None], idx]
    g = rng.integers(0, FRAMES, size=n)
    goal = dataset.images[traj, g]
    if reward == "pixel_mse":
        diff = obs.astype(np.float32) / 255.0 - goal[:, None].astype(np.float32) / 255.0
        r = -(diff ** 2).mean((2, 3, 4))
    else:
        r = -np.linalg.norm(dataset.ee_pos[traj[:, None], idx] - dataset.ee_pos[traj, g][:, None], axis=-1)
    return {"obs": obs, "prev_action": prev, "goal": goal, "reward": r.astype(np.float32)}


def fit(dataset, cfg: DreamerConfig | None = None, seed: int = 0, goals: dict | None = None, curve_goals: int = 0,
        curve_every: int = 0):
    """Dreamer of ``cfg`` trained on the train split (or loaded from the cache). With
    ``goals``, every ``curve_every`` updates the log gets the success rate on the first
    ``curve_goals`` of them (``test_success``). Returns (learner in eval mode, log)."""
    cfg = cfg or DreamerConfig()
    if cfg.reward == "ee_distance" and dataset.task != "reach":
        raise ValueError(f"DreamerConfig.reward 'ee_distance' is B.2's reaching variant; the task is {dataset.task!r}")
    test = None
    if goals is not None and curve_goals and curve_every:
        env = make(dataset.task)

        def test(learner) -> dict:
            with context.using(progress=False):
                rows = evaluate(dataset.task, DreamerPolicy(learner), goals, env=env, limit=curve_goals)
            return {"test_success": summarise(rows)["success_rate"]}

    return train.train(lambda dev: Dreamer(cfg, dev),
                       lambda rng: sequences(dataset, "train", rng, cfg.batch_size, cfg.batch_length, cfg.reward),
                       cfg, dataset, seed, "policies", "dreamer", f"Dreamer ({cfg.reward})", evaluate=test,
                       evaluate_every=curve_every if test else 0)
