"""LunarLander-P and -V (docs/method.md#lunarlander-p-and-lunarlander-v): gymnasium's continuous LunarLander (Box2D), 160 steps,
through the host bridge (cosil_jax/envs/bridge.py).

The privileged state is the full 8-dim observation (x, y, vx, vy, angle, angular
velocity, left leg contact, right leg contact). -P observes the positions
(0, 1, 4, 6, 7), -V the velocities (2, 3, 5, 6, 7). The expert is a Markovian SAC policy
trained on the full state (`cosil train-expert configs/lunarlander_expert.yaml`) that
ships with the package; its action is computed in JAX from the privileged state. There
is no success flag: report the return. `lunarlander` is gymnasium's own task (the full
state, 1000 steps, no expert), for training experts on landings that take longer.
"""
import functools
from pathlib import Path
from typing import Optional

import jax.numpy as jnp

from cosil_jax.envs.adapters import PartiallyObserved
from cosil_jax.envs.bridge import HostEnv
from cosil_jax.envs.state_expert import load_expert, packaged_expert_dir
from envs_py.gym_factories import LUNAR_LANDER_STEPS as MAX_EPISODE_STEPS
from envs_py.gym_factories import lunar_lander as make_gym_env

STATE_SIZE, ACTION_SIZE = 8, 2
GYMNASIUM_STEPS = 1000  # LunarLander-v3's own limit
POSITION_FIELDS = (0, 1, 4, 6, 7)
VELOCITY_FIELDS = (2, 3, 5, 6, 7)


def _require_box2d():
    try:
        import Box2D  # noqa: F401
        import gymnasium  # noqa: F401
    except ImportError as error:
        raise ImportError(
            f"LunarLander needs gymnasium with Box2D ({error}); install it with: pip install -e \".[box2d]\""
        ) from None


class _LunarLander(PartiallyObserved):
    """Args:
      expert: "packaged" (the shipped SAC expert), "none" (no expert: for training one
        with `cosil train-expert`), or the path of an expert directory; None: the
        domain's default_expert.
      num_workers: worker processes stepping the Box2D instances (0: this process).
    """

    fields: tuple = ()
    observation_size = 5
    state_size = STATE_SIZE
    action_size = ACTION_SIZE
    discrete = False
    max_episode_steps = MAX_EPISODE_STEPS
    reports_success = False

    default_expert = "packaged"

    def __init__(self, expert: Optional[str] = None, num_workers: int = 0):
        _require_box2d()
        directory = self.saved_expert_dir(expert)
        self.has_expert = directory is not None
        if directory is None:
            mu = lambda s: jnp.zeros(ACTION_SIZE)  # noqa: E731  (never read: has_expert is checked)
        else:
            mu = load_expert(directory, STATE_SIZE, ACTION_SIZE)
        steps = self.max_episode_steps
        base = HostEnv(functools.partial(make_gym_env, max_episode_steps=steps), STATE_SIZE, ACTION_SIZE, steps,
                       num_workers=num_workers)
        fields = jnp.asarray(self.fields)
        super().__init__(base, observe=lambda s: s[..., fields], expert=mu, max_episode_steps=steps)

    @classmethod
    def saved_expert_dir(cls, expert: Optional[str] = None, **_) -> Optional[Path]:
        """The directory of the saved expert these env options load (None: no expert)."""
        expert = cls.default_expert if expert is None else expert
        if expert == "none":
            return None
        return packaged_expert_dir("lunarlander") if expert == "packaged" else Path(expert)


class LunarLanderP(_LunarLander):
    fields = POSITION_FIELDS


class LunarLanderV(_LunarLander):
    fields = VELOCITY_FIELDS


class LunarLander(_LunarLander):
    """Gymnasium's continuous LunarLander as gymnasium defines it: the full state observed
    and its own 1000-step limit, no expert by default. A state expert trained here sees
    landings that end after step 160, which the -P/-V episodes cut off."""

    fields = tuple(range(STATE_SIZE))
    observation_size = STATE_SIZE
    max_episode_steps = GYMNASIUM_STEPS
    default_expert = "none"
