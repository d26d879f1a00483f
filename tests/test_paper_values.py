"""The paper preset carries every value of the appendix's Tables 2, 3 and 4.

Each value is checked where the paper preset takes it from: its parameter file
(or, where the file does not set it, the notebook's default), and for the
constants every preset shares, the library (Table 4's task constants, the data
split, the optimiser)."""
import pytest

from mbold.data import CollectConfig
from mbold.distances.qfunction import QConfig, QDistance
from mbold.envs import SPECS
from mbold.planning import CEMConfig
from mbold.study import Study

TABLE_2 = {  # notebook a1_distance, Table 2: hyperparameters for distance learning
    "episodes": 10000, "knn_frames": 200000, "p": 0.3, "gamma": 0.8, "lr": 3e-4, "polyak": 0.995,
    "batch_size": 64, "policy_noise": 0.1, "noise_clip": 0.2, "iterations": 93750, "alpha_lr": 1e-3,
    "cql_tau": {"push": 3.0, "reach": 3.0, "door": 10.0}, "cql_actions": 10,
}
TABLE_3 = {"horizon": 13, "execute": 6, "cem_iterations": 3, "elites": 10, "samples": 200}
PLANNING_NOTEBOOKS = ("a2_mpc", "b5_visual_foresight", "c1_vae_distance", "c2_temporal_distance", "a1_ablations")
TABLE_4 = {"reach": ((0.6, 0.6, 0.3, 0.3), 0.05, "arm end effector"),
           "push": ((0.6, 0.6, 0.3, 0.3), 0.05, "object"),
           "door": ((0.3, 0.3, 0.3, 0.15), 0.075, "slide")}


def effective(name: str) -> dict:
    """The values a paper-preset run of notebook ``name`` gets."""
    study = Study()
    _, params, tasks, seeds = study.parameters.load_params("paper", name)
    return {**study.notebook_defaults(name), **params, "tasks": tasks, "seeds": seeds}


def test_table_2_distance_learning():
    p = effective("a1_distance")
    for key, value in TABLE_2.items():
        assert p[key] == pytest.approx(value), key
    assert p["cql"] is True and (p["r_step"], p["r_goal"]) == (1.0, 10.0)  # A.1's rewards
    assert CollectConfig().split == (0.9, 0.05, 0.05)  # train/val/test
    assert QDistance("reach").critic_opt.__class__.__name__ == "Adam"
    assert QConfig().iterations == 93750 and QConfig().batch_size == 64


def test_table_2_dataset_size_and_trajectories_everywhere():
    for name in ("a3_environments", "a1_distance", "a2_mpc", "b5_visual_foresight", "b3_gcbc", "c1_vae_distance",
                 "c2_temporal_distance", "c3_q_policy", "a1_ablations", "b1_rig", "b2_dreamer"):
        p = effective(name)
        assert p["episodes"] == 10000 and p["tasks"] == ["reach", "push", "door"], name
        assert p["seeds"] == [0, 1, 2, 3, 4] or name == "a3_environments", name  # A.3: five training seeds
        if name != "a1_distance":  # every other notebook evaluates on all 100 test goals (A.3)
            assert p["n_goals"] == 100 and p.get("eval_goals") is None, name


def test_table_3_in_the_a2_parameters():
    p = effective("a2_mpc")
    for key, value in TABLE_3.items():
        assert p[key] == value, key


@pytest.mark.parametrize("name", PLANNING_NOTEBOOKS[1:])
def test_every_other_cost_plans_with_the_a2_planner(name):
    """The planner is set once, in a2's parameters: the other planning notebooks
    have no planner parameters of their own (they read the a2 record's)."""
    p = effective(name)
    assert not set(TABLE_3) & set(p), name
    assert 'CEMConfig(**a2["planner"])' in (Study().root / "notebooks" / f"{name}.py").read_text()


def test_table_3_planner_defaults():
    c = CEMConfig()
    assert (c.horizon, c.execute, c.iterations, c.elites, c.samples) == (13, 6, 3, 10, 200)
    assert c.elites / c.samples == 0.05


def test_table_4_task_constants():
    for task, (std, threshold, compared) in TABLE_4.items():
        s = SPECS[task]
        assert s.noise_std == std and s.threshold == threshold and s.compared == compared, task
    assert CollectConfig().beta == 0.5  # A.3: the filtered noise's beta


def test_appendix_b_and_c_values():
    assert effective("b3_gcbc")["iterations"] == 3125000 and effective("b3_gcbc")["batch_size"] == 32
    c1 = effective("c1_vae_distance")
    assert (c1["latent"], c1["kl_weight"], c1["iterations"], c1["batch_size"]) == (256, 1e-5, 3125000, 32)
    c2 = effective("c2_temporal_distance")
    assert (c2["maxdist"], c2["iterations"], c2["batch_size"]) == (10, 3125000, 32)
    assert effective("c3_q_policy")["shooting_actions"] == 100
    assert set(effective("a1_ablations")["variants"]) == {"no_cql", "rewards_0_1"}
    b1 = effective("b1_rig")
    assert (b1["latent"], b1["kl_weight"], b1["layers"], b1["gamma"]) == (8, 1e-3, 6, 0.95)
    assert b1["env_steps"] == 600 * 1000  # B.1: 600 epochs of RLKit's 1,000 exploration steps
    b2 = effective("b2_dreamer")
    assert b2["iterations"] == 2000 and b2["hand_reward"] is True and b2["imagine_starts"] == 0  # B.2
    from mbold.policies.dreamer import DreamerConfig
    c = DreamerConfig()
    assert (c.deter, c.stoch, c.hidden, c.free_nats, c.model_lr, c.actor_lr, c.value_lr, c.horizon, c.lam) == (
        200, 30, 200, 3.0, 6e-4, 8e-5, 8e-5, 15, 0.95)  # Dreamer's defaults (Hafner et al. 2020)
    assert (c.gamma, c.value_layers, c.actor_layers, c.depth) == (0.95, 10, 10, 32)  # B.2
