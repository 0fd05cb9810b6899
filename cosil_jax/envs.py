"""The environment registry: domain names to Brax-protocol environments.

Every environment exposes, besides reset/step, the sizes the networks need and, in
`State.info`, the privileged state, the expert action mu(s) and a success flag.
"""
import importlib
from typing import Any

# name -> "module:Class"; imported lazily so that one domain's dependencies
# (MJX, Box2D, pybullet) are only needed when that domain is used.
_REGISTRY = {
    "car_flag": "envs_mjx.car_flag:CarFlag",
    "bumps_1d": "envs_mjx.bumps_1d:Bumps1D",
    "bumps_2d": "envs_mjx.bumps_2d:Bumps2D",
}


def registered_envs() -> list[str]:
    return sorted(_REGISTRY)


def env_spec(name: str) -> type:
    """The environment class, whose class attributes give its sizes."""
    if name not in _REGISTRY:
        raise ValueError(f"unknown environment {name!r}; registered: {', '.join(registered_envs())}")
    module, cls = _REGISTRY[name].split(":")
    return getattr(importlib.import_module(module), cls)


def make_env(name: str, **kwargs: Any):
    """Builds a registered environment, e.g. make_env("car_flag", reward_requires_zone=True)."""
    return env_spec(name)(**kwargs)
