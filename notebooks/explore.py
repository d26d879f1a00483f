# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Inside one episode: what the planner saw
#
# Run by hand (`make lab`), not part of any preset's results. Pick a preset whose
# a3, a1 and a2 notebooks have run for the task and seed, a method and a test
# goal: the episode is replayed from the cached models (nothing is trained here; a
# missing model is named with the command that makes it) and shown step by step.

# %% tags=["parameters"]
preset = "cpu"  # a preset whose a2 run for this task and seed is in results/<preset>
task = "reach"  # reach, push or door
seed = 0  # the a1/a2 training seed
method = "mbold"  # mbold, visual_foresight, or simulator (true simulator, learned distance)
goal_index = 0  # which test goal
elites = 5  # cheapest imagined final frames shown per replanning step
results_dir = ""  # empty: results/<preset>
figure_path = ""  # where to save the episode figure as well (empty: nowhere)
device = "auto"

# %%
import matplotlib.pyplot as plt
import numpy as np

from mbold.core import cache
from mbold.report import explore

try:
    setup = explore.load(preset, task, seed, results_dir or None, device=device)
except explore.NotCached as e:
    raise SystemExit(f"Not in the cache: {e}") from None
ep = explore.replay(setup, goal_index, method, elites=elites)
print(f"{method} on {task} goal {goal_index}: final distance {ep.outcome['distance']:.3f} "
      f"({'success' if ep.outcome['success'] else 'failure'}); {len(ep.plans)} plans")

# %% [markdown]
# ## The episode
# Every third real frame, and the goal image.

# %%
shown = list(range(0, len(ep.frames), 3))
fig, axes = plt.subplots(1, len(shown) + 1, figsize=(1.4 * (len(shown) + 1), 1.8))
for ax, t in zip(axes, shown):
    ax.imshow(ep.frames[t]); ax.set_title(f"t={t}", fontsize=8)
axes[-1].imshow(ep.goal_image); axes[-1].set_title("goal", fontsize=8, color="C3")
for ax in axes:
    ax.axis("off")

# %% [markdown]
# ## At each replanning step
# Left: the cheapest imagined final frames of CEM's last iteration with their
# costs (lower is better). Right: what the model imagined after the steps that were
# carried out, the real frame reached then, and the goal. Where the imagined frames look
# right but cost badly, the distance is wrong; where the imagined and the real
# frame disagree, the model is.

# %%
cols = elites + 3
fig, axes = plt.subplots(len(ep.plans), cols, figsize=(1.4 * cols, 1.6 * len(ep.plans)), squeeze=False)
for row, p in zip(axes, ep.plans):
    row[-1].imshow(ep.goal_image); row[-1].set_title("goal", fontsize=7, color="C3"); row[-1].axis("off")
    row = row[:-1]
    for j in range(elites):
        row[j].axis("off")
        if j < len(p.elite_frames):
            row[j].imshow(p.elite_frames[j]); row[j].set_title(f"{p.elite_costs[j]:.3g}", fontsize=7)
    row[0].text(-8, 32, f"t={p.step}", rotation=90, va="center", ha="right", fontsize=8)
    for ax, img, title in ((row[-2], p.imagined_reached, f"imagined t={p.step + p.executed}"),
                           (row[-1], p.real_reached, f"real t={p.step + p.executed}")):
        ax.axis("off")
        if img is not None:
            ax.imshow(img); ax.set_title(title, fontsize=7)
fig.suptitle(f"{method} on {task}, test goal {goal_index}: CEM's cheapest imagined final frames (cost above)",
             fontsize=9)
fig.tight_layout()
if figure_path:
    cache.atomic_save_figure(fig, figure_path)

# %% [markdown]
# ## The learned distance along the episode
# The Q-distance's predicted steps from each real frame to the goal image beside the
# true distance to the goal state (Table 4's quantity, in metres; the dotted line is
# the success threshold). A good distance falls as the true distance does.

# %%
from mbold.envs import SPECS

fig, ax = plt.subplots(figsize=(6, 3))
steps = np.arange(len(ep.frames))
ax.plot(steps, np.minimum(ep.learned_steps, 40), "C0o-", label="predicted steps (capped at 40)")
ax.set(xlabel="step", ylabel="predicted steps")
ax2 = ax.twinx()
ax2.plot(steps, ep.true_distance, "C3s--", label="true distance")
ax2.axhline(SPECS[task].threshold, color="C3", ls=":")
ax2.set_ylabel("true distance (m)")
fig.legend(loc="upper right", fontsize=8)
fig.tight_layout()

# %% [markdown]
# ## Reaching: the distance over the workspace
# The predicted steps from every validation frame to this goal image, averaged over
# the frames whose hand lies in each cell of the table; the episode's hand path in
# white, the goal's hand position as a star.

# %%
if task == "reach":
    from mbold.data.testgoals import goal

    m = explore.workspace_map(setup, ep.goal_image)
    fig, ax = plt.subplots(figsize=(5, 4))
    (ex, ey) = m["edges"]
    im = ax.imshow(m["mean_steps"].T, origin="lower", extent=(ex[0], ex[-1], ey[0], ey[-1]), aspect="auto",
                   cmap="viridis_r")
    g = goal(setup.goals, goal_index)
    ax.plot(ep.hand[:, 0], ep.hand[:, 1], "w.-", lw=1)
    ax.plot(*g["goal_ee_pos"][:2], "r*", ms=14)
    ax.set(xlabel="hand x (m)", ylabel="hand y (m)", title="mean predicted steps to the goal")
    fig.colorbar(im, ax=ax)
    fig.tight_layout()
