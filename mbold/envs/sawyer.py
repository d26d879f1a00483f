"""A.3: the three simulated Sawyer tasks (reaching, object pushing, door sliding).

Every task is Meta-World's mocap-driven Sawyer (its arm, table and scene assets and
its ``SawyerMocapBase`` class) seen by one fixed oblique camera at 64x64 RGB. An
action a in [-1, 1]^4 moves the mocap target by ``action_scale * a[:3]`` (clipped
to the task's hand box) and drives the two fingers with a[3]; one step is 5
physics steps of 2.5 ms. The state of the world (``state_vector``) is qpos, qvel
and the mocap pose, so any stored state can be restored and rendered: a goal image
is a rendered state.

Per frame the env reports (``info``) what the study needs besides pixels: the
end-effector position, the 7 arm joint positions (the k-NN key of A.1) and the
positions of the task's objects (three boxes, or the door handle).
Success (Table 4) compares a task-specific measure of the final state with the
goal's: the end effector (reaching, 0.05 m), the boxes' xy positions (pushing,
0.05 m), the door's slide position (door sliding, 0.075 m). For pushing A.3 names
"the final distance to the goal of each relevant object" without saying how the
three boxes' distances combine; the authors' release, which produced the paper's
numbers, takes their mean, and so does this study's headline (``TaskSpec.reduce``);
``evaluate`` records the stricter criterion, every box within the threshold (the
largest distance), beside it.

Where A.3 is silent the tasks follow the release: reaching keeps the hand in a
5 cm band of heights and starts every episode with the hand at the table centre;
pushing and door sliding start the hand uniformly within 0.2 m of it.

The door scene of Lynch et al. (2020) is rebuilt from primitives: a cabinet at the
back of the table whose front panel slides along x over [0, 0.6] m, with a handle
the fingers can push sideways.
"""
from __future__ import annotations

import pathlib
from functools import cached_property

import mbold  # noqa: F401  (selects the EGL backend before mujoco loads)

import gymnasium as gym
import metaworld
import mujoco
import numpy as np
from gymnasium import spaces
from metaworld.sawyer_xyz_env import SawyerMocapBase

from mbold.core.tasks import SPECS
from mbold.envs.render import Camera, decimate_meshes

ASSETS = pathlib.Path(metaworld.__file__).parent / "assets"
BASE_XML = ASSETS / "sawyer_xyz" / "sawyer_reach_v3.xml"
# Bumped whenever the scenes, dynamics or rendering change: datasets and test goals
# in the cache are keyed by it, so stale artifacts are never reused.
ENV_VERSION = 3
TABLE_CENTRE = np.array([0.0, 0.6])
CAMERA = "oblique"
HAND_QUAT = np.array([1.0, 0.0, 1.0, 0.0]) / np.sqrt(2.0)
N_ARM_JOINTS = 7


BOX_HALF = (0.03, 0.04, 0.06)  # reference notes: box half-size
BOX_RGBA = ((0.85, 0.15, 0.1, 1), (0.1, 0.7, 0.2, 1), (0.15, 0.3, 0.9, 1))
DOOR_RANGE = (0.0, 0.6)  # slide joint range (m), as in the playroom desk
DOOR_X0 = -0.3  # world x of the door panel's centre at slide position 0
CABINET_Y = 0.85  # world y of the door panel


CAMERA_POS = (0.0, 1.25, 0.72)
CAMERA_PITCH = 45.0  # degrees below the horizontal
CAMERA_FOVY = 50.0


def _camera_quat(pitch_deg: float) -> np.ndarray:
    """Orientation of an upright camera looking along -y (towards the robot),
    tilted ``pitch_deg`` below the horizontal."""
    p = np.deg2rad(pitch_deg)
    x = np.array([-1.0, 0.0, 0.0])  # image right
    y = np.array([0.0, -np.sin(p), np.cos(p)])  # image up
    z = np.cross(x, y)  # the camera looks along -z
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.stack([x, y, z], axis=1).ravel())
    return quat


def build_spec(task: str) -> mujoco.MjSpec:
    """The task's MuJoCo model specification: Meta-World's Sawyer scene without its
    reach target, plus the task's objects and the study's camera."""
    spec = mujoco.MjSpec.from_file(str(BASE_XML))
    spec.detach_body(spec.body("obj"))
    spec.site("goal").delete()
    # Camera on the far side of the table looking back at the robot, 45 degrees down.
    spec.worldbody.add_camera(name=CAMERA, pos=list(CAMERA_POS), fovy=CAMERA_FOVY,
                              quat=list(_camera_quat(CAMERA_PITCH)))
    if task == "push":
        _add_boxes(spec)
    elif task == "door":
        _add_door(spec)
    elif task != "reach":
        raise ValueError(f"unknown task {task!r}; expected one of {sorted(SPECS)}")
    return spec


def _add_boxes(spec: mujoco.MjSpec) -> None:
    for i, rgba in enumerate(BOX_RGBA):
        body = spec.worldbody.add_body(name=f"box{i}", pos=[0.0, 0.0, BOX_HALF[2]])
        for axis, name in ((0, "x"), (1, "y")):
            ax = [0.0, 0.0, 0.0]
            ax[axis] = 1.0
            body.add_joint(name=f"box{i}_{name}", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=ax,
                           damping=20.0, frictionloss=0.5)
        body.add_geom(name=f"box{i}", type=mujoco.mjtGeom.mjGEOM_BOX, size=list(BOX_HALF),
                      rgba=list(rgba), friction=[0.6, 0.005, 0.0001])
        _box_inertia(body, 0.5, BOX_HALF)


def _add_door(spec: mujoco.MjSpec) -> None:
    cab = spec.worldbody.add_body(name="cabinet", pos=[0.0, CABINET_Y + 0.09, 0.0])
    cab.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.62, 0.05, 0.1], pos=[0, 0, 0.1],
                 rgba=[0.55, 0.5, 0.45, 1.0])
    door = spec.worldbody.add_body(name="door", pos=[DOOR_X0, CABINET_Y, 0.0])
    door.add_joint(name="door_slide", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1, 0, 0],
                   range=list(DOOR_RANGE), limited=mujoco.mjtLimited.mjLIMITED_TRUE,
                   damping=40.0, frictionloss=1.0)
    door.add_geom(name="door_panel", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.2, 0.035, 0.1],
                  pos=[0, 0, 0.1], rgba=[0.9, 0.6, 0.15, 1.0])
    door.add_geom(name="handle", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.02, 0.08, 0.04],
                  pos=[0, -0.115, 0.08], rgba=[0.15, 0.2, 0.7, 1.0])
    _box_inertia(door, 1.0, (0.2, 0.035, 0.1))


def _box_inertia(body, mass: float, half: tuple) -> None:
    """Explicit inertia of a solid box (Meta-World's compiler takes inertia from
    geom groups 4-5 only, so bodies built here declare theirs)."""
    a, b, c = (2 * h for h in half)
    body.explicitinertial = True
    body.mass = mass
    body.ipos = [0.0, 0.0, 0.0]
    body.inertia = [mass * (b * b + c * c) / 12, mass * (a * a + c * c) / 12,
                    mass * (a * a + b * b) / 12]


class SawyerTask(SawyerMocapBase):
    """One of the three tasks as a gymnasium ``Env``: 64x64x3 uint8 observations,
    4-D actions in [-1, 1], 30-step episodes.

    ``reset(options={"state": s})`` starts from a stored state vector; without it
    the start is random (hand within ``start_spread`` of the table centre, boxes or
    door uniform). Rendering uses the fast path of ``mbold.envs.render``.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 80}
    max_episode_steps = 30

    def __init__(self, task: str = "reach", image_size: int = 64, render_mode: str = "rgb_array",
                 decimation: float = 0.012, quality: str = "fast"):
        if task not in SPECS:
            raise ValueError(f"unknown task {task!r}; expected one of {sorted(SPECS)}")
        self.task = SPECS[task]
        self.image_size = image_size
        self.decimation = decimation
        SawyerMocapBase.__init__(self, str(BASE_XML), frame_skip=5, render_mode=render_mode,
                                 width=image_size, height=image_size)
        self.action_space = spaces.Box(-1.0, 1.0, (4,), np.float32)
        self.hand_low = np.array(self.task.hand_low)
        self.hand_high = np.array(self.task.hand_high)
        m = self.model
        self._arm_qadr = [m.jnt_qposadr[m.joint(f"right_j{i}").id] for i in range(N_ARM_JOINTS)]
        self._obj_qadr = self._object_qpos_addresses()
        self.camera = Camera(self.model, CAMERA, image_size, quality)
        self.steps = 0

    # --- construction -----------------------------------------------------------
    @cached_property
    def sawyer_observation_space(self):
        size = getattr(self, "image_size", 64)
        return spaces.Box(0, 255, (size, size, 3), np.uint8)

    def _initialize_simulation(self):
        spec = build_spec(self.task.name)
        if self.decimation:
            decimate_meshes(spec, self.decimation)
        model = spec.compile()
        return model, mujoco.MjData(model)

    def _object_qpos_addresses(self) -> np.ndarray:
        m = self.model
        if self.task.name == "push":
            names = [f"box{i}_{a}" for i in range(3) for a in "xy"]
        elif self.task.name == "door":
            names = ["door_slide"]
        else:
            names = []
        return np.array([m.jnt_qposadr[m.joint(n).id] for n in names], dtype=int)

    # --- state --------------------------------------------------------------------
    @property
    def state_size(self) -> int:
        return self.model.nq + self.model.nv + 7

    def state_vector(self) -> np.ndarray:
        """qpos, qvel, mocap position and quaternion, as one float64 vector."""
        d = self.data
        return np.concatenate([d.qpos, d.qvel, d.mocap_pos[0], d.mocap_quat[0]])

    def set_state_vector(self, state: np.ndarray) -> None:
        state = np.asarray(state, dtype=np.float64)
        if state.shape != (self.state_size,):
            raise ValueError(f"{self.task.name}: state vector of shape {state.shape}, "
                             f"expected ({self.state_size},)")
        nq, nv = self.model.nq, self.model.nv
        self.data.qpos[:] = state[:nq]
        self.data.qvel[:] = state[nq:nq + nv]
        self.data.mocap_pos[0] = state[nq + nv:nq + nv + 3]
        self.data.mocap_quat[0] = state[nq + nv + 3:]
        mujoco.mj_forward(self.model, self.data)

    def measurements(self) -> dict:
        """What the study stores with every frame besides the image."""
        d = self.data
        objects = np.zeros((self.task.n_objects, 3))
        if self.task.name == "push":
            objects[:] = [d.body(f"box{i}").xpos for i in range(3)]
        elif self.task.name == "door":
            objects[0] = d.geom("handle").xpos
        return {
            "ee_pos": d.body("hand").xpos.copy(),
            "arm_qpos": d.qpos[self._arm_qadr].copy(),
            "obj_pos": objects,
            "state": self.state_vector(),
        }

    def render(self) -> np.ndarray:
        return self.camera(self.data)

    def render_state(self, state: np.ndarray) -> np.ndarray:
        """The image of a stored state (leaves the env in that state)."""
        self.set_state_vector(state)
        return self.render()

    # --- episodes -----------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        gym.Env.reset(self, seed=seed)
        self.steps = 0
        options = options or {}
        if "state" in options:  # from a stored state on fresh data: what ran before does not matter
            mujoco.mj_resetData(self.model, self.data)
            self.reset_mocap_welds()
            self.set_state_vector(options["state"])
        else:
            self._random_start()
        return self.render(), self.measurements()

    def _settle_hand(self, pos: np.ndarray, steps: int = 40) -> None:
        mujoco.mj_resetData(self.model, self.data)
        self.reset_mocap_welds()
        for _ in range(steps):
            self.data.mocap_pos[0] = pos
            self.data.mocap_quat[0] = HAND_QUAT
            self.do_simulation([-1.0, 1.0], self.frame_skip)

    def _random_start(self) -> None:
        rng = self.np_random
        spread = self.task.start_spread
        hand = np.array([*TABLE_CENTRE + rng.uniform(-spread, spread, 2), self.task.hand_start_z])
        self._settle_hand(hand)
        if self.task.name == "push":
            self.data.qpos[self._obj_qadr] = self._place_boxes(rng, self.data.body("hand").xpos[:2])
        elif self.task.name == "door":
            self.data.qpos[self._obj_qadr] = rng.uniform(0.0, 0.3)
        self.data.qvel[:] = 0.0
        mujoco.mj_forward(self.model, self.data)

    @staticmethod
    def _place_boxes(rng, hand_xy, tries: int = 1000) -> np.ndarray:
        """Three box centres uniform in the table centre's [-0.2, 0.2]^2, clear of
        each other and of the hand (as slide-joint displacements)."""
        for _ in range(tries):
            xy = TABLE_CENTRE + rng.uniform(-0.2, 0.2, (3, 2))
            gaps = [np.abs(xy[i] - xy[j]) for i in range(3) for j in range(i + 1, 3)]
            apart = all(g[0] > 2 * BOX_HALF[0] + 0.01 or g[1] > 2 * BOX_HALF[1] + 0.01 for g in gaps)
            clear = np.all(np.linalg.norm(xy - hand_xy, axis=1) > 0.12)
            if apart and clear:
                return xy.ravel()
        raise RuntimeError("could not place three non-overlapping boxes")

    def simulate(self, action) -> dict:
        """Advance the physics by one step without rendering; returns the measurements."""
        action = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        if action.shape != (4,):
            raise ValueError(f"action of shape {action.shape}, expected (4,)")
        target = self.data.mocap_pos[0] + action[:3] * self.task.action_scale
        self.data.mocap_pos[0] = np.clip(target, self.hand_low, self.hand_high)
        self.data.mocap_quat[0] = HAND_QUAT
        self.do_simulation([action[3], -action[3]], self.frame_skip)
        # mj_step leaves positions of bodies at the last substep's start; recompute
        # them so that images and measurements describe the stored state exactly.
        mujoco.mj_forward(self.model, self.data)
        self.steps += 1
        return self.measurements()

    def rollout(self, state: np.ndarray, actions) -> np.ndarray:
        """The state vectors (N, state_size) that N action sequences (N, H, 4) end in
        from ``state``, each stepped as ``simulate`` steps it, in MuJoCo's native
        rollout on one thread: ``simulate`` moves the mocap target by the clipped action
        alone, so every substep's mocap pose and finger controls are known before the
        physics runs. Every sequence starts from a zero solver warm start, so the
        result depends on ``state`` and ``actions`` only. Leaves the env in ``state``."""
        from mujoco import rollout

        a = np.clip(np.asarray(actions, dtype=np.float64), -1.0, 1.0)
        if a.ndim != 3 or a.shape[2] != 4:
            raise ValueError(f"actions of shape {a.shape}, expected (N, H, 4)")
        self.set_state_vector(state)
        m, d, full = self.model, self.data, mujoco.mjtState.mjSTATE_FULLPHYSICS
        start = np.empty(mujoco.mj_stateSize(m, full))
        mujoco.mj_getState(m, d, start, full)
        targets, target = np.empty((*a.shape[:2], 3)), np.broadcast_to(d.mocap_pos[0], (len(a), 3))
        for t in range(a.shape[1]):
            target = np.clip(target + a[:, t, :3] * self.task.action_scale, self.hand_low, self.hand_high)
            targets[:, t] = target
        quat = np.broadcast_to(HAND_QUAT, (*a.shape[:2], 4))
        controls = np.repeat(np.concatenate([a[..., 3:], -a[..., 3:], targets, quat], -1), self.frame_skip, axis=1)
        spec = mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_MOCAP_POS | mujoco.mjtState.mjSTATE_MOCAP_QUAT
        states, _ = rollout.rollout(m, d, start, controls, control_spec=spec, initial_warmstart=np.zeros(m.nv))
        finals = []
        for final, target in zip(states[:, -1], targets[:, -1]):
            mujoco.mj_setState(m, d, final, full)  # the physics state: qpos and qvel, not the mocap pose
            d.mocap_pos[0], d.mocap_quat[0] = target, HAND_QUAT
            finals.append(self.state_vector())
        self.set_state_vector(state)
        return np.stack(finals)

    def step(self, action):
        info = self.simulate(action)
        truncated = self.steps >= self.max_episode_steps
        return self.render(), 0.0, False, truncated, info

    def close(self):
        self.camera.close()
        super().close()


# --- success (Table 4) -------------------------------------------------------------
def goal_distance(task: str, ee_pos, obj_pos, goal_ee_pos, goal_obj_pos, reduce: str | None = None) -> np.ndarray:
    """Distance of a final state to its goal on the quantity Table 4 names.

    Arrays may carry leading batch dimensions: ee_pos (..., 3), obj_pos (..., K, 3).
    reach: l2 of the end effector; push: the boxes' xy distances combined by
    ``reduce`` (default the task's ``TaskSpec.reduce``: the mean, the release's
    criterion; ``"max"``: the largest, every box within the threshold); door:
    absolute difference of the slide positions (the handle's x).
    """
    if task == "reach":
        return np.linalg.norm(np.asarray(ee_pos) - goal_ee_pos, axis=-1)
    obj, goal = np.asarray(obj_pos), np.asarray(goal_obj_pos)
    if task == "push":
        per_box = np.linalg.norm(obj[..., :2] - goal[..., :2], axis=-1)
        reduce = reduce or SPECS[task].reduce
        if reduce not in ("mean", "max"):
            raise ValueError(f"goal_distance: reduce must be 'mean' or 'max', got {reduce!r}")
        return per_box.mean(-1) if reduce == "mean" else per_box.max(-1)
    if task == "door":
        return np.abs(obj[..., 0, 0] - goal[..., 0, 0])
    raise ValueError(f"unknown task {task!r}")


def is_success(task: str, distance) -> np.ndarray:
    return np.asarray(distance) <= SPECS[task].threshold
