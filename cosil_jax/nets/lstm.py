"""The LSTM recurrence over a whole sequence, with a hand-written backward pass: the forward
saves only the hidden and cell states, the backward recomputes every step's gates at once,
its loop does one [B, 4H] x [4H, H] product and elementwise arithmetic only, and the
weight gradient is one matmul after the loop. Equal to autodiff of the plain scan to float
rounding (tested); why: docs/design.md#why-the-code-is-as-it-is.

Gate layout (PyTorch's): i, f, g, o = split(x + h W), c' = sig(f) c + sig(i) tanh(g),
h' = sig(o) tanh(c'). The input projection x = W_x o + b_x is computed outside, for all
steps in one matmul; the hidden projection has no bias of its own (the input's serves).
"""
import functools

import jax
import jax.numpy as jnp
from jax import lax

from cosil_jax.nets.gru import fast_sigmoid, fast_tanh, keep_mask
from cosil_jax.nets.precision import matmul


def _activations(x_i, x_f, x_g, x_o, h_i, h_f, h_g, h_o):
    return (fast_sigmoid(x_i + h_i), fast_sigmoid(x_f + h_f), fast_tanh(x_g + h_g), fast_sigmoid(x_o + h_o))


def lstm_scan(w_h, x_proj, h0, c0, dtype=jnp.float32, resets=None):
    """Hidden and cell states, each [T, B, H], for projected inputs x_proj [T, B, 4H] from
    (h0, c0) [B, H].

    `dtype` is the operand precision of the hidden matmuls (cosil_jax/nets/precision.py).
    resets [T, B] (bool), where given, marks the steps that begin a new episode: the
    state (h, c) entering them is zeroed, so no history and no gradient crosses it."""
    return _lstm_scan(w_h, x_proj, h0, c0, keep_mask(x_proj, resets), dtype)


@functools.partial(jax.custom_vjp, nondiff_argnums=(5,))
def _lstm_scan(w_h, x_proj, h0, c0, keep, dtype):
    def step(hc, inputs):
        keep_t, *x_gates = inputs
        h, c = keep_t * hc[0], keep_t * hc[1]
        i, f, g, o = _activations(*x_gates, *jnp.split(matmul(h, w_h, dtype), 4, axis=-1))
        c = f * c + i * g
        h = o * fast_tanh(c)
        return (h, c), (h, c)

    # Each gate's inputs as its own [T, B, H] array: a loop body that reads several slices
    # of one per-step array is not vectorised by XLA's CPU backend (see gru.py).
    return lax.scan(step, (h0, c0), (keep, *jnp.split(x_proj, 4, axis=-1)))[1]


def _lstm_fwd(w_h, x_proj, h0, c0, keep, dtype):
    hs, cs = _lstm_scan(w_h, x_proj, h0, c0, keep, dtype)
    return (hs, cs), (w_h, x_proj, h0, c0, keep, hs, cs)


def _lstm_bwd(dtype, residuals, cotangents):
    w_h, x_proj, h0, c0, keep, hs, cs = residuals
    d_hs, d_cs = cotangents
    steps, batch, hidden = hs.shape
    # The states each step read: the previous ones, zeroed where an episode begins.
    h_prev = keep * jnp.concatenate([h0[None], hs[:-1]], axis=0)
    c_prev = keep * jnp.concatenate([c0[None], cs[:-1]], axis=0)
    h_proj = matmul(h_prev.reshape(-1, hidden), w_h, dtype).reshape(steps, batch, 4 * hidden)
    i, f, g, o = _activations(*jnp.split(x_proj, 4, axis=-1), *jnp.split(h_proj, 4, axis=-1))
    tanh_c = fast_tanh(cs)
    # With dh, dc the gradients at (h_t, c_t), dc_t gains dh o (1 - tanh(c)^2); the
    # pre-activations then take: o: dh tanh(c) o (1 - o); i: dc g i (1 - i);
    # g: dc i (1 - g^2); f: dc c_prev f (1 - f); and c_prev gets dc f.
    h_to_c = o * (1.0 - tanh_c * tanh_c)
    c_o = tanh_c * o * (1.0 - o)
    c_i = g * i * (1.0 - i)
    c_g = i * (1.0 - g * g)
    c_f = c_prev * f * (1.0 - f)
    w_t = w_h.T

    def step(carry, inputs):
        dh_next, dc_next = carry
        d_h, d_c, keep_t, f_t, h_to_c_t, c_i_t, c_f_t, c_g_t, c_o_t = inputs
        dh = dh_next + d_h
        dc = dc_next + d_c + dh * h_to_c_t
        da = jnp.concatenate([dc * c_i_t, dc * c_f_t, dc * c_g_t, dh * c_o_t], axis=-1)
        dh_prev = matmul(da, w_t, dtype)
        return (keep_t * dh_prev, keep_t * dc * f_t), da

    (dh0, dc0), g_x = lax.scan(step, (jnp.zeros_like(h0), jnp.zeros_like(c0)),
                               (d_hs, d_cs, keep, f, h_to_c, c_i, c_f, c_g, c_o), reverse=True)
    d_w_h = matmul(h_prev.reshape(-1, hidden).T, g_x.reshape(-1, 4 * hidden), dtype)
    return d_w_h, g_x, dh0, dc0, jnp.zeros_like(keep)


_lstm_scan.defvjp(_lstm_fwd, _lstm_bwd)
