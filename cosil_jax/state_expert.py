"""State experts mu(s) as trained Markovian policies: saved by `cosil train-expert`,
loaded as a JAX function of the privileged state for use inside the jitted loop.

An expert directory holds the training config (config.yaml) and an orbax checkpoint of
the actor (checkpoints/<step>/). Experts that ship with the package live under
cosil_jax/experts/<name>/ and are found with importlib.resources.
"""
from importlib import resources
from pathlib import Path
from typing import Callable

import jax
import jax.numpy as jnp
import yaml

from cosil_jax import checkpoint
from cosil_jax.exploration import policy_mode


def packaged_expert_dir(name: str) -> Path:
    return Path(str(resources.files("cosil_jax") / "experts" / name))


def save_expert(directory: Path, cfg, actor_params, step: int) -> Path:
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    (directory / "config.yaml").write_text(yaml.safe_dump(cfg.to_dict(), sort_keys=False))
    writer = checkpoint.CheckpointWriter(directory / "checkpoints")
    writer.save(step, actor_params)
    writer.close()
    return directory


def load_expert(directory: Path, state_size: int, action_size: int, discrete: bool = False) -> Callable:
    """mu(s): the deterministic action of the saved Markovian actor, for one state [S]."""
    from cosil_jax.config import load_config
    from cosil_jax.networks import make_networks

    directory = Path(directory)
    if not (directory / "config.yaml").is_file():
        raise FileNotFoundError(f"{directory} is not an expert directory (no config.yaml); "
                                "train one with `cosil train-expert CONFIG --out DIR`")
    cfg = load_config(directory / "config.yaml")
    if cfg.network.rnn != "none":
        raise ValueError(f"{directory}: a state expert must be Markovian (network.rnn: none), got {cfg.network.rnn!r}")
    networks = make_networks(cfg.network, state_size, action_size, discrete)
    template = networks.init(jax.random.PRNGKey(0))["actor"]
    params = jax.tree.map(jnp.asarray, checkpoint.restore(directory / "checkpoints", template))

    def expert(s):
        out, _ = networks.actor(params, jnp.zeros((1, 1, action_size)), s[None, None], networks.initial_carry((1,)))
        return policy_mode(networks, jax.tree.map(lambda x: x[0, 0], out))

    return expert
