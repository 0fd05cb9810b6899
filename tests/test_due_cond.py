"""due_cond: per run what lax.cond gives, and under vmap the due branch runs only at the
steps where some run is due (lax.cond there runs it at every step)."""
import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from cosil_jax.training.due_cond import due_cond

STEPS, PERIOD = 10, 5


def _counted():
    """Branches of x -> 2x + k (due) and x -> x, and the list of the due branch's runs (one
    entry per run per execution: a debug callback under vmap is called per element)."""
    calls = []

    def due(x, k):
        jax.debug.callback(lambda v: calls.append(float(v)), x)
        return x * 2.0 + k

    return due, (lambda x, k: x), calls


def _scan(cond_fn, x, n):
    def step(carry, _):
        x, n = carry
        return (cond_fn(n % PERIOD == 0, x), n + 1), None

    return lax.scan(step, (x, n), None, length=STEPS)[0][0]


def _by_hand(x, n):
    """The per-run result, in plain Python."""
    for step in range(STEPS):
        if (n + step) % PERIOD == 0:
            x = 2.0 * x + 1.0
    return x


def test_alone_it_is_lax_cond():
    due, skip, calls = _counted()
    out = jax.jit(lambda x: _scan(lambda p, x: due_cond(p, due, skip, x, 1.0), x, 0))(1.0)
    assert float(out) == _by_hand(1.0, 0) == 7.0
    assert len(calls) == STEPS // PERIOD


def test_a_sweep_in_step_computes_the_due_branch_only_when_due():
    due, skip, calls = _counted()
    run = jax.jit(jax.vmap(lambda x, n: _scan(lambda p, x: due_cond(p, due, skip, x, 1.0), x, n)))
    out = jax.block_until_ready(run(jnp.arange(3.0), jnp.zeros(3, jnp.int32)))
    np.testing.assert_array_equal(out, [_by_hand(x, 0) for x in (0.0, 1.0, 2.0)])
    # 2 due steps of 10, 3 runs each; lax.cond under vmap would give 3 x 10.
    assert len(calls) == 3 * STEPS // PERIOD


def test_runs_due_at_other_steps_get_their_own_results():
    due, skip, calls = _counted()
    run = jax.jit(jax.vmap(lambda x, n: _scan(lambda p, x: due_cond(p, due, skip, x, 1.0), x, n)))
    starts = [0, 1, 2]
    out = jax.block_until_ready(run(jnp.arange(3.0), jnp.asarray(starts, jnp.int32)))
    np.testing.assert_array_equal(out, [_by_hand(x, n) for x, n in zip((0.0, 1.0, 2.0), starts)])
    # The branch runs (for all 3) at each step where one of them is due: 6 distinct steps.
    due_steps = {s for n in starts for s in range(STEPS) if (n + s) % PERIOD == 0}
    assert len(calls) == 3 * len(due_steps) == 18


def test_a_grid_over_a_sweep_branches_once_per_due_step_too():
    due, skip, calls = _counted()
    one = lambda x, n: _scan(lambda p, x: due_cond(p, due, skip, x, 1.0), x, n)  # noqa: E731
    out = jax.block_until_ready(jax.jit(jax.vmap(jax.vmap(one)))(jnp.ones((2, 3)), jnp.zeros((2, 3), jnp.int32)))
    np.testing.assert_array_equal(out, np.full((2, 3), _by_hand(1.0, 0)))
    assert len(calls) == 6 * STEPS // PERIOD
