"""D(mu(s), pi(h)): how far the history policy is from the state expert (docs/method.md#cosil).

Every imitation term of every algorithm (COSIL's bonus, BC's COIL objective, the BC
parts of BC2SAC, BC+SAC and ADVISOR) uses this one divergence.

Continuous actions have two forms (`algo.divergence`):
  pre_tanh  (mu(s) - m(h))^2, m the Gaussian's mean before the tanh squash. This is the
            reference's form and the default. A full-power expert (+-1) is matched at
            m = +-1, an action of tanh(1) = 0.76, and D is unbounded above.
  squashed  (mu(s) - tanh(m(h)))^2, the distance in action space, bounded by 4.
The log-std never enters D. Discrete actions have one form, the cross entropy.
"""
import jax
import jax.numpy as jnp

from cosil_jax.nets.distributions import tanh_gaussian_mode

CONTINUOUS_FORMS = ("pre_tanh", "squashed")


def divergence(expert_action, mean, form: str):
    """Continuous D(mu(s), pi(h)): the mean over action dims of the squared error between
    mu(s) and the policy mean, before (pre_tanh) or after (squashed) the tanh."""
    if form not in CONTINUOUS_FORMS:
        raise ValueError(f"unknown divergence form {form!r}; valid: {', '.join(CONTINUOUS_FORMS)}")
    action = mean if form == "pre_tanh" else tanh_gaussian_mode(mean)
    return jnp.mean((expert_action - action) ** 2, axis=-1)


def cross_entropy(expert_one_hot, log_probs):
    """Discrete D(mu(s), pi(h)) = -mu(s)^T log pi(h) for a one-hot expert action."""
    return -jnp.sum(expert_one_hot * log_probs, axis=-1)


def policy_divergence(discrete: bool, form: str, expert_action, out):
    """D per step from a policy head's output: logits when discrete, else (mean, log_std)."""
    if discrete:
        return cross_entropy(expert_action, jax.nn.log_softmax(out))
    return divergence(expert_action, out[0], form)
