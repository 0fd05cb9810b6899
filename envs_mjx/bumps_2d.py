"""Bumps-2D (docs/method.md#bumps-2d): on a 4x4 grid, touch both bumps, then Stay on the bigger one.

The gripper's finger is always compliant. Riding onto a bump deflects it, further on
the bigger bump (taller and wider in envs_mjx/assets/bumps_2d.xml), so the observed
finger angle tells the bumps apart; MJX produces the angle (envs_mjx/_bumps.py).

Actions: 0 left (-x), 1 right (+x), 2 backward (-y), 3 forward (+y), 4 stay.
Finger angle classes (reference thresholds on the signed deflection along the axis that
deflected most): 0 below -0.2, 1 below -0.08, 2 neutral, 3 above 0.1, 4 above 0.2.
"""
import itertools

import jax
import jax.numpy as jnp
import numpy as np
from brax.envs.base import State

from envs_mjx import _bumps

GRID = 4
CELL = 0.06  # metres per cell (see the MJCF file for why)
MAX_EPISODE_STEPS = 100
LEFT, RIGHT, BACKWARD, FORWARD, STAY = range(5)
MOVES = np.array([[-1, 0], [1, 0], [0, -1], [0, 1], [0, 0]], np.int32)
NEUTRAL = 2

_CELLS = list(itertools.product(range(GRID), range(GRID)))
# Ordered (bigger, smaller) bump cells with squared distance > 1 (neither equal nor adjacent).
LAYOUTS = np.array([(a, b) for a, b in itertools.product(_CELLS, _CELLS)
                    if (a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2 > 1], np.int32)  # [N, 2, 2]


def finger_class(tilt: jax.Array) -> jax.Array:
    """Five classes from the hinge angles (tilt along x, tilt along y)."""
    angle = jnp.where(jnp.abs(tilt[0]) >= jnp.abs(tilt[1]), tilt[0], tilt[1])
    return jnp.select([angle < -0.2, angle < -0.08, angle > 0.2, angle > 0.1], [0, 1, 4, 3], NEUTRAL)


def expert_action(cell: jax.Array, bumps: jax.Array) -> jax.Array:
    """mu(s): along x first, then along y, to the bigger bump; then Stay."""
    dx, dy = bumps[0, 0] - cell[0], bumps[0, 1] - cell[1]
    return jnp.select([dx > 0, dx < 0, dy > 0, dy < 0], [RIGHT, LEFT, FORWARD, BACKWARD], STAY).astype(jnp.int32)


class Bumps2D(_bumps.BumpsEnv):
    """Brax-protocol Bumps-2D whose finger physics runs in MJX."""

    observation_size = 4  # (x / 3, y / 3, finger class / 4, last action / 4, -1/4 at reset)
    state_size = 7  # (x / 3, y / 3, finger class / 4, bump1 x, y / 3, bump2 x, y / 3)
    action_size = 5
    max_episode_steps = MAX_EPISODE_STEPS

    def __init__(self):
        super().__init__("bumps_2d.xml")

    def _bump_pos(self, bumps: jax.Array) -> jax.Array:
        return jnp.concatenate([bumps * CELL, self._bump_height[:, None]], axis=-1).astype(jnp.float32)

    def reset(self, rng: jax.Array) -> State:
        key_layout, key_start = jax.random.split(rng)
        bumps = jnp.asarray(LAYOUTS)[jax.random.randint(key_layout, (), 0, len(LAYOUTS))]
        cells = jnp.asarray(_CELLS, jnp.int32)
        free = ~jnp.any(jnp.all(cells[:, None] == bumps[None], axis=-1), axis=-1)
        return self.reset_to(cells[jax.random.choice(key_start, len(_CELLS), p=free / jnp.sum(free))], bumps)

    def reset_to(self, cell: jax.Array, bumps: jax.Array) -> State:
        """The initial state with the gripper at `cell` [2] and the bigger and smaller
        bumps at `bumps` [2, 2]."""
        cell, bumps = jnp.asarray(cell, jnp.int32), jnp.asarray(bumps, jnp.int32)
        data = self._data0.replace(qpos=jnp.zeros(4).at[:2].set(cell * CELL), mocap_pos=self._bump_pos(bumps))
        info = {
            "cell": cell,
            "bumps": bumps,
            "touched": jnp.zeros(2, bool),
            "finger": jnp.asarray(NEUTRAL, jnp.int32),
            "last_action": jnp.asarray(-1, jnp.int32),
            "steps": jnp.zeros((), jnp.int32),
            "truncation": jnp.zeros(()),
            "success": jnp.zeros(()),
        }
        return self._observe(data, info, reward=jnp.zeros(()), done=jnp.zeros(()))

    def step(self, state: State, action: jax.Array) -> State:
        info = dict(state.info)
        action = jnp.clip(jnp.reshape(action, ()).astype(jnp.int32), 0, 4)
        cell = jnp.clip(info["cell"] + jnp.asarray(MOVES)[action], 0, GRID - 1)
        data = _bumps.move(self._model, state.pipeline_state, (cell * CELL).astype(jnp.float32),
                           state.pipeline_state.mocap_pos, jnp.float32(_bumps.SOFT_STIFFNESS))
        on_bump = jnp.all(info["bumps"] == cell[None], axis=-1)  # [2]
        touched = info["touched"] | on_bump
        paid = (action == STAY) & on_bump[0] & jnp.all(touched)
        steps = info["steps"] + 1
        truncated = (steps >= MAX_EPISODE_STEPS) & ~paid
        info.update(
            cell=cell, touched=touched, finger=finger_class(data.qpos[2:]).astype(jnp.int32), last_action=action,
            steps=steps, truncation=truncated.astype(jnp.float32), success=paid.astype(jnp.float32),
        )
        done = (paid | truncated).astype(jnp.float32)
        return self._observe(data, info, reward=paid.astype(jnp.float32), done=done)

    def _observe(self, data, info: dict, reward: jax.Array, done: jax.Array) -> State:
        position = info["cell"].astype(jnp.float32) / (GRID - 1)
        finger = info["finger"].astype(jnp.float32) / 4.0
        obs = jnp.concatenate([position, jnp.stack([finger, info["last_action"].astype(jnp.float32) / 4.0])])
        info = dict(info)
        info["privileged_state"] = jnp.concatenate(
            [position, finger[None], info["bumps"].reshape(-1).astype(jnp.float32) / (GRID - 1)])
        info["expert_action"] = expert_action(info["cell"], info["bumps"])
        return State(pipeline_state=data, obs=obs, reward=reward, done=done, info=info)
