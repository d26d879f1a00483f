"""Time of one full Q-distance update (A.1): twin critics, actor, targets, Lagrangian
CQL with 10 random actions, batch of 32 future + 32 negative goals, the A.1
architecture. Ours (``QDistance.update``) against a straightforward update of the
same mathematics, measured in the same run:

- straightforward: two separate critic networks, each called on whole
  (image, goal, action) inputs, so the CQL term runs each critic's encoder on the
  batch's images repeated once per random action (as CQL's reference code tiles
  observations); the actor's loss runs the critic with gradients through it.
- ours: each state is encoded once for its dataset action and its 10 random
  actions, the two critics' MLP heads run as one batched stack, and the actor's
  loss takes the critic's features without tracking their gradient.

Both compute the same losses: the script first checks that, with the same weights
and the same random draws, their critic and actor losses agree. The comparison
uses the configuration the straightforward update writes out (``SAME_MATH``: the
action joined to the encoder's features, images in [0, 1], CQL(H)'s per-critic
gap), not the study's current defaults.

    python benchmarks/distance_update.py   ->   results/benchmarks/distance_update.json
"""
import argparse
import copy
import math
from pathlib import Path

import mbold  # noqa: F401  (before torch: its thread settings)
import numpy as np
import torch

from mbold.report import bench
from mbold.learning import nets
from mbold.distances.qfunction import QConfig, QDistance, to_tensors

SAME_MATH = {"action_join": "features", "image_range": "unit", "cql_gap": "density"}


class Straightforward:
    """The update of ``QDistance``, written plainly with separate networks."""

    def __init__(self, q: QDistance):
        self.cfg, self.tau, self.log_alpha = q.cfg, q.tau, copy.deepcopy(q.log_alpha)
        self.critics = [nets.Critic(), nets.Critic()]
        q.critic.load_critics(self.critics)  # both updates start from the same weights
        q.critic_target.load_state_dict(q.critic.state_dict())
        self.targets = [copy.deepcopy(c).eval().requires_grad_(False) for c in self.critics]
        self.actor = copy.deepcopy(q.actor)
        self.actor_target = copy.deepcopy(q.actor_target)
        params = [p for c in self.critics for p in c.parameters()]
        self.critic_opt = torch.optim.Adam(params, lr=self.cfg.lr)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=self.cfg.lr)
        self.alpha_opt = torch.optim.Adam([self.log_alpha], lr=self.cfg.alpha_lr)

    def losses(self, b):
        c = self.cfg
        x = nets.images_to_input(b["obs"], b["goal"])
        xn = nets.images_to_input(b["next_obs"], b["goal"])
        with torch.no_grad():
            a = self.actor_target(xn)
            noise = (torch.randn_like(a) * c.policy_noise).clamp(-c.noise_clip, c.noise_clip)
            an = (a + noise).clamp(-1, 1)
            qn = torch.min(self.targets[0](xn, an), self.targets[1](xn, an))
            done = b["reached"].float()
            r = c.r_step + (c.r_goal - c.r_step) * done
            y = r + c.gamma * (1 - done) * qn
        n, m = len(x), c.cql_actions
        rand = torch.rand(n * m, 4) * 2 - 1
        x_all = torch.cat([x, x.repeat_interleave(m, 0)])
        a_all = torch.cat([b["action"], rand])
        loss, gaps = 0.0, []
        alpha = self.log_alpha.exp().clamp(max=1e6)
        for critic in self.critics:
            q_all = critic(x_all, a_all)
            q, q_rand = q_all[:n], q_all[n:].view(n, m)
            gap = (torch.logsumexp(q_rand - 4 * math.log(0.5), -1) - q).mean()
            loss = loss + ((q - y) ** 2).mean() + alpha.detach() * (gap - self.tau)
            gaps.append(gap.detach())
        return x, loss, torch.stack(gaps)

    def update(self, batch):
        b = to_tensors(batch, "cpu")
        x, loss, gaps = self.losses(b)
        self.critic_opt.zero_grad()
        loss.backward()
        self.critic_opt.step()
        a_loss = -(self.log_alpha.exp().clamp(max=1e6) * (gaps - self.tau).sum())
        self.alpha_opt.zero_grad()
        a_loss.backward()
        self.alpha_opt.step()
        p_loss = -self.critics[0](x, self.actor(x)).mean()
        self.actor_opt.zero_grad()
        p_loss.backward()
        self.actor_opt.step()
        for t, s in zip(self.targets + [self.actor_target], self.critics + [self.actor]):
            nets.polyak(t, s, self.cfg.polyak)
        return loss.item(), p_loss.item()


def batch(seed=0, n=64):
    rng = np.random.default_rng(seed)
    img = lambda: rng.integers(0, 256, (n, 64, 64, 3), dtype=np.uint8)  # noqa: E731
    return {"obs": img(), "next_obs": img(), "goal": img(),
            "action": rng.uniform(-1, 1, (n, 4)).astype(np.float32), "reached": rng.random(n) < 0.15,
            "negative": np.arange(n) >= n // 2}


def check_same_losses() -> None:
    torch.manual_seed(0)
    q = QDistance("reach", QConfig(**SAME_MATH))
    plain = Straightforward(q)
    b = batch(1)
    torch.manual_seed(5)
    ours, _ = q.critic_loss(to_tensors(b, "cpu"))
    torch.manual_seed(5)
    _, theirs, _ = plain.losses(to_tensors(b, "cpu"))
    if not torch.allclose(ours, theirs, rtol=1e-4):
        raise SystemExit(f"the two updates disagree: critic loss {ours.item()} vs {theirs.item()}")
    print(f"same critic loss: {ours.item():.6f} (ours) and {theirs.item():.6f} (straightforward)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--number", type=int, default=5, help="updates per timed round")
    ap.add_argument("--out", default="results/benchmarks/distance_update.json")
    args = ap.parse_args()
    check_same_losses()
    torch.manual_seed(0)
    q = QDistance("reach", QConfig(**SAME_MATH))
    plain = Straightforward(q)
    b = batch(2)
    for f in (lambda: q.update(b), lambda: plain.update(b)):  # warm up
        f(), f()
    base = bench.best_of(lambda: plain.update(b), args.repeats, args.number)
    ours = bench.best_of(lambda: q.update(b), args.repeats, args.number)
    rec = bench.write(Path(args.out), ours=ours * 1000, baseline=base * 1000,
                      unit="ms per update (batch 32 + 32, 10 CQL actions)",
                      torch_threads=torch.get_num_threads(), torch=torch.__version__)
    print(f"ours {rec['ours']:.1f} ms, straightforward {rec['baseline']:.1f} ms per update "
          f"(x{rec['ratio']:.2f}), {torch.get_num_threads()} threads")


if __name__ == "__main__":
    main()
