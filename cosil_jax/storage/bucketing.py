"""Paying for the episode lengths a batch has, not for the longest possible episode.

A batch is padded to max_episode_steps + 1 rows, but once a policy finishes episodes
early most rows are padding. `length_bucketed` compiles the update for a few sequence
lengths and runs, for each batch, the shortest one that holds its longest episode; the
result equals the fully padded update (padding is masked), only cheaper.

`lax.switch` under `vmap` with a per-seed index would run every branch and select, so
a custom batching rule picks one branch for all seeds: the one that fits the longest
episode in any seed's batch.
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


def pack_sizes(rows: int, batch_size: int, num_buckets: int) -> tuple[int, ...]:
    """num_buckets counts of valid rows spaced evenly up to all rows x batch_size
    (cosil_jax/nets/packing.py); the largest is every row, which packs nothing."""
    return bucket_sizes(rows * batch_size, num_buckets)


def broadcast_unbatched(axis_size: int, args: tuple, in_batched) -> tuple:
    """In a custom_vmap rule: every argument with the batch axis in front, broadcasting the
    ones that arrived unbatched (in_batched as custom_vmap gives it, a pytree of bools)."""
    return jax.tree.map(lambda x, b: x if b else jnp.broadcast_to(x, (axis_size,) + jnp.shape(x)),
                        tuple(args), tuple(in_batched))


def length_bucketed(fn: Callable, sizes: Sequence, rows_needed: Callable) -> Callable:
    """Wraps fn(size, *args) -> out (size static) into f(*args) -> out.

    A size is an int, or a tuple of ints (several bucketed quantities, such as rows and
    packed rows). rows_needed(*args) is the least size (a scalar, or a tuple alike)
    that loses no data for these args. The first size, in the order given, that is at
    least that in every component runs; the last size must fit every input.
    """
    sizes = tuple(sizes)
    if len(sizes) == 1:
        return partial(fn, sizes[0])
    branches = [partial(fn, size) for size in sizes]
    size_array = jnp.asarray(sizes).reshape(len(sizes), -1)

    def pick(needed):
        fits = jnp.all(size_array >= jnp.reshape(jnp.asarray(needed), (1, -1)), axis=1)
        return jnp.where(jnp.any(fits), jnp.argmax(fits), len(sizes) - 1)

    @custom_vmap
    def bucketed(*args):
        return lax.switch(pick(rows_needed(*args)), branches, *args)

    @bucketed.def_vmap
    def _batched(axis_size, in_batched, *args):
        args = broadcast_unbatched(axis_size, args, in_batched)
        index = pick(jax.tree.map(lambda n: jnp.max(n, axis=0), jax.vmap(rows_needed)(*args)))
        out = lax.switch(index, [jax.vmap(branch) for branch in branches], *args)
        return out, jax.tree.map(lambda _: True, out)

    return bucketed
