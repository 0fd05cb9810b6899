"""cosil-jax: COSIL and baselines for RL under partial observability with state experts.

    import cosil_jax as cj
    cfg = cj.load_config("configs/car_flag/cosil.yaml", overrides={"train.total_env_steps": 20000})
    out = jax.jit(cj.make_train(cfg))(jax.random.PRNGKey(0))
"""
import envs_mjx  # noqa: F401  (imports mujoco quietly before anything else does)
from cosil_jax.config import Config, ConfigError, load_config
from cosil_jax.envs import make_env, registered_envs
from cosil_jax.train import Reporter, TrainOutput, evaluate, make_train

__all__ = [
    "Config", "ConfigError", "Reporter", "TrainOutput", "evaluate", "load_config", "make_env",
    "make_train", "registered_envs",
]
