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
# # B.5 Visual Foresight: the same planner with a pixel cost
#
# Visual Foresight (Finn & Levine 2017; Ebert et al. 2018) plans exactly as MBOLD
# does, with the same video model, CEM and test goals, but scores an imagined
# sequence by the l2 distance between its final frame and the goal image. Any
# difference from MBOLD is the cost's.

# %% tags=["parameters"]
task = "reach"  # reach, push or door
seed = 0  # the planner's seed
preset = "smoke"  # a setting left None is this preset's (params/<preset>/)
results_dir = ""  # empty: results/<preset>
record_path = ""  # where the runner wants the record; empty when run by hand
study: dict | None = None  # the preset's shared settings (study.yaml): dataset, test goals, goals planned for, device
evaluation: dict | None = None  # GIFs (mbold.study.manifest.Evaluation)

# %%
from mbold.study.session import Session
from mbold.planning.cem import pixel_cost

nb = Session("b5_visual_foresight", task, seed, preset, results_dir, record_path, study=study, evaluation=evaluation)
out, verdict, table = nb.beside_mbold(pixel_cost, "visual_foresight", "Visual Foresight",
                                      paper_has_mbold_ahead=task != "reach")
print(verdict + " The same video model and planner: the Q-distance against the pixel distance.")
table

# %% [markdown]
# ## Beside the paper
# The paper finds the pixel cost competitive on reaching, where the arm is most of
# what the image shows, and clearly behind MBOLD on pushing and door sliding,
# where the goal is about small objects that a pixel distance weighs little.

# %%
nb.close(**out, video_record=f"a2_mpc-{task}-s{seed}",
         inference_dtype=str(nb.mbold[1].inference_dtype).removeprefix("torch."), summary=verdict)
