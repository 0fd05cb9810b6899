"""The environment registry: domain names to Brax-protocol environments.

Every environment exposes, besides reset/step, the sizes the networks need and, in
`State.info`, the privileged state, the expert action mu(s) and a success flag.
Domains register as "module:Class" (imported lazily, so that one domain's dependencies
(MJX, Box2D, pybullet) are only needed when that domain is used); users add their own
with `register_env(name, factory)` (cosil_jax/envs/adapters.py builds such envs).
"""
import importlib
import inspect
from typing import Any, Callable, Optional, Union

from cosil_jax.envs.adapters import FullyObserved, TimeLimitTerminal
from cosil_jax.envs.state_expert import expert_digest

_REGISTRY: dict[str, Union[str, Callable]] = {
    "car_flag": "envs_mjx.car_flag:CarFlag",
    "bumps_1d": "envs_mjx.bumps_1d:Bumps1D",
    "bumps_2d": "envs_mjx.bumps_2d:Bumps2D",
    "minigrid_memory": "envs_jax.minigrid_memory:MinigridMemory",
    "minigrid_crossing": "envs_jax.minigrid_crossing:MinigridCrossing",
    "block_picking": "envs_py.block_picking:BlockPicking",
    "lunarlander": "envs_py.lunar_lander:LunarLander",
    "lunarlander_p": "envs_py.lunar_lander:LunarLanderP",
    "lunarlander_v": "envs_py.lunar_lander:LunarLanderV",
}
_SPECS: dict[str, Any] = {}  # built once for factories, whose sizes are only known on an instance


def registered_envs() -> list[str]:
    return sorted(_REGISTRY)


def is_builtin_in_xla(name: str) -> bool:
    """True for a domain of this package written in JAX (envs_mjx, envs_jax), which runs
    wholly inside XLA; False for the host domains (envs_py, stepped through
    cosil_jax/envs/bridge.py) and for envs added or replaced by register_env."""
    entry = _REGISTRY.get(name)
    return isinstance(entry, str) and entry.startswith(("envs_mjx.", "envs_jax."))


def register_env(name: str, factory: Callable) -> None:
    """Makes make_env(name, **kwargs) call factory(**kwargs), e.g. an adapted gymnax env."""
    if not callable(factory):
        raise TypeError(f"register_env({name!r}, ...): the factory must be callable, got {factory!r}")
    _REGISTRY[name] = factory
    _SPECS.pop(name, None)


def _entry(name: str):
    if name not in _REGISTRY:
        raise ValueError(f"unknown environment {name!r}; registered: {', '.join(registered_envs())}")
    entry = _REGISTRY[name]
    if isinstance(entry, str):
        module, cls = entry.split(":")
        return getattr(importlib.import_module(module), cls)
    return entry


def env_spec(name: str):
    """An object whose attributes give the env's sizes: the class of a built-in domain,
    or an instance of a registered factory's env."""
    entry = _entry(name)
    if isinstance(entry, type):
        return entry
    if name not in _SPECS:
        _SPECS[name] = entry()
    return _SPECS[name]


def saved_expert_digest(env_cfg) -> Optional[str]:
    """The digest (cosil_jax/envs/state_expert.py) of the saved state expert that the env of a
    config's env section loads; None for envs without `saved_expert_dir` (their expert
    is code, absent, or not declared: user envs) and for env options that load none.

    Found without building the env: a domain with a saved expert names its directory
    through a class-level `saved_expert_dir(**env options)`."""
    locate = getattr(_entry(env_cfg.name), "saved_expert_dir", None)
    directory = locate(**env_cfg.kwargs) if locate is not None else None
    return expert_digest(directory) if directory is not None else None


def env_options(name: str) -> list[str]:
    """The keyword options of an env (the valid keys of env.kwargs)."""
    entry = _entry(name)
    target = entry.__init__ if isinstance(entry, type) else entry
    return [p for p in inspect.signature(target).parameters if p != "self"]


def make_env(name: str, **kwargs: Any):
    """Builds a registered environment, e.g. make_env("car_flag", reward_requires_zone=True)."""
    return _entry(name)(**kwargs)


def env_from_config(env_cfg):
    """The env of a config's env section; observe_state exposes the privileged state as
    the observation (Markovian agents such as the state expert), time_limit_terminal
    ends the task at the time limit (cosil_jax/envs/adapters.py TimeLimitTerminal)."""
    env = make_env(env_cfg.name, **env_cfg.kwargs)
    if env_cfg.observe_state:
        env = FullyObserved(env)
    if env_cfg.time_limit_terminal:
        env = TimeLimitTerminal(env)
    return env
