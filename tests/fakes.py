"""Small stand-ins for a collected dataset and the runner's records, shared by the unit tests."""
import json

import numpy as np
import torch

from mbold.study import provenance


def runner_writes(path, **changes):
    """A record as the runner writes it (sealed): the one at ``path``, if any, with ``changes``."""
    record = {**(json.loads(path.read_text()) if path.exists() else {}), **changes}
    record.pop("seal", None)
    path.write_text(json.dumps({**record, "seal": provenance.seal(record)}))


def run_record(run, upstream: dict, **extra) -> dict:
    """What the runner records of ``run``'s inputs and code, for a record that is up to date."""
    return {"notebook": run.notebook, "task": run.task, "seed": run.seed, "inputs": run.inputs(), "code": run.code(),
            "fingerprint": run.fingerprint(), "upstream": upstream, **extra}


class FakeDataset:
    """Trajectories whose arm joint positions and images encode (trajectory, time)."""

    task = "reach"
    key = {"fake": True}

    def __init__(self, n=12, steps=30, seed=0):
        rng = np.random.default_rng(seed)
        self.actions = rng.uniform(-1, 1, (n, steps, 4)).astype(np.float32)
        self.arm_qpos = rng.normal(size=(n, steps + 1, 7)).astype(np.float32)
        self.images = np.zeros((n, steps + 1, 64, 64, 3), np.uint8)
        self.images[..., 0] = np.arange(n)[:, None, None, None]
        self.images[..., 1] = np.arange(steps + 1)[None, :, None, None]
        self._splits = {"train": np.arange(n - 2), "val": np.arange(n - 2, n)}

    def split(self, name):
        return self._splits[name]


def hand_batch(reached):
    """A batch of blank images (tensors) whose transitions reach their goals where ``reached`` says."""
    n = len(reached)
    img = np.zeros((n, 64, 64, 3), np.uint8)
    return {"obs": torch.as_tensor(img), "next_obs": torch.as_tensor(img), "goal": torch.as_tensor(img),
            "action": torch.zeros(n, 4), "reached": torch.as_tensor(reached)}


def toy_batch(n=16, seed=0):
    """A batch of random images and small actions (arrays), as ``GoalSampler.batch`` gives."""
    rng = np.random.default_rng(seed)
    img = rng.integers(0, 256, (n, 64, 64, 3), dtype=np.uint8)
    return {"obs": img, "next_obs": img, "goal": img[::-1].copy(),
            "action": rng.uniform(-0.3, 0.3, (n, 4)).astype(np.float32), "reached": rng.random(n) < 0.3}
