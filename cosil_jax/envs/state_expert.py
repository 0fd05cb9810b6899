"""State experts mu(s) as trained Markovian policies: saved by `cosil train-expert`,
loaded as a JAX function of the privileged state for use inside the jitted loop.

An expert directory holds the training config (config.yaml) and an orbax checkpoint of
the actor (checkpoints/<step>/). Experts that ship with the package live under
cosil_jax/experts/<name>/ and are found with importlib.resources.
"""
import hashlib
from importlib import resources
from pathlib import Path
from typing import Callable

import jax
import jax.numpy as jnp
import yaml

from cosil_jax.core.config import read_config
from cosil_jax.nets.exploration import policy_mode
from cosil_jax.nets.networks import make_networks
from cosil_jax.storage import checkpoint


def packaged_expert_dir(name: str) -> Path:
    return Path(str(resources.files("cosil_jax") / "experts" / name))


def _expert_dir(directory: Path) -> Path:
    directory = Path(directory)
    if not (directory / "config.yaml").is_file():
        raise FileNotFoundError(f"{directory} is not an expert directory (no config.yaml); "
                                "train one with `cosil train-expert CONFIG --out DIR`")
    return directory


def expert_digest(directory: Path) -> str:
    """sha256 over the expert's config and checkpoint files (relative names and bytes).

    A run records it, so that a run resumed after the expert was replaced is refused
    instead of finishing with two experts."""
    directory = _expert_dir(directory)
    files = [directory / "config.yaml", *sorted(p for p in (directory / "checkpoints").rglob("*") if p.is_file())]
    digest = hashlib.sha256()
    for path in files:
        digest.update(path.relative_to(directory).as_posix().encode() + b"\0")
        digest.update(path.read_bytes())
    return digest.hexdigest()


def save_expert(directory: Path, cfg, actor_params, step: int) -> Path:
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    (directory / "config.yaml").write_text(yaml.safe_dump(cfg.to_dict(), sort_keys=False))
    writer = checkpoint.CheckpointWriter(directory / "checkpoints", keep=1)  # an expert is one policy
    writer.save(step, actor_params)
    writer.close()
    return directory


def load_expert(directory: Path, state_size: int, action_size: int, discrete: bool = False) -> Callable:
    """mu(s): the deterministic action of the saved Markovian actor, for one state [S]."""
    directory = _expert_dir(directory)
    # Only the network section is used, so the saved config is read, not validated
    # against the registries (which sit above this module and would import it).
    cfg = read_config(directory / "config.yaml")
    if cfg.network.rnn != "none":
        raise ValueError(f"{directory}: a state expert must be Markovian (network.rnn: none), got {cfg.network.rnn!r}")
    networks = make_networks(cfg.network, state_size, action_size, discrete)
    template = networks.init(jax.random.PRNGKey(0))["actor"]
    params = jax.tree.map(jnp.asarray, checkpoint.restore(directory / "checkpoints", template))

    def expert(s):
        out, _ = networks.actor(params, jnp.zeros((1, 1, action_size)), s[None, None], networks.initial_carry((1,)))
        return policy_mode(networks, jax.tree.map(lambda x: x[0, 0], out))

    return expert
