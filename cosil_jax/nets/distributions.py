"""Policy distributions as plain functions: the tanh-squashed Gaussian of SAC, of
(mean, log_std), and the categorical policy of discrete actions, of logits.
"""
import jax
import jax.numpy as jnp


def tanh_gaussian_sample(key: jax.Array, mean: jax.Array, log_std: jax.Array):
    """A reparameterised sample a = tanh(u), u ~ N(mean, std), and log pi(a) summed over dims."""
    u = mean + jnp.exp(log_std) * jax.random.normal(key, mean.shape)
    normal_log_prob = -0.5 * ((u - mean) / jnp.exp(log_std)) ** 2 - log_std - 0.5 * jnp.log(2 * jnp.pi)
    # log(1 - tanh(u)^2) written so that it stays finite for large |u|.
    log_det = 2.0 * (jnp.log(2.0) - u - jax.nn.softplus(-2.0 * u))
    return jnp.tanh(u), jnp.sum(normal_log_prob - log_det, axis=-1)


def tanh_gaussian_mode(mean: jax.Array) -> jax.Array:
    """The deterministic action used for evaluation."""
    return jnp.tanh(mean)


def categorical_sample(key: jax.Array, logits: jax.Array) -> jax.Array:
    """An int32 action index drawn from softmax(logits)."""
    return jax.random.categorical(key, logits).astype(jnp.int32)


def categorical_mode(logits: jax.Array) -> jax.Array:
    return jnp.argmax(logits, axis=-1).astype(jnp.int32)
