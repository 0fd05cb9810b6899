"""The hand-written GRU backward pass against autodiff of a plain GRU."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax import lax

from cosil_jax.nets.gru import fast_sigmoid, fast_tanh, gru_scan


def test_fast_tanh_accuracy():
    x = np.linspace(-20, 20, 400_001).astype(np.float32)
    np.testing.assert_allclose(np.asarray(jax.jit(fast_tanh)(x)), np.tanh(x.astype(np.float64)), atol=5e-7)
    np.testing.assert_allclose(np.asarray(jax.jit(fast_sigmoid)(x)), 1 / (1 + np.exp(-x.astype(np.float64))),
                               atol=5e-7)


def reference_gru(w_h, b_h, x_proj, h0):
    """PyTorch's GRU equations, differentiated by JAX."""
    def step(h, xp):
        h_r, h_z, h_n = jnp.split(h @ w_h + b_h, 3, -1)
        x_r, x_z, x_n = jnp.split(xp, 3, -1)
        r, z = jax.nn.sigmoid(x_r + h_r), jax.nn.sigmoid(x_z + h_z)
        n = jnp.tanh(x_n + r * h_n)
        h = (1 - z) * n + z * h
        return h, h

    return lax.scan(step, h0, x_proj)[1]


@pytest.mark.parametrize("steps,batch,hidden", [(1, 3, 4), (17, 5, 8)])
def test_forward_and_gradients_match_autodiff(steps, batch, hidden):
    ks = jax.random.split(jax.random.PRNGKey(steps), 5)
    w = jax.random.normal(ks[0], (hidden, 3 * hidden)) * 0.5
    b = jax.random.normal(ks[1], (3 * hidden,)) * 0.5
    xp = jax.random.normal(ks[2], (steps, batch, 3 * hidden)) * 2
    h0 = jax.random.normal(ks[3], (batch, hidden)) * 0.5
    cotangent = jax.random.normal(ks[4], (steps, batch, hidden))
    np.testing.assert_allclose(gru_scan(w, b, xp, h0), reference_gru(w, b, xp, h0), atol=2e-6)
    grads = jax.grad(lambda *a: jnp.sum(gru_scan(*a) * cotangent), argnums=(0, 1, 2, 3))(w, b, xp, h0)
    expected = jax.grad(lambda *a: jnp.sum(reference_gru(*a) * cotangent), argnums=(0, 1, 2, 3))(w, b, xp, h0)
    for got, want in zip(grads, expected):
        np.testing.assert_allclose(got, want, rtol=1e-4, atol=1e-5)


def test_vmap_of_gradient():
    # Seed sweeps vmap the custom VJP: each slice must equal its own unbatched gradient.
    ks = jax.random.split(jax.random.PRNGKey(0), 3)
    w = jax.random.normal(ks[0], (2, 4, 12)) * 0.5
    xp = jax.random.normal(ks[1], (2, 6, 3, 12))
    b, h0 = jnp.zeros((2, 12)), jnp.zeros((2, 3, 4))
    grad = jax.grad(lambda w, b, xp, h0: gru_scan(w, b, xp, h0).sum())
    batched = jax.vmap(grad)(w, b, xp, h0)
    for i in range(2):
        np.testing.assert_allclose(batched[i], grad(w[i], b[i], xp[i], h0[i]), rtol=1e-5, atol=1e-6)
