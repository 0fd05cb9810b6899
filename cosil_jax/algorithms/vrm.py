"""VRM's model loss: the masked negative ELBO of a variational recurrent model
(cosil_jax/nets/variational_model.py), and the Gaussian terms it is made of.

Per row (t, b), the mean over latent dimensions of KL(q(z_t) || p(z_t)) plus the mean over
the dimensions of x of -log N(x_t; decoder mean, decoder std), averaged over the rows of
the mask. Rows outside the mask (padding, burn-in, other windows) change neither the loss
nor its gradient. The controller's loss is SAC's (cosil_jax/algorithms/actor_critic.py) on
the models' stopped states.
"""
import math

import jax
import jax.numpy as jnp

from cosil_jax.algorithms.actor_critic import masked_mean
from cosil_jax.nets.variational_model import Filtered, Gaussian, VariationalModel, filter_sequence, initial_carry


def gaussian_kl(q: Gaussian, p: Gaussian) -> jax.Array:
    """KL(q || p) of diagonal Gaussians, per dimension."""
    return jnp.log(p.std / q.std) + (q.std ** 2 + (q.mean - p.mean) ** 2) / (2.0 * p.std ** 2) - 0.5


def gaussian_log_prob(x: jax.Array, g: Gaussian) -> jax.Array:
    """log N(x; mean, std), per dimension."""
    return -0.5 * ((x - g.mean) / g.std) ** 2 - jnp.log(g.std) - 0.5 * math.log(2.0 * math.pi)


def elbo_terms(model: VariationalModel, params, filtered: Filtered, xs, mask):
    """(negative ELBO, metrics) of a filtered sequence over the rows of mask [T, B]."""
    decoded = model.apply(params, filtered.d_prev, filtered.z, method=VariationalModel.decode)
    kl = jnp.mean(gaussian_kl(filtered.posterior, filtered.prior), axis=-1)
    nll = -jnp.mean(gaussian_log_prob(xs.astype(jnp.float32), decoded), axis=-1)
    return masked_mean(kl + nll, mask), {"kl": masked_mean(kl, mask), "nll": masked_mean(nll, mask)}


def negative_elbo(model: VariationalModel, params, prev_actions, xs, mask, noise, resets=None,
                  stop_gradient_at=None):
    """(loss, metrics) of [T, B, ...] rows filtered from a zero state: mask [T, B] selects the
    rows that count; resets and stop_gradient_at as in filter_sequence (a burn-in)."""
    carry = initial_carry(model.config, (xs.shape[1],))
    filtered, _ = filter_sequence(model, params, prev_actions, xs, carry, noise, resets, stop_gradient_at)
    return elbo_terms(model, params, filtered, xs, mask)
