"""A branch that costs something only at the steps where it is due, also in a seed sweep.

`lax.cond` under `vmap` with a batched predicate runs both branches and selects. In a sweep
each seed's update count is a batched value (equal in every seed, but vmap cannot know), so
an update that is due every fifth step (VRM's keep-learning model) would be computed at
every step. `due_cond` is a cond whose vmap rule branches once on whether any run is due and
selects per run inside that branch: each run gets exactly what its own cond gives, and the
due branch is computed only at the steps where some run is due. The rule calls `due_cond`
again, so an outer vmap (a grid over seeds) applies it once more.
"""
import jax
import jax.numpy as jnp
from jax import lax
from jax.custom_batching import custom_vmap

from cosil_jax.storage.bucketing import broadcast_unbatched
from cosil_jax.training.rollout import where_done


def due_cond(pred, true_fn, false_fn, *operands):
    """lax.cond(pred, true_fn, false_fn, *operands), batched as above. The branches take the
    operands and must not close over traced values (custom_vmap cannot batch those)."""
    return _cond(true_fn, false_fn)(pred, *operands)


def _cond(true_fn, false_fn):
    @custom_vmap
    def cond(pred, *operands):
        return lax.cond(pred, true_fn, false_fn, *operands)

    @cond.def_vmap
    def _batched(axis_size, in_batched, pred, *operands):
        pred, *operands = broadcast_unbatched(axis_size, (pred, *operands), in_batched)

        def some_due(pred, *ops):
            return where_done(pred, jax.vmap(true_fn)(*ops), jax.vmap(false_fn)(*ops))

        def none_due(pred, *ops):
            return jax.vmap(false_fn)(*ops)

        out = due_cond(jnp.any(pred), some_due, none_due, pred, *operands)
        return out, jax.tree.map(lambda _: True, out)

    return cond
