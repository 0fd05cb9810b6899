"""Bumps-1D (docs/method.md#bumps-1d): find the right one of two bumps by touch and push it to the right.

The gripper moves on 15 cells. Its finger is compliant (soft) or stiff (hard) per
action; the finger angle it observes comes from MJX physics: the finger rides over a
bump and stays deflected on it (envs_mjx/assets/bumps_1d.xml, envs_mjx/_bumps.py). The
cell grid, layouts, pushes, rewards and the expert are task logic in jnp.

Actions: 0 left-soft, 1 left-hard, 2 right-soft, 3 right-hard (int32 index).
Finger angle classes: 0 left (hinge angle < -0.11), 1 neutral, 2 right (> 0.15).
"""
import itertools

import jax
import jax.numpy as jnp
import numpy as np
from brax.envs.base import State

from envs_mjx import _bumps

NUM_CELLS = 15  # gripper positions 0..14
CELL = 0.05  # metres per cell (see the MJCF file for why)
MAX_EPISODE_STEPS = 100
LEFT, NEUTRAL, RIGHT = 0, 1, 2
LEFT_THRESHOLD, RIGHT_THRESHOLD = -0.11, 0.15  # the reference's, on the hinge angle
LEFT_SOFT, LEFT_HARD, RIGHT_SOFT, RIGHT_HARD = 0, 1, 2, 3

# Every layout the task allows (docs/method.md#bumps-1d): bump1 in [2, 10], bump2 in [4, 12], 2 <= bump2 - bump1 <= 7.
LAYOUTS = np.array([(b1, b2) for b1, b2 in itertools.product(range(2, 11), range(4, 13)) if 2 <= b2 - b1 <= 7],
                   np.int32)


def finger_class(angle: jax.Array) -> jax.Array:
    return jnp.where(angle < LEFT_THRESHOLD, LEFT, jnp.where(angle > RIGHT_THRESHOLD, RIGHT, NEUTRAL))


def expert_action(x: jax.Array, bumps: jax.Array) -> jax.Array:
    """mu(s): right of the right bump go left-soft; left of its left neighbour cell go
    right-soft; on that neighbour cell push right with the stiff finger."""
    right_bump = bumps[1]
    return jnp.where(x >= right_bump, LEFT_SOFT, jnp.where(x < right_bump - 1, RIGHT_SOFT, RIGHT_HARD)).astype(jnp.int32)


def start_gap_bounds(bumps: jax.Array) -> jax.Array:
    """[3, 2] inclusive cell ranges of the gaps left of, between and right of the bumps."""
    b1, b2 = bumps[0], bumps[1]
    return jnp.array([[0, b1 - 1], [b1 + 1, b2 - 1], [b2 + 1, NUM_CELLS - 1]])


class Bumps1D(_bumps.BumpsEnv):
    """Brax-protocol Bumps-1D whose finger physics runs in MJX.

    Args:
      withhold_straight_run: no reward when the agent started between the bumps (b1 < x0
        < b2) and pushes the right bump at step number b2 - x0 exactly: a straight run
        right, which needs no information gathering (the reference's formula, default on).
        From x0 = b2 - 1 the first action is soft, so the earliest push comes at step 2
        and is never withheld.
    """

    observation_size = 3  # (x / 14, finger class / 2, last action / 3, -1/3 at reset)
    state_size = 4  # (x / 14, finger class / 2, bump1 / 14, bump2 / 14)
    action_size = 4
    max_episode_steps = MAX_EPISODE_STEPS

    def __init__(self, withhold_straight_run: bool = True):
        self.withhold_straight_run = bool(withhold_straight_run)
        super().__init__("bumps_1d.xml")

    def _bump_pos(self, bumps: jax.Array) -> jax.Array:
        return jnp.stack([bumps * CELL, jnp.zeros(2), self._bump_height], axis=-1).astype(jnp.float32)

    def reset(self, rng: jax.Array) -> State:
        key_layout, key_gap, key_x = jax.random.split(rng, 3)
        bumps = jnp.asarray(LAYOUTS)[jax.random.randint(key_layout, (), 0, len(LAYOUTS))]
        gap = jax.random.randint(key_gap, (), 0, 3)
        low, high = start_gap_bounds(bumps)[gap]
        return self.reset_to(jax.random.randint(key_x, (), low, high + 1), bumps)

    def reset_to(self, x: jax.Array, bumps: jax.Array) -> State:
        """The initial state with the gripper at cell x and the bumps at cells `bumps` [2]."""
        x, bumps = jnp.asarray(x, jnp.int32), jnp.asarray(bumps, jnp.int32)
        data = self._data0.replace(
            qpos=jnp.zeros(2).at[0].set(x * CELL), mocap_pos=self._bump_pos(bumps))
        info = {
            "x": x,
            "bumps": bumps,
            "finger": jnp.asarray(NEUTRAL, jnp.int32),
            "last_action": jnp.asarray(-1, jnp.int32),
            # The step number whose push goes unpaid, or -1 for a start outside the bumps.
            "withheld_step": jnp.where((bumps[0] < x) & (x < bumps[1]), bumps[1] - x, -1).astype(jnp.int32),
            "steps": jnp.zeros((), jnp.int32),
            "truncation": jnp.zeros(()),
            "success": jnp.zeros(()),
        }
        return self._observe(data, info, reward=jnp.zeros(()), done=jnp.zeros(()))

    def step(self, state: State, action: jax.Array) -> State:
        info = dict(state.info)
        action = jnp.clip(jnp.reshape(action, ()).astype(jnp.int32), 0, 3)
        action = jnp.where(info["steps"] == 0, action & ~1, action)  # the first action is soft
        hard = (action & 1) == 1
        direction = jnp.where(action >= RIGHT_SOFT, 1, -1)
        x, bumps, finger = info["x"], info["bumps"], info["finger"]
        # A stiff finger pushes the bump in front of it, or the one it rests on when it
        # leans back from the move (left while moving right, right while moving left).
        leaning_back = finger == jnp.where(direction > 0, LEFT, RIGHT)
        pushed = hard & (((finger == NEUTRAL) & (bumps == x + direction)) | (leaning_back & (bumps == x)))
        new_x = jnp.clip(x + direction, 0, NUM_CELLS - 1)
        new_bumps = bumps + jnp.where(pushed, direction, 0)
        stiffness = jnp.where(hard, _bumps.HARD_STIFFNESS, _bumps.SOFT_STIFFNESS)
        data = _bumps.move(self._model, state.pipeline_state, (new_x * CELL)[None].astype(jnp.float32),
                           self._bump_pos(new_bumps), stiffness)
        finger = finger_class(data.qpos[1]).astype(jnp.int32)

        steps = info["steps"] + 1
        withheld = self.withhold_straight_run & (steps == info["withheld_step"])
        paid = pushed[1] & (direction > 0) & ~withheld
        terminated = jnp.any(pushed)
        truncated = (steps >= MAX_EPISODE_STEPS) & ~terminated
        info.update(
            x=new_x, bumps=new_bumps, finger=finger, last_action=action,
            steps=steps, truncation=truncated.astype(jnp.float32), success=paid.astype(jnp.float32),
        )
        done = (terminated | truncated).astype(jnp.float32)
        return self._observe(data, info, reward=paid.astype(jnp.float32), done=done)

    def _observe(self, data, info: dict, reward: jax.Array, done: jax.Array) -> State:
        x = info["x"].astype(jnp.float32) / (NUM_CELLS - 1)
        finger = info["finger"].astype(jnp.float32) / 2.0
        obs = jnp.stack([x, finger, info["last_action"].astype(jnp.float32) / 3.0])
        info = dict(info)
        info["privileged_state"] = jnp.concatenate([jnp.stack([x, finger]), info["bumps"] / (NUM_CELLS - 1)])
        info["expert_action"] = expert_action(info["x"], info["bumps"])
        return State(pipeline_state=data, obs=obs, reward=reward, done=done, info=info)
