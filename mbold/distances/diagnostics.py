"""How well a learned distance orders states, on trajectories it never saw.

A distance is any ``distance(obs, goal) -> array`` (lower is closer) on uint8
image batches. Two measures, both invariant to monotone rescaling:

- Spearman rank correlation between the predicted distance and the true number of
  steps, over pairs (t_i < t_g) within validation trajectories. A random-policy
  trajectory wanders and returns, so the number of steps it took overstates how
  far apart two frames are; for reference the same correlation is given for the
  task's own success quantity (hand, box or door distance) and for the hand's
  distance between the frames: what a geometric distance scores;
- ROC AUC of telling future goals (same trajectory) from negative goals (k-NN
  frames of other trajectories, as in training): the probability that a random
  future goal is judged closer than a random negative.
"""
from __future__ import annotations

import numpy as np
from scipy import stats

from mbold.envs import goal_distance
from mbold.data.goals import GoalSampler, batch_arrays


def within_trajectory_pairs(dataset, split: str, n: int, rng: np.random.Generator) -> dict:
    """``n`` pairs (t_i, t_g), t_i < t_g, from the trajectories of ``split``; the gap
    t_g - t_i is drawn uniformly in 1..30, then t_i uniformly where it fits."""
    steps = dataset.actions.shape[1]
    traj = rng.choice(dataset.split(split), size=n)
    gap = rng.integers(1, steps + 1, size=n)
    t = (rng.random(n) * (steps + 1 - gap)).astype(int)
    return {"traj": traj, "t": t, "goal_t": t + gap, "true_steps": gap}


def rank_correlation(a, b) -> float | None:
    """Spearman's rho of two samples, or None where it is undefined (one of them
    constant, as a distance that calls every state equally far)."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    if np.ptp(a) == 0 or np.ptp(b) == 0:
        return None
    return float(stats.spearmanr(a, b).statistic)


def spearman_vs_steps(distance, dataset, split: str = "val", n: int = 2000, seed: int = 0) -> dict:
    rng = np.random.default_rng(seed)
    p = within_trajectory_pairs(dataset, split, n, rng)
    obs = dataset.images[p["traj"], p["t"]]
    goal = dataset.images[p["traj"], p["goal_t"]]
    pred = np.asarray(distance(obs, goal), dtype=np.float64)
    rho = stats.spearmanr(pred, p["true_steps"]).statistic
    # reference: the task's own success quantity between the two frames, against steps
    task_dist = goal_distance(dataset.task, dataset.ee_pos[p["traj"], p["t"]], dataset.obj_pos[p["traj"], p["t"]],
                              dataset.ee_pos[p["traj"], p["goal_t"]], dataset.obj_pos[p["traj"], p["goal_t"]])
    hand_dist = np.linalg.norm(dataset.ee_pos[p["traj"], p["t"]] - dataset.ee_pos[p["traj"], p["goal_t"]], axis=-1)
    return {"spearman": float(rho), "true_steps": p["true_steps"], "predicted": pred,
            "spearman_task_distance": float(stats.spearmanr(task_dist, p["true_steps"]).statistic),
            "spearman_hand_distance": float(stats.spearmanr(hand_dist, p["true_steps"]).statistic)}


def roc_auc(positive: np.ndarray, negative: np.ndarray) -> float:
    """P(score_pos > score_neg) + 0.5 P(tie), from ranks (Mann-Whitney U)."""
    pos, neg = np.asarray(positive, float), np.asarray(negative, float)
    ranks = stats.rankdata(np.concatenate([pos, neg]))
    u = ranks[:len(pos)].sum() - len(pos) * (len(pos) + 1) / 2
    return float(u / (len(pos) * len(neg)))


def future_vs_negative_auc(distance, dataset, split: str = "val", n: int = 1000, p: float = 0.3,
                           seed: int = 0) -> dict:
    """AUC of -distance for future goals (positives) against k-NN negatives."""
    rng = np.random.default_rng(seed)
    sampler = GoalSampler(dataset, split, p=p, seed=seed)
    s = sampler.sample(rng, 2 * n)
    b = batch_arrays(dataset, s)
    d = np.asarray(distance(b["obs"], b["goal"]), dtype=np.float64)
    neg = s["negative"]
    return {"auc": roc_auc(-d[~neg], -d[neg]), "future": d[~neg], "negative": d[neg]}


def summary(distance, dataset, split: str = "val", n: int = 2000, p: float = 0.3, seed: int = 0) -> dict:
    """Both measures and the Spearman references, as one record-ready dict."""
    pairs = spearman_vs_steps(distance, dataset, split, n=n, seed=seed)
    sep = future_vs_negative_auc(distance, dataset, split, n=n, p=p, seed=seed)
    return {"spearman": pairs["spearman"], "auc_future_vs_negative": sep["auc"],
            "spearman_task_distance": pairs["spearman_task_distance"],
            "spearman_hand_distance": pairs["spearman_hand_distance"]}
