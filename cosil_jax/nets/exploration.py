"""Who acts while the buffer fills: the behaviour policy of each algorithm.

A behaviour is explore(networks, cfg, key, out, expert_action, progress) -> env action
(an int32 index when discrete), from the policy head's output `out` for one step of
every env, the expert's action mu(s) for the same step, and the fraction of the run's
env steps taken so far.
"""
import jax
import jax.numpy as jnp

from cosil_jax.core.config import AlgoConfig
from cosil_jax.nets.distributions import (
    categorical_mode,
    categorical_sample,
    tanh_gaussian_mode,
    tanh_gaussian_sample,
)


def policy_mode(networks, out):
    """The deterministic action: evaluation, and the acting policy of BC."""
    return categorical_mode(out) if networks.discrete else tanh_gaussian_mode(out[0])


def policy_sample(networks, key, out):
    if networks.discrete:
        return categorical_sample(key, out)
    return tanh_gaussian_sample(key, *out)[0]


def sample(networks, cfg: AlgoConfig, key, out, expert_action, progress):
    """SAC and its relatives act with a sample of their stochastic policy."""
    return policy_sample(networks, key, out)


def mode(networks, cfg: AlgoConfig, key, out, expert_action, progress):
    """BC acts as it is evaluated. Its loss trains only the continuous policy's mean, so
    a sample would add the untrained initial std as noise."""
    return policy_mode(networks, out)


def dagger_beta(cfg: AlgoConfig, progress):
    """DAgger's mixing weight: 1 at the start, linearly down to 0 at
    dagger_decay_fraction of the env steps, then 0 (the learner alone)."""
    return jnp.clip(1.0 - progress / cfg.dagger_decay_fraction, 0.0, 1.0)


def dagger(networks, cfg: AlgoConfig, key, out, expert_action, progress):
    """Each env's step is the expert's with probability beta, else the learner's mode."""
    use_expert = jax.random.uniform(key, expert_action.shape[:1]) < dagger_beta(cfg, progress)
    learner = policy_mode(networks, out)
    return jnp.where(use_expert.reshape(use_expert.shape + (1,) * (learner.ndim - 1)), expert_action, learner)


def gaussian_noise(networks, cfg: AlgoConfig, key, out, expert_action, progress):
    """TD3: the deterministic action plus N(0, exploration_noise), kept in [-1, 1]."""
    action = tanh_gaussian_mode(out[0])
    return jnp.clip(action + cfg.exploration_noise * jax.random.normal(key, action.shape), -1.0, 1.0)
