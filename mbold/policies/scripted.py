"""Reference controllers for the test goals (A.3).

``NoOp`` does nothing: its success rate says how many goals are solved by
standing still (it should be near 0). ``Scripted`` reads the true state of the
simulator and the goal's, and moves the hand with a hand-written strategy; its
success shows that the goals are reachable in 30 steps and that the success
checks recognise success. Neither sees pixels.
"""
from __future__ import annotations

import numpy as np

from mbold.envs.sawyer import BOX_HALF


class NoOp:
    name = "noop"

    def reset(self, env, goal: dict) -> None:
        pass

    def act(self, obs, info) -> np.ndarray:
        return np.zeros(4)


class Scripted:
    """Proportional control of the mocap target towards task-specific waypoints.

    reach: the goal's end-effector position. push: the box that the goal moves is
    approached from the side opposite its goal (going around it if needed), then
    pushed along the line to its goal. door: the hand goes beside the handle, on
    the side opposite the goal, and pushes it along x to the goal position.
    """

    name = "scripted"

    def reset(self, env, goal: dict) -> None:
        self.env, self.goal = env, goal
        if env.task.name == "push":
            moved = np.linalg.norm(goal["goal_obj_pos"][:, :2] - goal["start_obj_pos"][:, :2], axis=-1)
            self.box = int(np.argmax(moved))
        self.phase = "approach"

    def _towards(self, target: np.ndarray) -> np.ndarray:
        """Move the mocap target so that the hand closes on ``target``: the mocap
        part converges, the hand part (an integrator) removes the weld's lag."""
        env = self.env
        target = np.clip(target, env.hand_low, env.hand_high)
        hand = env.data.body("hand").xpos
        delta = (target - env.data.mocap_pos[0]) + 0.5 * (target - hand)
        return np.append(np.clip(delta / env.task.action_scale, -1.0, 1.0), -1.0)

    def act(self, obs, info) -> np.ndarray:
        task = self.env.task.name
        hand = info["ee_pos"]
        if task == "reach":
            return self._towards(self.goal["goal_ee_pos"])
        z = self.env.task.hand_low[2]
        if task == "push":
            return self._push(info, hand, z)
        if task == "door":
            return self._door(info, hand, z)
        raise ValueError(f"unknown task {task!r}")

    def _door(self, info, hand, z) -> np.ndarray:
        handle = info["obj_pos"][0]
        target_x = self.goal["goal_obj_pos"][0, 0]
        err = target_x - handle[0]
        if abs(err) < 0.01:
            return self._towards(np.array([hand[0], hand[1], z]))
        s = np.sign(err)
        y = handle[1] - 0.02  # level with the handle's middle
        clear_y = handle[1] - 0.16  # in front of the handle's tip
        beside = s * (handle[0] - hand[0])  # > 0: the hand is on the pushing side
        if self.phase == "push" and (0.02 < beside < 0.09) and abs(hand[1] - y) < 0.04:
            return self._towards(np.array([target_x - s * 0.045, y, z]))
        self.phase = "approach"
        if beside < 0.04:  # wrong side: back out in front of the handle, then cross over
            if hand[1] > clear_y + 0.03:
                return self._towards(np.array([hand[0], clear_y, z]))
            return self._towards(np.array([handle[0] - s * 0.07, clear_y, z]))
        if abs(hand[1] - y) < 0.025 and beside < 0.09:
            self.phase = "push"
        return self._towards(np.array([handle[0] - s * 0.06, y, z]))

    # the hand's half-extent in x (finger pads) and in y (the rail between the claws)
    HAND_HALF = (0.02, 0.06)

    def _push(self, info, hand, z) -> np.ndarray:
        box = info["obj_pos"][self.box, :2]
        target = self.goal["goal_obj_pos"][self.box, :2]
        to_goal = target - box
        dist = np.linalg.norm(to_goal)
        if dist < 0.01:
            self.phase = "done"
            return self._towards(np.array([*hand[:2], z]))
        d = to_goal / dist
        perp = np.array([-d[1], d[0]])
        reach = sum(abs(d[i]) * (BOX_HALF[i] + self.HAND_HALF[i]) for i in range(2)) + 0.005
        rel = hand[:2] - box
        along, across = rel @ d, rel @ perp
        if self.phase == "push" and along < 0 and abs(across) < 0.025:
            return self._towards(np.array([*(target - d * reach), z]))
        self.phase = "approach"
        pre = box - d * reach
        radius = reach + 0.06
        angle = np.arctan2(rel[1], rel[0])
        wanted = np.arctan2(-d[1], -d[0])
        turn = (wanted - angle + np.pi) % (2 * np.pi) - np.pi
        if abs(turn) < 0.3:  # behind the box: close in, then push
            if np.linalg.norm(hand[:2] - pre) < 0.02:
                self.phase = "push"
            return self._towards(np.array([*pre, z]))
        step = angle + np.clip(turn, -0.9, 0.9)  # walk around the box on a circle
        way = box + radius * np.array([np.cos(step), np.sin(step)])
        return self._towards(np.array([*way, z]))
