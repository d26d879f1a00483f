"""The paper preset carries every value of the appendix's Tables 2, 3 and 4.

Each value is checked where a paper-preset run takes it from: the config dataclass
its notebook builds from the preset's files (``mbold.study.session.Session``), and for
the constants every preset shares, the library (Table 4's task constants, the data
split, the optimiser)."""
import pytest

from mbold.data.dataset import CollectConfig
from mbold.distances.qfunction import QConfig, QDistance
from mbold.envs import SPECS
from mbold.study.session import ROOT, Session
from mbold.planning.cem import CEMConfig
from mbold.study.presets import NOTEBOOK, Presets

TABLE_2 = {  # notebook a1_distance, Table 2: hyperparameters for distance learning
    "knn_frames": 200000, "p": 0.3, "gamma": 0.8, "lr": 3e-4, "polyak": 0.995, "batch_size": 64,
    "policy_noise": 0.1, "noise_clip": 0.2, "iterations": 93750, "alpha_lr": 1e-3, "cql_actions": 10,
}
TAU = {"push": 3.0, "reach": 3.0, "door": 10.0}  # Table 2: CQL slack per task
TABLE_3 = {"horizon": 13, "execute": 6, "iterations": 3, "elites": 10, "samples": 200}
TABLE_4 = {"reach": ((0.6, 0.6, 0.3, 0.3), 0.05, "arm end effector"),
           "push": ((0.6, 0.6, 0.3, 0.3), 0.05, "object"),
           "door": ((0.3, 0.3, 0.3, 0.15), 0.075, "slide")}


def paper(name: str, task: str = "push") -> Session:
    """What a paper-preset run of notebook ``name`` builds."""
    return Session(name, task, 0, "paper")


@pytest.mark.parametrize("task", ["reach", "push", "door"])
def test_table_2_distance_learning(task):
    cfg = paper("a1_distance", task).config("method")
    for key, value in TABLE_2.items():
        assert getattr(cfg, key) == pytest.approx(value), key
    assert cfg.tau(task) == TAU[task]
    assert cfg.cql is True and (cfg.r_step, cfg.r_goal) == (1.0, 10.0)  # A.1's rewards
    assert CollectConfig().split == (0.9, 0.05, 0.05)  # train/val/test
    assert QDistance("reach").critic_opt.__class__.__name__ == "Adam"
    assert QConfig().iterations == 93750 and QConfig().batch_size == 64


def test_table_2_dataset_size_and_trajectories_everywhere():
    _, shared, tasks, seeds = Presets(ROOT).study("paper")
    assert tasks == ["reach", "push", "door"] and seeds == [0, 1, 2, 3, 4]  # A.3: five training seeds
    for name, declared in NOTEBOOK.items():
        if "dataset" not in declared.shared:
            continue
        nb = paper(name)
        assert nb.config("dataset").episodes == 10000, name
        if "goals" in declared.shared:  # every notebook evaluates on all 100 test goals (A.3)
            assert nb.config("goals").n_goals == 100 and nb.eval_goals is None, name


def test_table_3_planner():
    cfg = paper("a2_mpc").config("planner")
    for key, value in TABLE_3.items():
        assert getattr(cfg, key) == value, key
    c = CEMConfig()
    assert (c.horizon, c.execute, c.iterations, c.elites, c.samples) == (13, 6, 3, 10, 200)
    assert c.elites / c.samples == 0.05


@pytest.mark.parametrize("name", ["b5_visual_foresight", "c1_vae_distance", "c2_temporal_distance", "a1_ablations"])
def test_every_other_cost_plans_with_the_a2_planner(name):
    """The planner is set once, in a2's settings: the other planning notebooks have
    none of their own and plan with the a2 record's (``Session.plan``)."""
    assert "planner" not in NOTEBOOK[name].settings
    source = (ROOT / "notebooks" / f"{name}.py").read_text()
    assert "nb.beside_mbold(" in source or "nb.plan(" in source


def test_table_4_task_constants():
    for task, (std, threshold, compared) in TABLE_4.items():
        s = SPECS[task]
        assert s.noise_std == std and s.threshold == threshold and s.compared == compared, task
    assert CollectConfig().beta == 0.5  # A.3: the filtered noise's beta


def test_appendix_b_and_c_values():
    b3 = paper("b3_gcbc").config("method")
    assert (b3.iterations, b3.batch_size) == (3125000, 32)
    c1 = paper("c1_vae_distance").config("method")
    assert (c1.latent, c1.kl_weight, c1.iterations, c1.batch_size) == (256, 1e-5, 3125000, 32)
    c2 = paper("c2_temporal_distance").config("method")
    assert (c2.maxdist, c2.iterations, c2.batch_size) == (10, 3125000, 32)
    assert paper("c3_q_policy").config("method").shooting_actions == 100
    assert set(paper("a1_ablations").config("ablations").variants) == {"no_cql", "rewards_0_1"}
    b1 = paper("b1_rig")
    assert (b1.config("vae_model").latent, b1.config("vae_model").kl_weight) == (8, 1e-3)
    rig = b1.config("method")
    assert (rig.layers, rig.gamma, rig.env_steps) == (6, 0.95, 600 * 1000)  # B.1: 600 epochs of 1,000 steps
    b2 = paper("b2_dreamer", "reach")
    c = b2.config("method")
    assert c.iterations == 2000 and c.imagine_starts == 0 and b2.evaluation.hand_reward is True  # B.2
    assert (c.deter, c.stoch, c.hidden, c.free_nats, c.model_lr, c.actor_lr, c.value_lr, c.horizon, c.lam) == (
        200, 30, 200, 3.0, 6e-4, 8e-5, 8e-5, 15, 0.95)  # Dreamer's defaults (Hafner et al. 2020)
    assert (c.gamma, c.value_layers, c.actor_layers, c.depth) == (0.95, 10, 10, 32)  # B.2
