"""The ladder's simulator rungs (``cem.SimulatorModel``): one CEM iteration's 200
sequences of 13 steps replayed from the same state, as MuJoCo's native rollout
(``SawyerEnv.rollout``, what the rungs use) against stepping each sequence through
``simulate`` in Python (the baseline), per task: the physics alone (rung (i), which
reads the final measurements) and with each final frame rendered (rungs (ii) and
(v)), and the largest difference of the final states and frames between the two.

    python benchmarks/simulator_rollout.py   ->   results/benchmarks/simulator_rollout.json
"""
import argparse
from pathlib import Path

import mbold  # noqa: F401  (before mujoco: the EGL backend)
import numpy as np

from mbold.report import bench
from mbold.envs import TASKS, make


def stepped(env, state, actions) -> np.ndarray:
    """The baseline: every sequence stepped through ``simulate`` from ``state``."""
    finals = []
    for seq in actions:
        env.set_state_vector(state)
        for a in seq:
            env.simulate(a)
        finals.append(env.state_vector())
    return np.stack(finals)


def frames(env, states) -> np.ndarray:
    out = []
    for s in states:
        env.set_state_vector(s)
        out.append(env.render())
    return np.stack(out)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--samples", type=int, default=200)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--out", default=str(Path(__file__).resolve().parents[1] / "results/benchmarks/simulator_rollout.json"))
    args = p.parse_args()
    per_task = {}
    for task in TASKS:
        env = make(task)
        _, info = env.reset(seed=0)
        state = info["state"]
        acts = np.random.default_rng(0).uniform(-1, 1, (args.samples, 13, 4))
        native, loop = env.rollout(state, acts), stepped(env, state, acts)
        row = {"physics": {"native_s": bench.best_of(lambda: env.rollout(state, acts), args.repeats),
                           "stepped_s": bench.best_of(lambda: stepped(env, state, acts), args.repeats)},
               "render_s": bench.best_of(lambda: frames(env, native), args.repeats),
               "max_state_difference": float(np.abs(native - loop).max()),
               "max_frame_difference": int(np.abs(frames(env, native).astype(int) - frames(env, loop)).max())}
        row["physics"]["ratio"] = row["physics"]["stepped_s"] / row["physics"]["native_s"]
        row["rendered_ratio"] = (row["physics"]["stepped_s"] + row["render_s"]) / (row["physics"]["native_s"] + row["render_s"])
        per_task[task] = row
        env.close()
        print(task, {k: (v if not isinstance(v, float) else round(v, 4)) for k, v in row.items()})
    mean = lambda f: float(np.mean([f(per_task[t]) for t in TASKS]))  # noqa: E731
    rec = bench.write(Path(args.out), ours=mean(lambda r: r["physics"]["native_s"]),
                      baseline=mean(lambda r: r["physics"]["stepped_s"]),
                      unit=f"s per {args.samples} sequences of 13 steps, physics alone (one thread)",
                      rendered={"ours": mean(lambda r: r["physics"]["native_s"] + r["render_s"]),
                                "baseline": mean(lambda r: r["physics"]["stepped_s"] + r["render_s"])},
                      per_task=per_task, samples=args.samples)
    print(f"physics {rec['baseline']:.3f} s stepped, {rec['ours']:.3f} s native: {rec['ratio']:.2f}x; with the final "
          f"frames rendered {rec['rendered']['baseline']:.2f} s against {rec['rendered']['ours']:.2f} s")


if __name__ == "__main__":
    main()
