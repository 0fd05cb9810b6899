"""cosil-jax: COSIL and baselines for RL under partial observability with state experts.

    import cosil_jax as cj
    cfg = cj.load_config("configs/car_flag/cosil.yaml", overrides={"train.total_env_steps": 20000})
    out = jax.jit(cj.make_train(cfg))(jax.random.PRNGKey(0))
"""
import jax

import envs_mjx  # noqa: F401  (imports mujoco quietly before anything else does)

# Full-size training runs with host callbacks inside the scan hung a few times on this
# CPU: 0% CPU inside XLA's execute, every XLA thread waiting on an AsyncValue. JAX issue
# 25861 reports hangs of exactly this shape (callbacks inside while loops) that go away
# with the CPU client's asynchronous dispatch off; one jitted call per run loses nothing.
jax.config.update("jax_cpu_enable_async_dispatch", False)
from cosil_jax import envs
from cosil_jax.adapters import from_brax, from_gymnax
from cosil_jax.config import Config, ConfigError, load_config
from cosil_jax.envs import make_env, register_env, registered_envs
from cosil_jax.train import Reporter, TrainOutput, evaluate, make_train

__all__ = [
    "Config", "ConfigError", "Reporter", "TrainOutput", "envs", "evaluate", "from_brax", "from_gymnax",
    "load_config", "make_env", "make_train", "register_env", "registered_envs",
]
