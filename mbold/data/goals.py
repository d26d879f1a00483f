"""A.1: the goals a goal-conditioned learner is trained with.

A training example is a dataset transition (s_t, a_t, s_{t+1}) of trajectory i
and a goal image g, drawn by one of two strategies:

- future goal (hindsight relabeling): g is frame t_g of the same trajectory with
  t_g = min(t + 1 + G, T), G ~ Geometric(p) on {0, 1, 2, ...} (Table 2: p = 0.3),
  T = 30 the trajectory's last frame. The goal is reached by this transition when
  t_g = t + 1, which happens with probability p.
- negative goal: draw a future goal as above, then replace it by the frame of
  another trajectory whose arm joint positions are nearest (l2) to it. The frame
  shows the arm where the goal had it but the objects elsewhere, so the learner
  must look at the objects; such a goal is never reached by the transition. The
  nearest neighbours are found with a FAISS index over up to 200,000 frames of
  the split (A.1).

A batch holds equal numbers of both (Table 2's 64: 32 + 32); either strategy can
be switched off, and the batch is then all of the other. With ``shared`` (the
authors' release; A.1 does not say) the negatives are the future half's own
transitions with only the goal swapped, so each state is seen with one real and
one negative goal; otherwise they are drawn independently.
"""
from __future__ import annotations

import numpy as np

T_LAST = 30  # index of a trajectory's last frame (30 steps, 31 frames)


def future_goal_times(rng: np.random.Generator, t: np.ndarray, p: float, t_last: int = T_LAST) -> np.ndarray:
    """t_g = min(t + 1 + G, t_last), G ~ Geometric(p) counted from 0."""
    return np.minimum(t + rng.geometric(p, size=np.shape(t)), t_last)


class KnnIndex:
    """Exact l2 nearest neighbours in arm-joint space over a subset of frames.

    A training run asks for the neighbours of many more goals than there are
    frames (15,000 batches of 32 against 83,700 frames on the cpu preset), and FAISS
    takes the same time per query in a batch of 32 as in one of thousands, so the
    ``k`` nearest indexed frames of every frame of ``trajectories`` (the frames goals
    are drawn from) are searched once, when the index is built, and looked up."""

    def __init__(self, arm_qpos: np.ndarray, trajectories: np.ndarray, max_frames: int,
                 rng: np.random.Generator, k: int = 16, chunk: int = 8192):
        import faiss

        n_frames, dim = arm_qpos.shape[1], arm_qpos.shape[-1]
        trajectories = np.asarray(trajectories)
        frames = len(trajectories) * n_frames
        pick = np.sort(rng.choice(frames, size=min(max_frames, frames), replace=False))
        self.traj = trajectories[pick // n_frames]
        self.time = pick % n_frames
        keys = np.ascontiguousarray(arm_qpos[self.traj, self.time], dtype=np.float32)
        index = faiss.IndexFlatL2(dim)
        index.add(keys)
        queries = np.asarray(arm_qpos[trajectories], dtype=np.float32).reshape(frames, dim)
        k = min(k, len(keys))
        self.table = np.concatenate([index.search(np.ascontiguousarray(queries[i:i + chunk]), k)[1]
                                     for i in range(0, frames, chunk)]).reshape(len(trajectories), n_frames, k)
        self.row = np.full(int(trajectories.max()) + 1, -1)
        self.row[trajectories] = np.arange(len(trajectories))

    def __len__(self) -> int:
        return len(self.traj)

    def nearest_elsewhere(self, query_traj: np.ndarray, query_t: np.ndarray,
                          rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """For each query frame (trajectory, time), the nearest indexed frame (by arm
        joint positions) of a different trajectory, as (trajectory, time) arrays. If
        all k nearest share the query's trajectory, a random indexed frame of another one."""
        query_traj = np.asarray(query_traj)
        idx = self.table[self.row[query_traj], np.asarray(query_t)]
        other = self.traj[idx] != query_traj[:, None]
        first = np.argmax(other, axis=1)
        chosen = idx[np.arange(len(idx)), first]
        for row in np.flatnonzero(~other.any(axis=1)):
            candidates = np.flatnonzero(self.traj != query_traj[row])
            chosen[row] = rng.choice(candidates)
        return self.traj[chosen], self.time[chosen]


class GoalSampler:
    """Draws (transition, goal) index pairs from the trajectories of one split.

    ``sample(rng, n)`` returns a dict of integer arrays ``traj, t`` (the
    transition's trajectory and step), ``goal_traj, goal_t`` (the goal frame) and
    the booleans ``reached`` (the transition reaches the goal) and ``negative``."""

    def __init__(self, dataset, split: str = "train", p: float = 0.3, future: bool = True,
                 negatives: bool = True, knn_frames: int = 200_000, seed: int = 0, shared: bool = True):
        if not (future or negatives):
            raise ValueError("GoalSampler: at least one of future and negatives must be on")
        if not 0 < p <= 1:
            raise ValueError(f"GoalSampler: p must be in (0, 1], got {p}")
        self.dataset, self.p, self.use_future, self.use_negatives = dataset, p, future, negatives
        self.shared = shared
        self.trajectories = dataset.split(split)
        if len(self.trajectories) < 2 and negatives:
            raise ValueError(f"GoalSampler: negative goals need 2 or more trajectories in split {split!r}")
        self.steps = dataset.actions.shape[1]
        self.index = (KnnIndex(dataset.arm_qpos, self.trajectories, knn_frames,
                               np.random.default_rng(np.random.SeedSequence([seed, 7])))
                      if negatives else None)

    def future(self, rng: np.random.Generator, n: int) -> dict:
        traj = rng.choice(self.trajectories, size=n)
        t = rng.integers(0, self.steps, size=n)
        goal_t = future_goal_times(rng, t, self.p, self.steps)
        return {"traj": traj, "t": t, "goal_traj": traj.copy(), "goal_t": goal_t,
                "reached": goal_t == t + 1, "negative": np.zeros(n, bool)}

    def negative_of(self, s: dict, rng: np.random.Generator) -> dict:
        """``s`` (future goals) with each goal replaced by its k-NN frame elsewhere."""
        n = len(s["traj"])
        goal_traj, goal_t = self.index.nearest_elsewhere(s["traj"], s["goal_t"], rng)
        return {**s, "goal_traj": goal_traj, "goal_t": goal_t, "reached": np.zeros(n, bool),
                "negative": np.ones(n, bool)}

    def negative(self, rng: np.random.Generator, n: int) -> dict:
        return self.negative_of(self.future(rng, n), rng)

    def sample(self, rng: np.random.Generator, n: int) -> dict:
        if self.use_future and self.use_negatives:
            fut = self.future(rng, n - n // 2)
            if self.shared:
                neg = self.negative_of({k: v[:n // 2] for k, v in fut.items()}, rng)
            else:
                neg = self.negative(rng, n // 2)
            parts = [fut, neg]
            return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
        return self.future(rng, n) if self.use_future else self.negative(rng, n)

    def batch(self, rng: np.random.Generator, n: int) -> dict:
        """``sample`` with the arrays a learner needs: images (uint8), actions."""
        s = self.sample(rng, n)
        return batch_arrays(self.dataset, s)


def batch_arrays(dataset, s: dict) -> dict:
    """Images and actions of sampled (transition, goal) pairs."""
    images = dataset.images
    return {"obs": images[s["traj"], s["t"]], "next_obs": images[s["traj"], s["t"] + 1],
            "goal": images[s["goal_traj"], s["goal_t"]],
            "action": np.asarray(dataset.actions[s["traj"], s["t"]], np.float32),
            "reached": s["reached"], "negative": s["negative"]}


def uniform_pairs(dataset, split: str, rng: np.random.Generator, n: int) -> dict:
    """(state, goal) pairs of B.3 and C.2: t_i uniform over the steps that have an
    action, t_g uniform over the later frames of the same trajectory. Returns the
    images, the action a_{t_i} and the number of steps ``t_g - t_i`` (>= 1)."""
    steps = dataset.actions.shape[1]
    traj = rng.choice(dataset.split(split), size=n)
    t = rng.integers(0, steps, size=n)
    goal_t = t + 1 + (rng.random(n) * (steps - t)).astype(int)  # uniform in t + 1 .. steps
    return {"obs": dataset.images[traj, t], "goal": dataset.images[traj, goal_t],
            "action": np.asarray(dataset.actions[traj, t], np.float32), "steps": goal_t - t}
