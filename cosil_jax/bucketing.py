"""Paying for the episode lengths a batch has, not for the longest possible episode.

A batch is padded to max_episode_steps + 1 rows, but once a policy finishes episodes
early most rows are padding. `length_bucketed` compiles the update for a few sequence
lengths and runs, for each batch, the shortest one that holds its longest episode; the
result equals the fully padded update (padding is masked), only cheaper.

`lax.switch` under `vmap` with a per-seed index would run every branch and select, so
a custom batching rule picks one branch for all seeds: the one that fits the longest
episode in any seed's batch.

Layer: pieces.
"""
from functools import partial
from typing import Callable, Sequence

import jax
import jax.numpy as jnp
from jax import lax
from jax.custom_batching import custom_vmap


def bucket_sizes(max_rows: int, num_buckets: int) -> tuple[int, ...]:
    """num_buckets sequence lengths spaced evenly up to max_rows (which is always one)."""
    return tuple(sorted({-(-max_rows * (k + 1) // num_buckets) for k in range(num_buckets)}))


def length_bucketed(fn: Callable, sizes: Sequence[int], rows_needed: Callable) -> Callable:
    """Wraps fn(rows, *args) -> out (rows static) into f(*args) -> out.

    rows_needed(*args) is a scalar: the fewest rows that lose no data for these args.
    """
    sizes = tuple(sizes)
    if len(sizes) == 1:
        return partial(fn, sizes[0])
    branches = [partial(fn, rows) for rows in sizes]
    size_array = jnp.asarray(sizes)

    def pick(needed):
        return jnp.minimum(jnp.searchsorted(size_array, needed, side="left"), len(sizes) - 1)

    @custom_vmap
    def bucketed(*args):
        return lax.switch(pick(rows_needed(*args)), branches, *args)

    @bucketed.def_vmap
    def _batched(axis_size, in_batched, *args):
        args = jax.tree.map(
            lambda x, b: x if b else jnp.broadcast_to(x, (axis_size,) + jnp.shape(x)), args, tuple(in_batched)
        )
        index = pick(jnp.max(jax.vmap(rows_needed)(*args)))
        out = lax.switch(index, [jax.vmap(branch) for branch in branches], *args)
        return out, jax.tree.map(lambda _: True, out)

    return bucketed
