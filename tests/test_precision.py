"""bfloat16-operand matmuls: forward and both gradient products use rounded operands."""
import jax
import jax.numpy as jnp
import numpy as np

from cosil_jax.nets.gru import gru_scan
from cosil_jax.nets.precision import matmul


def rounded(x):
    """x rounded to bfloat16, as float64 for an exact reference product."""
    return np.asarray(jnp.asarray(x).astype(jnp.bfloat16).astype(jnp.float32), np.float64)


def test_bf16_matmul_and_its_gradients_use_rounded_operands():
    kx, kw, kg = jax.random.split(jax.random.PRNGKey(0), 3)
    x, w = jax.random.normal(kx, (37, 19)), jax.random.normal(kw, (19, 11))
    g = jax.random.normal(kg, (37, 11))
    out, vjp = jax.vjp(lambda x, w: matmul(x, w, jnp.bfloat16), x, w)
    dx, dw = vjp(g)
    assert out.dtype == dx.dtype == dw.dtype == jnp.float32
    # float32 accumulation of bfloat16 operands: equal to the exact product of the rounded
    # operands up to float32 rounding, and visibly different from the float32 product.
    np.testing.assert_allclose(out, rounded(x) @ rounded(w), rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(dx, rounded(g) @ rounded(w).T, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(dw, rounded(x).T @ rounded(g), rtol=1e-5, atol=1e-5)
    assert np.abs(np.asarray(out) - np.asarray(x @ w)).max() > 1e-3
    np.testing.assert_array_equal(matmul(x, w), x @ w)


def test_bf16_gru_gradients_stay_close_to_float32():
    ks = jax.random.split(jax.random.PRNGKey(1), 4)
    w = jax.random.normal(ks[0], (16, 48)) * 0.3
    xp = jax.random.normal(ks[1], (40, 8, 48))
    h0, b = jnp.zeros((8, 16)), jnp.zeros(48)
    cot = jax.random.normal(ks[2], (40, 8, 16))

    def grads(dtype):
        return jax.grad(lambda w, xp: jnp.sum(gru_scan(w, b, xp, h0, dtype) * cot), argnums=(0, 1))(w, xp)

    for low, high in zip(grads(jnp.bfloat16), grads(jnp.float32)):
        rel = np.linalg.norm(np.asarray(low - high)) / np.linalg.norm(np.asarray(high))
        assert 1e-5 < rel < 2e-2  # rounded (so not the float32 path), yet close
