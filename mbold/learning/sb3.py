"""A Stable-Baselines3 algorithm in the shape ``mbold.learning.train`` drives.

``train.loop`` counts updates; an online algorithm counts environment steps. Here
one update is ``chunk`` environment steps of the algorithm's own ``learn`` (its
rollouts and gradient steps as it schedules them), so that the study's one
training loop gives it what every other learner has: the progress bar, the stop
on a loss that is not finite, the log, checkpoints and resuming, and the measured
cost, counted in environment steps.

A checkpoint is the algorithm's own archive (``model.save``) with, until training
ends, its replay buffer (``save_replay_buffer``); a finished learner keeps no
buffer. A resumed run's later random draws differ from an unbroken run's (the
environments' and the buffer's sampling states are not in the archive).
"""
from __future__ import annotations

import io

LOSSES = ("actor_loss", "critic_loss", "ent_coef", "ent_coef_loss", "loss", "policy_loss", "value_loss")


class SB3Learner:
    count = "env_steps"  # the config's field the measured cost is per, and the log's column
    column = "env_steps"

    def __init__(self, model, total: int, chunk: int):
        if total < 1 or chunk < 1:
            raise ValueError(f"SB3Learner: total ({total}) and chunk ({chunk}) environment steps must be positive")
        self.model, self.total, self.chunk = model, total, chunk
        self.device = model.device
        self._optimisers()

    @property
    def updates(self) -> int:
        """The ``train.loop`` updates that ``total`` environment steps take."""
        return -(-self.total // self.chunk)

    def _optimisers(self) -> None:
        """The optimisers of the policy's parts (and of SAC's entropy temperature), as
        attributes ``train.trained_parameters`` counts."""
        found = {name: m.optimizer for name, m in self.model.policy.named_children() if hasattr(m, "optimizer")}
        if hasattr(self.model.policy, "optimizer"):
            found["policy"] = self.model.policy.optimizer
        if getattr(self.model, "ent_coef_optimizer", None) is not None:
            found["ent_coef"] = self.model.ent_coef_optimizer
        self.optimisers = found

    def update(self, batch=None) -> dict:
        """``chunk`` more environment steps (fewer at the end); the algorithm's last losses."""
        steps = min(self.chunk, self.total - self.model.num_timesteps)
        if steps > 0:
            self.model.learn(steps, reset_num_timesteps=False, log_interval=None)
        logged = self.model.logger.name_to_value
        return {k.split("/", 1)[1]: float(v) for k, v in logged.items()
                if k.startswith("train/") and k.split("/", 1)[1] in LOSSES}

    def steps(self) -> dict:
        """Where training is: environment steps, gradient updates, the mean return of
        the last 10 episodes."""
        recent = [e["r"] for e in list(self.model.ep_info_buffer or [])[-10:]]
        return {"env_steps": int(self.model.num_timesteps), "sac_updates": int(self.model._n_updates),
                "return": float(sum(recent) / len(recent)) if recent else float("nan")}

    def checkpoint(self) -> dict:
        archive = io.BytesIO()
        self.model.save(archive)
        out = {"model": archive.getvalue()}
        if self.model.num_timesteps < self.total:
            buffer = io.BytesIO()
            self.model.save_replay_buffer(buffer)
            out["buffer"] = buffer.getvalue()
        return out

    def restore(self, ckpt: dict) -> None:
        env = self.model.get_env()
        self.model = type(self.model).load(io.BytesIO(ckpt["model"]), env=env, device=self.device)
        if "buffer" in ckpt:
            self.model.load_replay_buffer(io.BytesIO(ckpt["buffer"]))
        self._optimisers()

    def eval(self):
        self.model.policy.set_training_mode(False)
        return self

    def weights(self) -> dict:
        """What acting reads: the policy's actor (its mean action), no critics, replay
        buffer or optimisers."""
        return {k: v for k, v in self.model.policy.state_dict().items() if k.startswith("actor.")}

    def load_weights(self, weights: dict) -> None:
        missing, unexpected = self.model.policy.load_state_dict(weights, strict=False)
        if unexpected or any(k.startswith("actor.") for k in missing):
            raise ValueError(f"SB3Learner.load_weights: not this policy's actor (unexpected {unexpected[:3]}, "
                             f"missing {[k for k in missing if k.startswith('actor.')][:3]})")
