"""Algorithms as data: a name selects the bonus term of the shared actor-critic losses.

SAC and COSIL differ only in the per-step penalty c_t that alpha weighs (SPEC 2):
  SAC:   c = log pi(a~|h)   (discrete: pi^T log pi)      alpha steers c toward -target_entropy
  COSIL: c = D(mu(s), pi(h)) (discrete: -mu^T log pi)    alpha steers c toward Dbar
The actor minimises alpha c - min Q, the critic target is min Qbar(h', a') - alpha c'
(discrete: expectations under pi instead of a sampled a), and L_alpha = alpha (cbar - c):
alpha grows while c is above its target.
"""
import math
from typing import Callable, NamedTuple

import jax.numpy as jnp

from cosil_jax.config import AlgoConfig
from cosil_jax.distributions import tanh_gaussian_mode


def divergence(expert_action, mean):
    """Continuous D(mu(s), pi(h)): mean over action dims of (mu(s) - tanh(mean(h)))^2."""
    return jnp.mean((expert_action - tanh_gaussian_mode(mean)) ** 2, axis=-1)


def cross_entropy(expert_one_hot, log_probs):
    """Discrete D(mu(s), pi(h)) = -mu(s)^T log pi(h) for a one-hot expert action."""
    return -jnp.sum(expert_one_hot * log_probs, axis=-1)


class Bonus(NamedTuple):
    # c_t from (policy mean, log pi of the sampled action, expert action).
    continuous: Callable
    # c_t from (pi(h) probabilities, log pi(h), one-hot expert action).
    discrete: Callable
    # cbar, the value alpha steers c toward, from (algo config, action size, discrete).
    target: Callable[[AlgoConfig, int, bool], float]


def _entropy_target(cfg: AlgoConfig, action_size: int, discrete: bool) -> float:
    if cfg.target_entropy is not None:
        target_entropy = cfg.target_entropy
    elif discrete:
        target_entropy = cfg.target_entropy_ratio * math.log(action_size)  # SAC-discrete: beta log|A|
    else:
        target_entropy = -float(action_size)
    return -target_entropy


ALGORITHMS = {
    "sac": Bonus(
        continuous=lambda mean, log_prob, expert: log_prob,
        discrete=lambda probs, log_probs, expert: jnp.sum(probs * log_probs, axis=-1),
        target=_entropy_target,
    ),
    "cosil": Bonus(
        continuous=lambda mean, log_prob, expert: divergence(expert, mean),
        discrete=lambda probs, log_probs, expert: cross_entropy(expert, log_probs),
        target=lambda cfg, action_size, discrete: cfg.Dbar,
    ),
}
