"""Algorithms as data: a name selects the bonus term of the shared actor-critic losses.

SAC and COSIL differ only in the per-step penalty c_t that alpha weighs (SPEC 2):
  SAC:   c = log pi(a~|h)              alpha steers c toward -target_entropy
  COSIL: c = D(mu(s), pi(h))           alpha steers c toward Dbar
The actor minimises alpha c - min Q, the critic target is min Qbar(h', a') - alpha c',
and L_alpha = alpha (cbar - c): alpha grows while c is above its target.
"""
from typing import Callable, NamedTuple

import jax.numpy as jnp

from cosil_jax.config import AlgoConfig
from cosil_jax.distributions import tanh_gaussian_mode


def divergence(expert_action, mean):
    """Continuous D(mu(s), pi(h)): mean over action dims of (mu(s) - tanh(mean(h)))^2."""
    return jnp.mean((expert_action - tanh_gaussian_mode(mean)) ** 2, axis=-1)


class Bonus(NamedTuple):
    # c_t from (policy mean, log pi of the sampled action, expert action).
    penalty: Callable
    # cbar, the value alpha steers c toward, from (algo config, action size).
    target: Callable[[AlgoConfig, int], float]


def _entropy_target(cfg: AlgoConfig, action_size: int) -> float:
    target_entropy = -float(action_size) if cfg.target_entropy is None else cfg.target_entropy
    return -target_entropy


ALGORITHMS = {
    "sac": Bonus(penalty=lambda mean, log_prob, expert: log_prob, target=_entropy_target),
    "cosil": Bonus(penalty=lambda mean, log_prob, expert: divergence(expert, mean), target=lambda cfg, _: cfg.Dbar),
}
