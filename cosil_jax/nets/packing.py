"""Per-step layers on the valid rows of a batch only.

A batch of B episodes cut to T rows holds B x T (episode, step) rows, but an episode of
n transitions uses rows 0..n only; the rest is padding that every loss masks. The
recurrence must run over all T rows (length buckets, cosil_jax/storage/bucketing.py, cut T),
but the per-step layers (observation and action encoders, the RNN's input projection,
the policy and Q heads), which treat each row alone, need only the valid rows. `rows`
lists them, packed to a static count P (a bucket of the batch's total length chosen by
the learner), and `per_step` runs a layer on those P rows and scatters the results back
among zeros: the valid rows' outputs equal the unpacked layer's, the padding rows read 0,
which the losses mask (and 0 keeps every masked term finite).
"""
from typing import Callable, Optional

import jax
import jax.numpy as jnp


def valid_rows(length: jax.Array, steps: int, size: int) -> jax.Array:
    """[size] int32 flat indices t * B + b of the rows t <= length[b] of a time-major
    [steps, B] batch, in order, padded with steps * B (an index past the end, which
    per_step reads clipped and drops on writing). size must be at least the number of
    valid rows, or the last ones are lost: the learner's buckets guarantee it."""
    valid = jnp.arange(steps)[:, None] <= length[None, :]
    return jnp.nonzero(valid.reshape(-1), size=size, fill_value=valid.size)[0].astype(jnp.int32)


def per_step(fn: Callable, *xs: jax.Array, rows: Optional[jax.Array] = None):
    """fn over the rows of xs, each [..., F] with the same leading axes: on every row,
    or, with `rows` (valid_rows), on those rows only, zeros elsewhere. fn maps [N, F]
    arrays to a pytree of [N, ...] arrays."""
    lead = xs[0].shape[:-1]
    flat = [x.reshape((-1, x.shape[-1])) for x in xs]
    if rows is None:
        out = fn(*flat)
    else:
        packed = fn(*[jnp.take(x, rows, axis=0, mode="clip") for x in flat])
        count = flat[0].shape[0]
        out = jax.tree.map(lambda y: jnp.zeros((count,) + y.shape[1:], y.dtype).at[rows].set(y, mode="drop"), packed)
    return jax.tree.map(lambda y: y.reshape(lead + y.shape[1:]), out)
