"""The episode ring: step writes, finished-episode masks, slot recycling, sampling."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cosil_jax.storage import buffer as B


def _write(buf, slot, t, value, done):
    """One step of 2 envs whose every field is `value` (a per-env float)."""
    v = jnp.asarray(value, jnp.float32)
    col = v[:, None]
    buf = B.write_step(buf, slot, t, col, col, col, col, v, v * 0, col + 0.5, col + 0.5, col + 0.5)
    return B.finish_episodes(buf, slot, t + 1, jnp.asarray(done))


def test_episodes_are_stored_whole_and_become_sampleable_when_done():
    buf = B.init_buffer(capacity=4, max_episode_steps=3, obs_size=1, state_size=1, action_size=1)
    buf = buf._replace(next_slot=jnp.asarray(2, jnp.int32))
    slot, t = jnp.array([0, 1]), jnp.array([0, 0])
    # env 0 finishes after 2 steps, env 1 after 3 (the time limit).
    buf, slot = _write(buf, slot, t, [1.0, 10.0], [False, False])
    np.testing.assert_array_equal(buf.length, [0, 0, 0, 0])
    buf, slot = _write(buf, slot, t + 1, [2.0, 20.0], [True, False])
    np.testing.assert_array_equal(buf.length, [2, 0, 0, 0])
    np.testing.assert_array_equal(slot, [2, 1])  # env 0 moved on to the next free slot
    buf, slot = _write(buf, slot, jnp.array([0, 2]), [3.0, 30.0], [False, True])
    np.testing.assert_array_equal(buf.length, [2, 3, 0, 0])
    np.testing.assert_array_equal(slot, [2, 3])
    # Slot 0 holds o_0, o_1 and the terminal o_2 (= the last next_obs), actions a_0, a_1.
    np.testing.assert_allclose(buf.obs[0, :3, 0], [1.0, 2.0, 2.5])
    np.testing.assert_allclose(buf.action[0, :2, 0], [1.0, 2.0])
    np.testing.assert_allclose(buf.obs[1, :4, 0], [10.0, 20.0, 30.0, 30.5])
    np.testing.assert_allclose(buf.obs[2, 0, 0], 3.0)  # env 0's new, unfinished episode


def test_recycled_slots_are_not_sampled_until_finished():
    buf = B.init_buffer(capacity=3, max_episode_steps=2, obs_size=1, state_size=1, action_size=1)
    buf = buf._replace(length=jnp.array([2, 1, 2], jnp.int32), next_slot=jnp.asarray(0, jnp.int32))
    buf, slot = B.finish_episodes(buf, jnp.array([1]), jnp.array([1]), jnp.array([True]))
    # The env's new slot is 0 (the ring wrapped); the old episode there is gone.
    np.testing.assert_array_equal(slot, [0])
    np.testing.assert_array_equal(buf.length, [0, 1, 2])
    batch = B.sample_episodes(buf, jax.random.PRNGKey(0), 500)
    assert set(np.unique(batch.length)) == {1, 2}
    idx_lengths = np.asarray(batch.length)
    assert 0.4 < (idx_lengths == 1).mean() < 0.6  # uniform over the two finished episodes


def test_sampling_is_uniform_over_finished_episodes():
    buf = B.init_buffer(capacity=8, max_episode_steps=4, obs_size=1, state_size=1, action_size=1)
    lengths = jnp.array([0, 1, 2, 0, 3, 4, 0, 0], jnp.int32)
    buf = buf._replace(length=lengths, obs=jnp.arange(8.0)[:, None, None] * jnp.ones((8, 5, 1)))
    batch = B.sample_episodes(buf, jax.random.PRNGKey(1), 4000)
    chosen = np.asarray(batch.obs[:, 0, 0]).astype(int)
    counts = np.bincount(chosen, minlength=8)
    assert counts[[0, 3, 6, 7]].sum() == 0
    np.testing.assert_allclose(counts[[1, 2, 4, 5]] / 4000, 0.25, atol=0.03)
    np.testing.assert_array_equal(np.asarray(batch.length), np.asarray(lengths)[chosen])


def test_an_unfinished_episode_keeps_its_slot_while_the_ring_goes_round():
    # Env 0 plays one long episode in slot 0 while env 1 ends an episode at every step:
    # env 1 goes round the 4-slot ring twice and skips slot 0 each time (a plain ring
    # would hand it slot 0 for its fourth episode and overwrite env 0's rows 0-1).
    buf = B.init_buffer(capacity=4, max_episode_steps=8, obs_size=1, state_size=1, action_size=1)
    buf = buf._replace(next_slot=jnp.asarray(2, jnp.int32))
    slot, slots_of_env1 = jnp.array([0, 1]), []
    for t in range(7):
        buf, slot = _write(buf, slot, jnp.array([t, 0]), [float(t), 100.0 + t], [False, True])
        slots_of_env1.append(int(slot[1]))
    assert slots_of_env1 == [2, 3, 1, 2, 3, 1, 2]
    np.testing.assert_allclose(buf.obs[0, :8, 0], [0, 1, 2, 3, 4, 5, 6, 6.5])  # env 0's episode, whole
    np.testing.assert_array_equal(buf.length, [0, 1, 0, 1])  # slot 2 is env 1's running one
    buf, slot = _write(buf, slot, jnp.array([7, 0]), [7.0, 107.0], [True, True])
    # Both end: env 0's slot becomes sampleable with 8 transitions; the ring, at 3, gives
    # env 0 slot 3 and env 1 slot 1 (skipping 0 and 2, which both envs just finished).
    np.testing.assert_array_equal(buf.length, [8, 0, 1, 0])
    np.testing.assert_array_equal(slot, [3, 1])
    assert int(buf.next_slot) == 2


def test_a_ring_smaller_than_twice_the_envs_is_refused():
    buf = B.init_buffer(capacity=3, max_episode_steps=2, obs_size=1, state_size=1, action_size=1)
    with pytest.raises(ValueError, match="3 slots is too small for 2 envs; it needs at least 2 x num_envs = 4"):
        B.finish_episodes(buf, jnp.array([0, 1]), jnp.array([1, 1]), jnp.array([True, True]))


def test_transition_sampling_is_uniform_over_finished_transitions():
    # Slots hold finished episodes of 1, 2, 3 and 4 transitions (10 in all) and three
    # unfinished ones; each (slot, t) is drawn with probability 1/10, as rows t and t+1.
    buf = B.init_buffer(capacity=8, max_episode_steps=4, obs_size=1, state_size=1, action_size=1)
    lengths = jnp.array([0, 1, 2, 0, 3, 4, 0, 0], jnp.int32)
    code = 10.0 * jnp.arange(8.0)[:, None] + jnp.arange(5.0)[None, :]  # 10 x slot + row
    buf = buf._replace(length=lengths, obs=code[..., None], reward=code, action=code[..., None] + 0.5)
    batch = B.sample_transitions(buf, jax.random.PRNGKey(2), 10000)
    assert batch.obs.shape == (10000, 2, 1) and set(np.asarray(batch.length)) == {1}
    first = np.asarray(batch.obs[:, 0, 0]).astype(int)
    slot, t = first // 10, first % 10
    assert (t < np.asarray(lengths)[slot]).all()  # a transition of a finished episode
    np.testing.assert_array_equal(np.asarray(batch.obs[:, 1, 0]), first + 1)  # its next row
    np.testing.assert_array_equal(np.asarray(batch.reward[:, 0]), first)
    np.testing.assert_array_equal(np.asarray(batch.action[:, 0, 0]), first + 0.5)
    counts = np.bincount(first, minlength=80)
    np.testing.assert_allclose(counts[counts > 0] / 10000, 0.1, atol=0.012)
    assert (counts > 0).sum() == 10
