"""B.3 and C: GCBC's pairs, the temporal label's cap, the VAE's loss, random
shooting, and one update of each learner on a small fake dataset."""
import numpy as np
import pytest
import torch

from mbold.distances import temporal, vae
from mbold.data.goals import uniform_pairs
from mbold.policies import gcbc, qpolicy
from mbold.distances.qfunction import QDistance

from fakes import FakeDataset


def test_uniform_pairs_never_put_the_goal_before_the_state():
    ds = FakeDataset()
    p = uniform_pairs(ds, "train", np.random.default_rng(0), 20_000)
    t, goal_t = p["obs"][:, 0, 0, 1].astype(int), p["goal"][:, 0, 0, 1].astype(int)
    assert np.array_equal(p["obs"][:, 0, 0, 0], p["goal"][:, 0, 0, 0])  # same trajectory
    assert np.array_equal(goal_t - t, p["steps"]) and p["steps"].min() == 1 and goal_t.max() == 30
    assert t.min() == 0 and t.max() == 29  # every step that has an action
    assert set(np.unique(p["obs"][:, 0, 0, 0])) <= set(ds.split("train"))
    # the goal is uniform over the later frames: from t = 0, each of 1..30 steps is as likely
    first = p["steps"][t == 0]
    counts = np.bincount(first, minlength=31)[1:]
    assert counts.min() > 0.4 * counts.mean()
    assert np.allclose(p["action"], ds.actions[p["obs"][:, 0, 0, 0], t])


def test_temporal_label_is_capped_at_maxdist():
    assert list(temporal.label([1, 5, 10, 11, 30])) == [1, 5, 10, 10, 10]
    assert list(temporal.label([3, 4, 5], maxdist=4)) == [3, 4, 4]
    b = temporal.batch(FakeDataset(), "train", np.random.default_rng(0), temporal.TemporalConfig(batch_size=500))
    assert b["target"].max() == 10 and np.array_equal(b["target"], np.minimum(b["steps"], 10))


def test_random_shooting_picks_the_best_of_its_samples():
    target = torch.tensor([[0.5, -0.2, 0.1, 0.9], [-0.7, 0.3, 0.0, -0.4]])

    def score(acts):
        return -((acts - target[:, None]) ** 2).sum(-1)

    g = torch.Generator().manual_seed(0)
    best, value = qpolicy.best_of_random(score, 2, 100, 4, g)
    acts = torch.rand(2, 100, 4, generator=torch.Generator().manual_seed(0)) * 2 - 1  # the same samples
    expected = acts[torch.arange(2), score(acts).argmax(1)]
    assert torch.equal(best, expected) and torch.allclose(value, score(acts).max(1).values)


def test_twin_min_scores_match_the_critics_per_action():
    torch.manual_seed(0)
    q = QDistance("reach").eval()
    x = torch.rand(3, 6, 64, 64)
    acts = torch.rand(3, 5, 4) * 2 - 1
    with torch.no_grad():
        s = qpolicy.twin_min_scores(q.critic_target, x)(acts)
        direct = torch.stack([q.critic_target(x, acts[:, i]).min(0).values for i in range(5)], 1)
    assert torch.allclose(s, direct, atol=1e-5)


def test_vae_loss_falls_on_a_fixed_batch():
    torch.manual_seed(0)
    v = vae.VAE(vae.VAEConfig(latent=8, kl_weight=1e-3, lr=1e-3))
    b = {"obs": np.random.default_rng(0).integers(0, 256, (8, 64, 64, 3), dtype=np.uint8)}
    v.net.eval()
    with torch.no_grad():
        before = v.loss(v.tensors(b))[0].item()
    for _ in range(20):
        v.update(b)
    v.net.eval()
    with torch.no_grad():
        after = v.loss(v.tensors(b))[0].item()
    assert after < before
    d = v.distance(b["obs"], b["obs"][0])
    assert d.shape == (8,) and d[0] == pytest.approx(0.0, abs=1e-6) and (d[1:] > 0).all()


@pytest.mark.parametrize("make", [
    lambda: gcbc.GCBC(gcbc.GCBCConfig()),
    lambda: temporal.TemporalDistance(temporal.TemporalConfig()),
])
def test_pair_learners_lower_their_loss_on_a_fixed_batch(make):
    torch.manual_seed(0)
    learner = make()
    ds = FakeDataset()
    b = temporal.batch(ds, "train", np.random.default_rng(0), temporal.TemporalConfig(batch_size=32))
    first = [learner.update(b) for _ in range(30)]
    key = next(iter(first[0]))
    assert first[-1][key] < first[0][key]


def test_q_shooting_updates_only_the_critics():
    from mbold.data.goals import GoalSampler

    torch.manual_seed(0)
    q = qpolicy.QShooting("reach", qpolicy.QShootingConfig(shooting_actions=7))
    actor = [p.clone() for p in q.actor.parameters()]
    critic = [p.clone() for p in q.critic_target.parameters()]
    b = GoalSampler(FakeDataset(), "train", seed=0).batch(np.random.default_rng(0), 16)
    info = q.update(b)
    assert np.isfinite(info["critic/loss"]) and "actor/loss" not in info
    assert all(torch.equal(a, p) for a, p in zip(actor, q.actor.parameters()))
    assert not all(torch.equal(a, p) for a, p in zip(critic, q.critic_target.parameters()))
    pol = qpolicy.QPolicy(q.eval(), seed=0)
    pol.reset(None, {"goal_image": b["goal"][0]})
    a = pol.act(b["obs"][0], {})
    assert a.shape == (4,) and np.abs(a).max() <= 1
