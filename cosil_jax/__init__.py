"""cosil-jax: COSIL and baselines for RL under partial observability with state experts.

    import cosil_jax as cj
    cfg = cj.load_config("configs/car_flag/cosil.yaml", overrides={"train.total_env_steps": 20000})
    out = jax.jit(cj.make_train(cfg))(jax.random.PRNGKey(0))

The package is flat and reads in layers, bottom to top: types (config, batch), pieces
(networks, divergence, buffer, envs, experts, bridge), losses, assembly (algorithms and
env registries, validate, learner, rollout, train) and tools (CLI, reporting, resume,
compare, and this public API). A module imports from its own layer or below only, with
no cycles (tests/test_layers.py); the README's "What is here" maps every module.

Layer: tools.
"""
import envs_mjx  # noqa: F401  (imports mujoco quietly before anything else does)
from cosil_jax import envs
from cosil_jax.adapters import from_brax, from_gymnax
from cosil_jax.config import Config, ConfigError
from cosil_jax.envs import make_env, register_env, registered_envs
from cosil_jax.train import Reporter, TrainOutput, evaluate, make_train
from cosil_jax.validate import load_config

__all__ = [
    "Config", "ConfigError", "Reporter", "TrainOutput", "envs", "evaluate", "from_brax", "from_gymnax",
    "load_config", "make_env", "make_train", "register_env", "registered_envs",
]
