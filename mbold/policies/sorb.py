"""B.4: Search on the Replay Buffer (SoRB; Eysenbach et al. 2019), learned offline.

A distributional goal-conditioned critic predicts, for a state s, an action a and a
goal g, the distribution p(s, a, g) of the number of steps to the goal over B = 10
bins (distances 1, ..., B, the last bin meaning "B or more"). Its target for a
dataset transition (s, a, s') and goal g is one-hot at distance 1 when s' reaches
g, and otherwise the target network's distribution at (s', pi'(s', g), g) shifted
by one step, the last bin keeping its mass:

    y_1 = 0,  y_{i+1} = p'_i (i = 1 .. B - 2),  y_B = p'_{B-1} + p'_B,

and the loss is the cross-entropy of the critic's distribution to y (the KL
divergence up to a constant), for each of the twin critics. The distance is the
expected bin, d(s, g) = sum_i i * p_i(s, pi(s, g), g), and the twins are combined
by the smaller of their two distances (the release's choice). Everything else is
A.1's: its goals (future goals, k-NN negatives, which are never reached and so
drift to the last bin), its networks with 10 outputs, TD3's target smoothing and
Polyak averaging, Adam at 3e-4 (B.4); there is no CQL term. In the backup the
target critic with the larger expected distance is used (TD3's pessimism).

The search (B.4): a graph over ``graph_size`` dataset frames (2,000 in B.4), an
edge i -> j weighted d(i, j) wherever d(i, j) <= ``maxdist`` (4, B.4), all-pairs
shortest paths by ``scipy.sparse.csgraph``. At every step from frame s towards
goal g, with D the shortest-path lengths,

    via = min over i, j of d(s, i) + D[i, j] + d(j, g),  for d(s, i) <= maxdist and d(j, g) <= maxdist,

the agent heads for g itself when d(s, g) <= maxdist or d(s, g) <= via (or no
path exists), else for the first waypoint i of the best path. B.4 finds that the
Q-learned policy reaches waypoints poorly and uses goal-conditioned behaviour
cloning (B.3) instead, and so does this module: a = pi_GCBC(s, target image).
"""
from __future__ import annotations

import io
import time
from dataclasses import dataclass

import numpy as np
import torch

from mbold.core import cache, settings
from mbold.distances.qfunction import QConfig, QDistance


@dataclass
class SoRBConfig(QConfig):
    """A.1's training scheme (``QConfig``) with a distributional critic (B.4)."""

    bins: int = settings.count(10, at_least=2)  # B.4: distance bins
    cql: bool = False  # SoRB's critic has no conservative term
    graph_size: int = settings.count(2000, at_least=2)  # B.4: dataset frames in the search graph
    maxdist: float = settings.positive(4.0)  # B.4: longest edge (steps), after manual tuning
    graph_seed: int = settings.natural(0)  # which dataset frames the graph holds


class DistributionalQ(QDistance):
    """Twin distributional critics and an actor; the losses above."""

    config, cache_name, label = SoRBConfig, "sorb-q", "SoRB distributional Q"

    def __init__(self, task: str, cfg: SoRBConfig | None = None, device=None):
        cfg = cfg or SoRBConfig()
        self.critic_outputs = cfg.bins  # read by QDistance when it builds the critics
        super().__init__(task, cfg, device)
        self.register_buffer("support", torch.arange(1, cfg.bins + 1, dtype=torch.float32, device=self.device))

    def expected(self, logits: torch.Tensor) -> torch.Tensor:
        """Expected distance of logits (..., B)."""
        return (logits.softmax(-1) * self.support).sum(-1)

    @torch.no_grad()
    def target_distribution(self, b: dict) -> torch.Tensor:
        """y of a batch: one-hot at distance 1 where the transition reaches the goal,
        else the pessimistic target critic's next-state distribution shifted one bin."""
        c = self.cfg
        xn = self.inputs(b["next_obs"], b["goal"])
        a = self.actor_target(xn)
        noise = (torch.randn_like(a) * c.policy_noise).clamp(-c.noise_clip, c.noise_clip)
        p = self.critic_target(xn, (a + noise).clamp(-1.0, 1.0)).softmax(-1)  # (2, n, B)
        far = (p * self.support).sum(-1).argmax(0)  # the twin that puts the goal farther
        p = p[far, torch.arange(p.shape[1], device=p.device)]
        shifted = torch.zeros_like(p)
        shifted[:, 1:] = p[:, :-1]
        shifted[:, -1] += p[:, -1]
        first = torch.zeros_like(p)
        first[:, 0] = 1.0
        return torch.where(b["reached"].bool()[:, None], first, shifted)

    def critic_loss(self, b: dict) -> tuple[torch.Tensor, dict]:
        y = self.target_distribution(b)
        logits = self.critic(self.inputs(b["obs"], b["goal"]), b["action"])  # (2, n, B)
        ce = -(y * logits.log_softmax(-1)).sum(-1).mean(1)  # (2,)
        d = self.expected(logits.detach())
        loss = ce.sum()
        return loss, {"critic/cross_entropy": loss.item(), "critic/distance1": d[0].mean().item(),
                      "critic/distance2": d[1].mean().item(), "critic/target_distance": (y * self.support).sum(-1)
                      .mean().item(), "critic/loss": loss.item()}

    def actor_loss(self, b: dict) -> tuple[torch.Tensor, dict]:
        """The first critic's expected distance at pi(s, g), the critic in evaluation mode."""
        x = self.inputs(b["obs"], b["goal"])
        a = self.actor(x)
        self.critic.eval()
        with torch.no_grad():
            feats = self.critic.encode(x)
        d = self.expected(self.critic.head(feats, a)[0])
        self.critic.train(self.training)
        loss = d.mean()
        return loss, {"actor/loss": loss.item(), "actor/action_abs": a.abs().mean().item()}

    # --- as a distance ---------------------------------------------------------
    @torch.no_grad()
    def value(self, x: torch.Tensor) -> torch.Tensor:
        """Minus the distance, so that ``q_value`` keeps "higher is closer"."""
        return -self.expected(self.critic_target(x, self.actor_target(x))).min(0).values

    def cost(self, frames, goal) -> torch.Tensor:
        """d(s, g), lower is closer."""
        return -self.q_value(frames, goal)

    def distance(self, obs, goal) -> np.ndarray:
        return self.cost(obs, goal).cpu().numpy()

    @torch.no_grad()
    def pairwise(self, frames: np.ndarray, goals: np.ndarray, chunk: int = 1024) -> np.ndarray:
        """(len(frames), len(goals)) distances d(frames[i], goals[j]), batched."""
        frames, goals = np.asarray(frames), np.asarray(goals)
        out = np.empty((len(frames), len(goals)), np.float32)
        rows = max(1, chunk // max(1, len(goals)))
        for i in range(0, len(frames), rows):
            f = frames[i:i + rows]
            obs = np.repeat(f, len(goals), axis=0)
            g = np.tile(goals, (len(f), 1, 1, 1))
            out[i:i + len(f)] = self.cost(obs, g).cpu().numpy().reshape(len(f), len(goals))
        return out


def shortest_paths(dist: np.ndarray, maxdist: float) -> tuple[np.ndarray, np.ndarray]:
    """All-pairs shortest path lengths and predecessors over the edges i -> j with
    0 < d(i, j) <= maxdist (weight d(i, j)); unreachable pairs have length inf."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import shortest_path

    w = np.where((dist <= maxdist) & ~np.eye(len(dist), dtype=bool), dist, 0.0)
    lengths, pred = shortest_path(csr_matrix(w), method="D", directed=True, return_predecessors=True)
    return lengths, pred


def path(pred: np.ndarray, i: int, j: int) -> list[int]:
    """The nodes of the shortest path i -> j, both ends included (``[i]`` if i == j)."""
    nodes = [j]
    while nodes[-1] != i:
        before = int(pred[i, nodes[-1]])
        if before < 0:
            raise ValueError(f"no path from node {i} to node {j}")
        nodes.append(before)
    return nodes[::-1]


def waypoint(d_start: np.ndarray, d_goal: np.ndarray, direct: float, lengths: np.ndarray, maxdist: float):
    """Where to head from the current frame: ``None`` for the goal itself, else the
    index of the first graph node of the best path. ``d_start[i]`` = d(s, node i),
    ``d_goal[j]`` = d(node j, g), ``direct`` = d(s, g), ``lengths`` the graph's
    shortest-path lengths. Returns (target, its path length)."""
    starts = np.flatnonzero(d_start <= maxdist)
    ends = np.flatnonzero(d_goal <= maxdist)
    if direct <= maxdist or not len(starts) or not len(ends):
        return None, float(direct)
    total = d_start[starts, None] + lengths[np.ix_(starts, ends)] + d_goal[None, ends]
    k = np.unravel_index(np.argmin(total), total.shape)
    via = float(total[k])
    if not np.isfinite(via) or direct <= via:
        return None, float(direct)
    return (int(starts[k[0]]), int(ends[k[1]])), via


class SearchGraph:
    """The graph over dataset frames: node images, their true measurements (for the
    figures), the pairwise distances and the shortest paths."""

    def __init__(self, images: np.ndarray, measures: dict, dist: np.ndarray, maxdist: float):
        self.images, self.measures, self.dist, self.maxdist = images, measures, dist, maxdist
        self.lengths, self.pred = shortest_paths(dist, maxdist)

    @property
    def edges(self) -> int:
        return int(((self.dist <= self.maxdist) & ~np.eye(len(self.dist), dtype=bool)).sum())


def build_graph(q: DistributionalQ, dataset, cfg: SoRBConfig, run_key: dict) -> tuple[SearchGraph, dict]:
    """The graph of ``cfg.graph_size`` train frames drawn with ``cfg.graph_seed``; the
    pairwise distances are cached beside their key (the critic's ``run_key``).
    Returns the graph and {"seconds": time to compute the distances (0 if cached)}."""

    rng = np.random.default_rng(np.random.SeedSequence([cfg.graph_seed, 11]))
    train = dataset.split("train")
    steps = dataset.images.shape[1]
    pick = np.sort(rng.choice(len(train) * steps, size=min(cfg.graph_size, len(train) * steps), replace=False))
    traj, t = train[pick // steps], pick % steps
    images = np.asarray(dataset.images[traj, t])
    measures = {"traj": traj, "t": t, "ee_pos": np.asarray(dataset.ee_pos[traj, t]),
                "obj_pos": np.asarray(dataset.obj_pos[traj, t])}
    key = {"critic": run_key, "graph_size": cfg.graph_size, "graph_seed": cfg.graph_seed}
    target = cache.path("graphs", f"sorb-{dataset.task}", key, code=__name__) / "distances.npy"
    seconds = 0.0
    if target.exists():
        dist = np.load(target)
    else:
        t0 = time.perf_counter()
        dist = q.pairwise(images, images)
        seconds = time.perf_counter() - t0
        cache.atomic_write_bytes(target, _npy_bytes(dist))
    return SearchGraph(images, measures, dist, cfg.maxdist), {"seconds": seconds, "pairs": len(images) ** 2}


def _npy_bytes(a: np.ndarray) -> bytes:

    buf = io.BytesIO()
    np.save(buf, a)
    return buf.getvalue()


class SoRBPolicy:
    """The controller: the graph search above, GCBC to the chosen target."""

    name = "sorb"

    def __init__(self, q: DistributionalQ, graph: SearchGraph, gcbc):
        self.q, self.graph, self.gcbc = q, graph, gcbc

    def reset(self, env, goal: dict) -> None:
        self.goal_image = goal["goal_image"]
        self.d_goal = self.q.pairwise(self.graph.images, self.goal_image[None])[:, 0]
        self.log: list[dict] = []  # per step: the target (node or goal) and the path length

    def act(self, obs, info) -> np.ndarray:
        d_start = self.q.pairwise(obs[None], self.graph.images)[0]
        direct = float(self.q.pairwise(obs[None], self.goal_image[None])[0, 0])
        target, length = waypoint(d_start, self.d_goal, direct, self.graph.lengths, self.graph.maxdist)
        node = None if target is None else target[0]
        self.log.append({"node": node, "path_length": length, "direct": direct})
        image = self.goal_image if node is None else self.graph.images[node]
        return self.gcbc.policy(obs[None], image[None])[0]
