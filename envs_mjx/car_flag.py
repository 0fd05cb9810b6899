"""Car-Flag (docs/method.md#car-flag): a car on a rail must find out, at the blue flag, which end is green.

The car is a unit mass on a slide joint pushed by a motor (envs_mjx/assets/car_flag.xml);
MJX integrates it. Task logic (flags, information zone, rewards, expert) is jnp.

Rewards, as in the authors' environment: -0.01 at every step, the final one included, so
a flag step pays 0.99 (green) or -1.01 (red). Two rules for the green flag:
  reward_requires_zone=True (default, the authors'): the +1 and success come only if the
    blue zone was visited earlier in the episode (or on this step). Green without a visit
    ends the episode with -0.01 and success 0. The expert, which drives straight to green,
    passes the zone only when green is on the right: it succeeds in half the episodes.
  reward_requires_zone=False: any arrival at green pays 0.99 and succeeds (this project's
    default before 2026-12-16; docs/history.md's older Car-Flag results ran it).
"""
from typing import Any

import jax
import jax.numpy as jnp
from brax.envs.base import Env, State

from envs_mjx._mjx import load_model, make_data, mjx

MAX_SPEED = 0.07
MAX_POSITION = 1.1
POWER = 0.0015  # the motor gear: acceleration per unit of action (unit mass, dt = 1)
FLAG_POSITION = 1.0  # green and red flags sit at +1 and -1
ZONE_CENTER, ZONE_HALF_WIDTH = 0.5, 0.2  # blue flag: the side is observable inside
START_HALF_WIDTH = 0.2
STEP_REWARD, GREEN_BONUS, RED_PENALTY = -0.01, 1.0, -1.0  # the bonuses add to the step reward
MAX_EPISODE_STEPS = 160


class CarFlag(Env):
    """Brax-protocol Car-Flag whose dynamics run in MJX.

    Args:
      reward_requires_zone: pay +1 (and success) at the green flag only if the blue zone
        was visited in the episode (the authors' rule, default); False pays any arrival.
    """

    observation_size = 3  # (x, v, side seen at the blue flag or 0)
    state_size = 3  # (x, v, green side)
    action_size = 1
    discrete = False
    max_episode_steps = MAX_EPISODE_STEPS

    def __init__(self, reward_requires_zone: bool = True):
        self.reward_requires_zone = bool(reward_requires_zone)
        _, self._model = load_model("car_flag.xml")
        self._data0 = make_data(self._model)

    @property
    def backend(self) -> str:
        return "mjx"

    def reset(self, rng: jax.Array) -> State:
        key_x, key_side = jax.random.split(rng)
        x = jax.random.uniform(key_x, (), minval=-START_HALF_WIDTH, maxval=START_HALF_WIDTH)
        side = jnp.where(jax.random.bernoulli(key_side), 1.0, -1.0)
        data = self._data0.replace(qpos=x[None], qvel=jnp.zeros(1))
        info = {
            "side": side,
            "visited_zone": jnp.zeros((), bool),
            "steps": jnp.zeros((), jnp.int32),
            "truncation": jnp.zeros(()),
            "success": jnp.zeros(()),
        }
        return self._observe(data, info, reward=jnp.zeros(()), done=jnp.zeros(()))

    def step(self, state: State, action: jax.Array) -> State:
        data = state.pipeline_state
        a = jnp.clip(jnp.reshape(action, (-1,))[0], -1.0, 1.0)
        v = data.qvel[0]
        # The speed limit acts on the motor: push no harder than what brings v to the limit,
        # so that the integrated velocity is clip(v + POWER a) exactly.
        a = jnp.clip(a, (-MAX_SPEED - v) / POWER, (MAX_SPEED - v) / POWER)
        data = mjx.step(self._model, data.replace(ctrl=a[None]))
        x = jnp.clip(data.qpos[0], -MAX_POSITION, MAX_POSITION)
        v = jnp.where((x <= -MAX_POSITION) & (data.qvel[0] < 0), 0.0, data.qvel[0])
        data = data.replace(qpos=x[None], qvel=v[None])

        info = dict(state.info)
        side = info["side"]
        in_zone = jnp.abs(x - ZONE_CENTER) <= ZONE_HALF_WIDTH
        visited = info["visited_zone"] | in_zone
        at_green = jnp.where(side > 0, x >= FLAG_POSITION, x <= -FLAG_POSITION)
        at_red = jnp.where(side > 0, x <= -FLAG_POSITION, x >= FLAG_POSITION)
        paid = at_green & (visited if self.reward_requires_zone else True)
        reward = STEP_REWARD + jnp.where(paid, GREEN_BONUS, jnp.where(at_red, RED_PENALTY, 0.0))
        steps = info["steps"] + 1
        terminated = at_green | at_red
        truncated = (steps >= MAX_EPISODE_STEPS) & ~terminated
        info.update(
            visited_zone=visited,
            steps=steps,
            truncation=truncated.astype(jnp.float32),
            success=paid.astype(jnp.float32),
        )
        done = (terminated | truncated).astype(jnp.float32)
        return self._observe(data, info, reward=reward, done=done)

    def _observe(self, data: Any, info: dict, reward: jax.Array, done: jax.Array) -> State:
        x, v, side = data.qpos[0], data.qvel[0], info["side"]
        in_zone = jnp.abs(x - ZONE_CENTER) <= ZONE_HALF_WIDTH
        obs = jnp.stack([x, v, jnp.where(in_zone, side, 0.0)])
        info = dict(info)
        info["privileged_state"] = jnp.stack([x, v, side])
        info["expert_action"] = side[None]  # full power toward the green flag
        return State(pipeline_state=data, obs=obs, reward=reward, done=done, info=info)
