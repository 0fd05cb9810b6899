"""cosil-jax: COSIL and baselines for RL under partial observability with state experts.

    import cosil_jax as cj
    cfg = cj.load_config("configs/car_flag/cosil.yaml", overrides={"train.total_env_steps": 20000})
    out = jax.jit(cj.make_train(cfg))(jax.random.PRNGKey(0))

The layers are the folders, bottom to top: core (types), nets, storage, envs (with the domain
packages envs_mjx, envs_jax, envs_py), algorithms, training, tools, this public API, and cli.
A module imports from its own folder or below only, with no cycles (tests/test_layers.py);
docs/design.md maps every module.
"""
import envs_mjx  # noqa: F401  (imports mujoco quietly before anything else does)
from cosil_jax import envs
from cosil_jax.envs.adapters import from_brax, from_gymnax
from cosil_jax.core.config import Config, ConfigError
from cosil_jax.envs import make_env, register_env, registered_envs
from cosil_jax.training.train import Reporter, TrainOutput, evaluate, make_train
from cosil_jax.training.validate import load_config

__all__ = [
    "Config", "ConfigError", "Reporter", "TrainOutput", "envs", "evaluate", "from_brax", "from_gymnax",
    "load_config", "make_env", "make_train", "register_env", "registered_envs",
]
