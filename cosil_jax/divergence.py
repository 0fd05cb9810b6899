"""D(mu(s), pi(h)): how far the history policy is from the state expert (SPEC 2).

Every imitation term of every algorithm (COSIL's bonus, BC's COIL objective, the BC
parts of BC2SAC, BC+SAC and ADVISOR) uses this one divergence.
"""
import jax
import jax.numpy as jnp

from cosil_jax.distributions import tanh_gaussian_mode


def divergence(expert_action, mean):
    """Continuous D(mu(s), pi(h)): mean over action dims of (mu(s) - tanh(mean(h)))^2."""
    return jnp.mean((expert_action - tanh_gaussian_mode(mean)) ** 2, axis=-1)


def cross_entropy(expert_one_hot, log_probs):
    """Discrete D(mu(s), pi(h)) = -mu(s)^T log pi(h) for a one-hot expert action."""
    return -jnp.sum(expert_one_hot * log_probs, axis=-1)


def policy_divergence(discrete: bool, expert_action, out):
    """D per step from a policy head's output: logits when discrete, else (mean, log_std)."""
    if discrete:
        return cross_entropy(expert_action, jax.nn.log_softmax(out))
    return divergence(expert_action, out[0])
