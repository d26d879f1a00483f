"""B.4: SoRB's distributional target, the graph's shortest paths and the waypoint rule."""
import numpy as np
import pytest
import torch

from fakes import hand_batch, toy_batch
from mbold.policies import sorb


class FixedTwin(torch.nn.Module):
    """A target critic that returns given logits whatever its input."""

    def __init__(self, logits):
        super().__init__()
        self.logits = logits

    def forward(self, x, action):
        return self.logits


def test_the_target_is_one_hot_at_the_goal_and_shifted_one_bin_elsewhere():
    q = sorb.DistributionalQ("reach", sorb.SoRBConfig(bins=4))
    p1 = torch.tensor([[0.7, 0.2, 0.1, 0.0], [0.0, 0.0, 0.5, 0.5]])  # critic 1: near, then far
    p2 = torch.tensor([[0.1, 0.2, 0.3, 0.4], [1.0, 0.0, 0.0, 0.0]])  # critic 2: far, then near
    q.critic_target = FixedTwin(torch.stack([p1, p2]).clamp_min(1e-9).log())
    y = q.target_distribution(hand_batch([False, False]))
    # each row takes the twin with the larger expected distance: critic 2, then critic 1
    torch.testing.assert_close(y[0], torch.tensor([0.0, 0.1, 0.2, 0.7]), atol=1e-5, rtol=0)
    torch.testing.assert_close(y[1], torch.tensor([0.0, 0.0, 0.0, 1.0]), atol=1e-5, rtol=0)
    y = q.target_distribution(hand_batch([True, False]))
    torch.testing.assert_close(y[0], torch.tensor([1.0, 0.0, 0.0, 0.0]))


def test_the_critic_loss_falls_towards_its_target():
    torch.manual_seed(0)
    q = sorb.DistributionalQ("reach", sorb.SoRBConfig(bins=10))
    b = toy_batch(16)
    first = q.update(b)["critic/cross_entropy"]
    for _ in range(30):
        last = q.update(b)["critic/cross_entropy"]
    assert last < first
    d = q.distance(b["obs"], b["goal"])
    assert d.shape == (16,) and np.all((d >= 1.0) & (d <= 10.0))


def test_shortest_paths_on_a_hand_made_graph():
    inf = 99.0
    d = np.array([[0, 2, inf, inf],
                  [inf, 0, 3, 9],
                  [inf, inf, 0, 1],
                  [inf, inf, inf, 0]], float)  # 9 is longer than maxdist: no edge 1 -> 3
    lengths, pred = sorb.shortest_paths(d, maxdist=4)
    assert lengths[0, 3] == 6 and lengths[1, 3] == 4 and np.isinf(lengths[3, 0])
    assert sorb.path(pred, 0, 3) == [0, 1, 2, 3]
    assert sorb.path(pred, 2, 2) == [2]
    with pytest.raises(ValueError, match="no path"):
        sorb.path(pred, 3, 0)


def test_the_waypoint_rule():
    lengths = np.array([[0, 3.0], [np.inf, 0]])
    # far goal, a path 0 -> 1 of length 1 + 3 + 1: head for node 0
    assert sorb.waypoint(np.array([1.0, 9.0]), np.array([9.0, 1.0]), 9.0, lengths, 4.0) == ((0, 1), 5.0)
    # the goal within maxdist: straight to it
    assert sorb.waypoint(np.array([1.0, 9.0]), np.array([9.0, 1.0]), 3.5, lengths, 4.0) == (None, 3.5)
    # no node near the start or the goal: straight to it
    assert sorb.waypoint(np.array([5.0, 9.0]), np.array([9.0, 1.0]), 9.0, lengths, 4.0) == (None, 9.0)
    # the direct estimate shorter than the path: straight to it
    assert sorb.waypoint(np.array([1.0, 9.0]), np.array([9.0, 1.0]), 4.5, lengths, 4.0) == (None, 4.5)
