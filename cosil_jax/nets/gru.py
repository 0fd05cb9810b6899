"""The GRU recurrence over a whole sequence, with a hand-written backward pass: the forward
saves the gates, the backward loop does one [B, 3H] x [3H, H] matmul per step and no
transcendental functions, and the weight gradient is one matmul after the loop. Equal to
autodiff of the plain scan to float rounding (tested); why: docs/design.md#why-the-code-is-as-it-is.

Gate layout (PyTorch's): r = sig(x_r + h W_r + b_r), z = sig(x_z + h W_z + b_z),
n = tanh(x_n + r * (h W_n + b_n)), h' = (1 - z) n + z h. The input projection
x = W_x o + b_x is computed outside, for all steps in one matmul.
"""
import functools

import jax
import jax.numpy as jnp
from jax import lax

from cosil_jax.nets.precision import matmul

# tanh(x) = x P(x^2) / Q(x^2) on |x| <= 7.9 (saturated beyond): a rational minimax
# approximation accurate to 3e-7 in float32. XLA's CPU tanh/logistic inside a fused
# loop body are several times slower than this arithmetic-only form.
_TANH_CLAMP = 7.90531110763549805
_TANH_P = (-2.76076847742355e-16, 2.00018790482477e-13, -8.60467152213735e-11, 5.12229709037114e-08,
           1.48572235717979e-05, 6.37261928875436e-04, 4.89352455891786e-03)
_TANH_Q = (1.19825839466702e-06, 1.18534705686654e-04, 2.26843463243900e-03, 4.89352518554385e-03)


def fast_tanh(x: jax.Array) -> jax.Array:
    x = jnp.clip(x, -_TANH_CLAMP, _TANH_CLAMP)
    x2 = x * x
    p = jnp.full_like(x, _TANH_P[0])
    for c in _TANH_P[1:]:
        p = p * x2 + c
    q = jnp.full_like(x, _TANH_Q[0])
    for c in _TANH_Q[1:]:
        q = q * x2 + c
    return x * p / q


def fast_sigmoid(x: jax.Array) -> jax.Array:
    return 0.5 * fast_tanh(0.5 * x) + 0.5


def _gates(w_h, b_h, h, x_r, x_z, x_n, dtype):
    h_r, h_z, h_n = jnp.split(matmul(h, w_h, dtype) + b_h, 3, axis=-1)
    r = fast_sigmoid(x_r + h_r)
    z = fast_sigmoid(x_z + h_z)
    n = fast_tanh(x_n + r * h_n)
    return r, z, n, h_n


def keep_mask(x_proj: jax.Array, resets=None) -> jax.Array:
    """[T, B, 1]: 0 where a step begins a new episode (resets [T, B], bool), else 1; the
    recurrent state entering each step is multiplied by it."""
    if resets is None:
        return jnp.ones(x_proj.shape[:-1] + (1,), x_proj.dtype)
    return (~resets)[..., None].astype(x_proj.dtype)


def gru_scan(w_h, b_h, x_proj, h0, dtype=jnp.float32, resets=None):
    """Hidden states [T, B, H] for projected inputs x_proj [T, B, 3H] from h0 [B, H].

    `dtype` is the operand precision of the hidden matmuls (cosil_jax/nets/precision.py).
    resets [T, B] (bool), where given, marks the steps that begin a new episode: the
    state entering them is zeroed, so no history (and no gradient) crosses the boundary.
    On-policy rollouts need it (cosil_jax/training/on_policy.py); replayed whole episodes do not."""
    return _gru_scan(w_h, b_h, x_proj, h0, keep_mask(x_proj, resets), dtype)


@functools.partial(jax.custom_vjp, nondiff_argnums=(5,))
def _gru_scan(w_h, b_h, x_proj, h0, keep, dtype):
    def step(h, inputs):
        keep_t, *x_gates = inputs
        h = keep_t * h
        r, z, n, _ = _gates(w_h, b_h, h, *x_gates, dtype)
        h = (1.0 - z) * n + z * h
        return h, h

    # Each gate's inputs as its own [T, B, H] array: a loop body that reads several slices
    # of one per-step array is not vectorised by XLA's CPU backend (3x slower).
    return lax.scan(step, h0, (keep, *jnp.split(x_proj, 3, axis=-1)))[1]


def _gru_fwd(w_h, b_h, x_proj, h0, keep, dtype):
    hs = _gru_scan(w_h, b_h, x_proj, h0, keep, dtype)
    return hs, (w_h, b_h, x_proj, h0, keep, hs)


def _gru_bwd(dtype, residuals, d_hs):
    w_h, b_h, x_proj, h0, keep, hs = residuals
    steps, batch, hidden = hs.shape
    # The state each step read: the previous one, zeroed where an episode begins.
    h_prev = keep * jnp.concatenate([h0[None], hs[:-1]], axis=0)
    # Recompute every step's gates at once from the saved states: large vectorised ops,
    # cheaper than saving them from inside the forward loop.
    h_proj = (matmul(h_prev.reshape(-1, hidden), w_h, dtype) + b_h).reshape(steps, batch, 3 * hidden)
    x_r, x_z, x_n = jnp.split(x_proj, 3, axis=-1)
    h_r, h_z, h_n = jnp.split(h_proj, 3, axis=-1)
    r = fast_sigmoid(x_r + h_r)
    z = fast_sigmoid(x_z + h_z)
    n = fast_tanh(x_n + r * h_n)
    # With dh the gradient at h_t, every pre-activation gradient is dh times a coefficient:
    # n: (1 - z)(1 - n^2); z: (h_prev - n) z (1 - z); r: that of n times h_n r (1 - r).
    c_n = (1.0 - z) * (1.0 - n * n)
    c_z = (h_prev - n) * z * (1.0 - z)
    c_r = c_n * h_n * r * (1.0 - r)
    c_hn = c_n * r  # the coefficient of the hidden projection's n part
    w_r, w_z, w_n = (w.T for w in jnp.split(w_h, 3, axis=-1))

    def step(dh_next, inputs):
        d_out, keep_t, z_t, c_r_t, c_z_t, c_hn_t = inputs
        dh = dh_next + d_out
        dh_prev = (dh * z_t + matmul(dh * c_r_t, w_r, dtype) + matmul(dh * c_z_t, w_z, dtype)
                   + matmul(dh * c_hn_t, w_n, dtype))
        return keep_t * dh_prev, dh

    dh0, dh = lax.scan(step, jnp.zeros_like(h0), (d_hs, keep, z, c_r, c_z, c_hn), reverse=True)
    dh3 = jnp.concatenate([dh, dh, dh], axis=-1)
    g_h = dh3 * jnp.concatenate([c_r, c_z, c_hn], axis=-1)
    g_x = dh3 * jnp.concatenate([c_r, c_z, c_n], axis=-1)
    d_w_h = matmul(h_prev.reshape(-1, hidden).T, g_h.reshape(-1, 3 * hidden), dtype)
    d_b_h = g_h.reshape(-1, 3 * hidden).sum(0)
    return d_w_h, d_b_h, g_x, dh0, jnp.zeros_like(keep)


_gru_scan.defvjp(_gru_fwd, _gru_bwd)
