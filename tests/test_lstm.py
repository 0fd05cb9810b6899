"""The hand-written LSTM backward pass against autodiff of a plain LSTM."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax import lax

from cosil_jax.nets.lstm import lstm_scan


def reference_lstm(w_h, x_proj, h0, c0, resets):
    """PyTorch's LSTM equations (gates i, f, g, o), the state zeroed where an episode
    begins, differentiated by JAX."""
    def step(hc, inputs):
        xp, reset = inputs
        h, c = jnp.where(reset[:, None], 0.0, hc[0]), jnp.where(reset[:, None], 0.0, hc[1])
        i, f, g, o = jnp.split(xp + h @ w_h, 4, -1)
        c = jax.nn.sigmoid(f) * c + jax.nn.sigmoid(i) * jnp.tanh(g)
        h = jax.nn.sigmoid(o) * jnp.tanh(c)
        return (h, c), (h, c)

    return lax.scan(step, (h0, c0), (x_proj, resets))[1]


def _problem(steps, batch, hidden, key):
    ks = jax.random.split(jax.random.PRNGKey(key), 7)
    w = jax.random.normal(ks[0], (hidden, 4 * hidden)) * 0.5
    xp = jax.random.normal(ks[1], (steps, batch, 4 * hidden)) * 2
    h0 = jax.random.normal(ks[2], (batch, hidden)) * 0.5
    c0 = jax.random.normal(ks[3], (batch, hidden))
    resets = jax.random.bernoulli(ks[4], 0.2, (steps, batch))
    d_hs = jax.random.normal(ks[5], (steps, batch, hidden))
    d_cs = jax.random.normal(ks[6], (steps, batch, hidden))
    return w, xp, h0, c0, resets, d_hs, d_cs


@pytest.mark.parametrize("steps,batch,hidden", [(1, 3, 4), (17, 5, 8)])
def test_forward_and_gradients_match_autodiff(steps, batch, hidden):
    w, xp, h0, c0, resets, d_hs, d_cs = _problem(steps, batch, hidden, steps)
    for got, want in zip(lstm_scan(w, xp, h0, c0, resets=resets), reference_lstm(w, xp, h0, c0, resets)):
        np.testing.assert_allclose(got, want, atol=2e-6)

    # Both outputs carry a cotangent: the cell states' reaches the loss through the carry.
    def loss(fn):
        return lambda *a: sum(jnp.sum(s * d) for s, d in zip(fn(*a), (d_hs, d_cs)))

    ours = jax.grad(loss(lambda w, xp, h0, c0: lstm_scan(w, xp, h0, c0, resets=resets)), argnums=(0, 1, 2, 3))
    plain = jax.grad(loss(lambda w, xp, h0, c0: reference_lstm(w, xp, h0, c0, resets)), argnums=(0, 1, 2, 3))
    for got, want in zip(ours(w, xp, h0, c0), plain(w, xp, h0, c0)):
        np.testing.assert_allclose(got, want, rtol=1e-4, atol=1e-5)


def test_no_gradient_crosses_a_reset():
    # A loss on the steps after a reset must not reach the initial state or earlier inputs.
    w, xp, h0, c0, _, _, _ = _problem(6, 2, 4, 0)
    resets = jnp.zeros((6, 2), bool).at[3].set(True)
    grad = jax.grad(lambda xp, h0, c0: lstm_scan(w, xp, h0, c0, resets=resets)[0][3:].sum(), argnums=(0, 1, 2))
    d_xp, d_h0, d_c0 = grad(xp, h0, c0)
    assert np.all(np.asarray(d_h0) == 0) and np.all(np.asarray(d_c0) == 0)
    assert np.all(np.asarray(d_xp[:3]) == 0) and np.any(np.asarray(d_xp[3:]) != 0)


def test_vmap_of_gradient():
    # Seed sweeps vmap the custom VJP: each slice must equal its own unbatched gradient.
    ks = jax.random.split(jax.random.PRNGKey(0), 2)
    w = jax.random.normal(ks[0], (2, 4, 16)) * 0.5
    xp = jax.random.normal(ks[1], (2, 6, 3, 16))
    h0 = c0 = jnp.zeros((2, 3, 4))
    grad = jax.grad(lambda w, xp, h0, c0: lstm_scan(w, xp, h0, c0)[0].sum(), argnums=(0, 1))
    batched = jax.vmap(grad)(w, xp, h0, c0)
    for i in range(2):
        for got, want in zip(batched, grad(w[i], xp[i], h0[i], c0[i])):
            np.testing.assert_allclose(got[i], want, rtol=1e-5, atol=1e-6)
