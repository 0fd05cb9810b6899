"""The jitted training loop: metrics, determinism, seed sweeps, length buckets."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import cosil_jax as cj
from cosil_jax.algorithms.registry import get_algorithm
from cosil_jax.core.batch import Batch
from cosil_jax.nets.networks import make_networks
from cosil_jax.training.learner import make_learner
from cosil_jax.training.train import run_shape


def test_metrics_record_every_evaluation(tiny_cfg, tiny_out):
    shape = run_shape(tiny_cfg, 160)
    warmup = shape.warmup_steps * tiny_cfg.train.num_envs
    np.testing.assert_array_equal(tiny_out.metrics["env_steps"], [warmup + 160, warmup + 320])
    for name in ("eval/return", "eval/success", "train/critic_loss", "train/actor_loss", "train/alpha",
                 "train/divergence"):
        assert tiny_out.metrics[name].shape == (2,) and np.isfinite(tiny_out.metrics[name]).all()
    assert ((tiny_out.metrics["eval/success"] >= 0) & (tiny_out.metrics["eval/success"] <= 1)).all()
    # Returns of Car-Flag lie between -1.6 (timeout) - 1 and +1.
    assert (tiny_out.metrics["eval/return"] >= -2.6).all() and (tiny_out.metrics["eval/return"] <= 1).all()
    # Episodes counted: at least the warm-up ones.
    assert tiny_out.metrics["episodes"][0] >= tiny_cfg.train.random_init_episodes


def test_same_key_same_result(tiny_train, tiny_out):
    again = jax.device_get(tiny_train(jax.random.PRNGKey(3)))
    for a, b in zip(jax.tree.leaves(tiny_out), jax.tree.leaves(again)):
        np.testing.assert_array_equal(a, b)
    other = jax.device_get(tiny_train(jax.random.PRNGKey(4)))
    assert not np.array_equal(other.metrics["train/critic_loss"], tiny_out.metrics["train/critic_loss"])


@pytest.mark.slow
def test_vmapped_seeds_equal_seeds_one_by_one(tiny_cfg, tiny_train, tiny_out):
    keys = jnp.stack([jax.random.PRNGKey(3), jax.random.PRNGKey(5)])
    swept = jax.device_get(jax.jit(jax.vmap(cj.make_train(tiny_cfg)))(keys))
    alone = [tiny_out, jax.device_get(tiny_train(jax.random.PRNGKey(5)))]
    # Batched and unbatched matmuls sum in different orders, and over the run's updates the
    # float32 differences grow to a few 1e-5 in the params (2.9e-5 at most, 2026-12-16, with
    # the pre-tanh D, whose gradients are larger than the squashed form's); a wrong key or a
    # seed mixed into another would differ by the params' own scale (~0.1).
    for i, single in enumerate(alone):
        for a, b in zip(jax.tree.leaves(swept), jax.tree.leaves(single)):
            np.testing.assert_allclose(a[i], b, rtol=2e-4, atol=6e-5)


def _learner_and_batch(buckets, lengths, packs=1, algo="cosil", discrete=False):
    cfg = cj.load_config("configs/car_flag/cosil.yaml", {
        "network.rnn_size": 8, "network.head_sizes": [8], "train.length_buckets": buckets,
        "train.pack_buckets": packs, "train.batch_size": len(lengths), "algo.name": algo})
    actions = 3 if discrete else 1
    networks = make_networks(cfg.network, 3, actions, discrete, il_head=algo == "advisor")
    learner = make_learner(networks, cfg, get_algorithm(cfg.algo.name), 160)
    k = jax.random.PRNGKey(0)
    n = len(lengths)
    if discrete:
        action = jax.nn.one_hot(jax.random.randint(jax.random.fold_in(k, 1), (n, 161), 0, 3), 3)
        expert = jax.nn.one_hot(jax.random.randint(jax.random.fold_in(k, 3), (n, 161), 0, 3), 3)
    else:
        action = jnp.tanh(jax.random.normal(jax.random.fold_in(k, 1), (n, 161, 1)))
        expert = jnp.ones((n, 161, 1))
    batch = Batch(
        obs=jax.random.normal(k, (n, 161, 3)), state=jnp.zeros((n, 161, 3)), action=action,
        reward=jax.random.normal(jax.random.fold_in(k, 2), (n, 161)), terminal=jnp.zeros((n, 161)),
        expert_action=expert, length=jnp.asarray(lengths, jnp.int32))
    return learner, learner.init(k), batch


@pytest.mark.slow
@pytest.mark.parametrize("lengths", [[5, 30], [5, 160]])
def test_length_buckets_equal_full_padding(lengths):
    full, state, batch = _learner_and_batch(1, lengths)
    bucketed, _, _ = _learner_and_batch(4, lengths)
    key = jax.random.PRNGKey(9)
    want = jax.jit(full.update)(state, batch, key, 0.5)
    got = jax.jit(bucketed.update)(state, batch, key, 0.5)
    # Only the bucket differs: the shortest of 41/81/121/161 rows that holds max(length) + 1.
    assert float(want[1].pop("sequence_rows")) == 161
    assert float(got[1].pop("sequence_rows")) == (41 if max(lengths) < 41 else 161)
    for a, b in zip(jax.tree.leaves(got), jax.tree.leaves(want)):
        np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("algo,discrete", [
    ("cosil", False),  # the fast tier's test of cosil_jax/nets/packing.py
    pytest.param("td3", False, marks=pytest.mark.slow), pytest.param("advisor", True, marks=pytest.mark.slow)])
def test_packed_rows_equal_full_padding(algo, discrete):
    """Per-step layers on the valid rows only (train.pack_buckets) give the update of
    full padding: lengths 5, 30, 2 fill 6 + 31 + 3 = 40 of the 3 x 161 rows, so the
    smallest of 121/242/363/483 packed rows that holds them is 121. (One length bucket,
    to compile few variants; the actor-critic loss, TD3's, and the discrete heads with
    ADVISOR's pi_IL head all pass their rows on.)"""
    lengths = [5, 30, 2]
    full, state, batch = _learner_and_batch(1, lengths, 1, algo, discrete)
    packed, _, _ = _learner_and_batch(1, lengths, 4, algo, discrete)
    key = jax.random.PRNGKey(9)
    want = jax.jit(full.update)(state, batch, key, 0.5)
    got = jax.jit(packed.update)(state, batch, key, 0.5)
    assert float(got[1].pop("packed_rows")) == 121 and float(got[1]["sequence_rows"]) == 161
    for a, b in zip(jax.tree.leaves(got), jax.tree.leaves(want)):
        np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-6)


def test_valid_rows_and_per_step_by_hand():
    from cosil_jax.nets.packing import per_step, valid_rows

    # T = 3 rows, B = 2 episodes of 1 and 0 transitions: rows (t, b) = (0, 0), (0, 1),
    # (1, 0) are valid, flat t * 2 + b = 0, 1, 2; the fourth slot pads with 6.
    rows = valid_rows(jnp.array([1, 0]), 3, 4)
    np.testing.assert_array_equal(rows, [0, 1, 2, 6])
    x = jnp.arange(12.0).reshape(3, 2, 2)
    out = per_step(lambda v: (v * 10.0, v[:, :1]), x, rows=rows)
    np.testing.assert_array_equal(out[0], jnp.where(jnp.array([[1, 1], [1, 0], [0, 0]])[..., None] > 0, x * 10, 0))
    np.testing.assert_array_equal(out[1][..., 0], [[0.0, 2.0], [4.0, 0.0], [0.0, 0.0]])
    np.testing.assert_array_equal(per_step(lambda v: v + 1, x), x + 1)


@pytest.mark.slow
def test_length_buckets_under_vmap():
    # Two seeds whose batches need different buckets: the sweep runs the larger bucket
    # for both, and each seed's result equals its own unbatched update.
    learner, state, batch = _learner_and_batch(4, [5, 30])
    _, _, long_batch = _learner_and_batch(4, [100, 12])
    states = jax.tree.map(lambda x: jnp.stack([x, x]), state)
    batches = jax.tree.map(lambda a, b: jnp.stack([a, b]), batch, long_batch)
    keys = jnp.stack([jax.random.PRNGKey(1), jax.random.PRNGKey(2)])
    swept = jax.jit(jax.vmap(learner.update, in_axes=(0, 0, 0, None)))(states, batches, keys, 0.5)
    np.testing.assert_array_equal(swept[1].pop("sequence_rows"), [121, 121])  # fits length 100
    for i, b in enumerate([batch, long_batch]):
        single = jax.jit(learner.update)(state, b, keys[i], 0.5)
        single[1].pop("sequence_rows")
        for got, want in zip(jax.tree.leaves(swept), jax.tree.leaves(single)):
            np.testing.assert_allclose(got[i], want, rtol=1e-5, atol=1e-6)


def test_td3_delays_actor_and_target_updates():
    # policy_delay 2: updates 0, 2, 4, ... move the actor and both targets; updates
    # 1, 3, ... move the critic only.
    cfg = cj.load_config("configs/car_flag/cosil.yaml", {
        "algo.name": "td3", "network.rnn_size": 8, "network.head_sizes": [8], "train.length_buckets": 1})
    networks = make_networks(cfg.network, 3, 1)
    learner = make_learner(networks, cfg, get_algorithm(cfg.algo.name), 160)
    _, state, batch = _learner_and_batch(1, [5, 30])
    state = learner.init(jax.random.PRNGKey(0))
    update = jax.jit(learner.update)

    def moved(a, b):
        return any(not np.array_equal(x, y) for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)))

    for i in range(4):
        new, _ = update(state, batch, jax.random.PRNGKey(i), 0.5)
        assert moved(new.critic, state.critic)
        for part in ("actor", "target_actor", "target_critic"):
            assert moved(getattr(new, part), getattr(state, part)) == (i % 2 == 0), (i, part)
        state = new
