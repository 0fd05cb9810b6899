"""An on-device ring of whole episodes, written one step at a time by the collector.

Each running env owns a slot; step t writes row t (o_t, s_t, mu_t, a_t, r_t, d_t) and
row t+1 (o_{t+1}, s_{t+1}, mu_{t+1}), so a finished episode of n transitions holds n+1
observations. A slot's `length` is 0 until its episode finishes, so unfinished or
recycled slots are never sampled; rows past `length` are stale and masked by users.
"""
from typing import NamedTuple

import jax
import jax.numpy as jnp

from cosil_jax.core.batch import Batch


class EpisodeBuffer(NamedTuple):
    obs: jax.Array  # [N, T+1, O]
    state: jax.Array  # [N, T+1, S]  privileged state s_t
    expert_action: jax.Array  # [N, T+1, A]
    action: jax.Array  # [N, T+1, A]
    reward: jax.Array  # [N, T+1]
    terminal: jax.Array  # [N, T+1]
    length: jax.Array  # [N] transitions of a finished episode, 0 otherwise
    next_slot: jax.Array  # [] where the search for the next free slot starts (mod N)


def init_buffer(capacity: int, max_episode_steps: int, obs_size: int, state_size: int, action_size: int,
                obs_dtype=jnp.float32, state_dtype=jnp.float32):
    """An empty ring. Observations and states are kept in the env's own dtypes (uint8
    for Minigrid's views: a quarter of float32's memory), the rest in float32."""
    rows = max_episode_steps + 1
    return EpisodeBuffer(
        obs=jnp.zeros((capacity, rows, obs_size), obs_dtype),
        state=jnp.zeros((capacity, rows, state_size), state_dtype),
        expert_action=jnp.zeros((capacity, rows, action_size)),
        action=jnp.zeros((capacity, rows, action_size)),
        reward=jnp.zeros((capacity, rows)),
        terminal=jnp.zeros((capacity, rows)),
        length=jnp.zeros((capacity,), jnp.int32),
        next_slot=jnp.zeros((), jnp.int32),
    )


def min_capacity(num_envs: int) -> int:
    """Fewest episodes the ring may hold: every env holds a slot, and each env that ends an
    episode needs a free one (finish_episodes)."""
    return 2 * num_envs


def capacity_for(buffer_size: int, max_episode_steps: int) -> int:
    """Episodes that fit into a budget of `buffer_size` transitions."""
    return buffer_size // max_episode_steps


def write_step(buf: EpisodeBuffer, slot, t, obs, state, expert, action, reward, terminal,
               next_obs, next_state, next_expert) -> EpisodeBuffer:
    """Writes one step of every env ([E] slots at [E] times)."""
    return buf._replace(
        obs=buf.obs.at[slot, t].set(obs).at[slot, t + 1].set(next_obs),
        state=buf.state.at[slot, t].set(state).at[slot, t + 1].set(next_state),
        expert_action=buf.expert_action.at[slot, t].set(expert).at[slot, t + 1].set(next_expert),
        action=buf.action.at[slot, t].set(action),
        reward=buf.reward.at[slot, t].set(reward),
        terminal=buf.terminal.at[slot, t].set(terminal),
    )


def finish_episodes(buf: EpisodeBuffer, slot, length, done):
    """Marks the slots of envs whose episode ended as sampleable and gives them new slots.

    New slots are the next ones of the ring that no env is writing: an env in a long
    episode keeps its slot even when the others end episodes fast enough to go round the
    ring meanwhile (they skip it), so an unfinished episode is never overwritten. Needs a
    capacity of at least min_capacity = 2 x num_envs (cosil_jax/training/validate.py checks it too):
    then the next 2E ring positions hold at least E slots that no env holds.

    Returns (buffer, slots) with the new slot of each env that is done.
    """
    capacity, num_envs = buf.length.shape[0], slot.shape[0]
    window = min_capacity(num_envs)  # ring positions looked ahead: they hold >= E slots no env holds
    if capacity < window:  # static shapes: caught at trace time, also for callers that skip the config
        raise ValueError(f"an episode buffer of {capacity} slots is too small for {num_envs} envs; "
                         f"it needs at least 2 x num_envs = {window}")
    lengths = buf.length.at[slot].set(jnp.where(done, length, buf.length[slot]))
    candidates = (buf.next_slot + jnp.arange(window)) % capacity
    free = jnp.all(candidates[:, None] != slot[None, :], axis=1)
    # The k-th env that is done (in env order) takes the k-th free candidate.
    rank = jnp.cumsum(done) - 1
    taken = free[None, :] & (jnp.cumsum(free)[None, :] - 1 == rank[:, None])  # [E, 2E]
    pick = jnp.argmax(taken, axis=1)
    new_slot = candidates[pick]
    # A recycled slot stops being sampleable until its new episode finishes; envs that
    # are not done point out of range so that their write is dropped.
    lengths = lengths.at[jnp.where(done, new_slot, capacity)].set(0, mode="drop")
    after_last = jnp.max(jnp.where(done, pick + 1, 0))  # the ring moves past the last slot taken
    buf = buf._replace(length=lengths, next_slot=(buf.next_slot + after_last) % capacity)
    return buf, jnp.where(done, new_slot, slot)


def _gathered(buf: EpisodeBuffer, take, length) -> Batch:
    """The Batch of the per-step fields of buf, each indexed by take(field)."""
    return Batch(
        obs=take(buf.obs),
        state=take(buf.state),
        action=take(buf.action),
        reward=take(buf.reward),
        terminal=take(buf.terminal),
        expert_action=take(buf.expert_action),
        length=length,
    )


def sample_episodes(buf: EpisodeBuffer, key: jax.Array, batch_size: int) -> Batch:
    """Uniformly samples finished episodes with replacement, batch-major ([B, T+1, ...])."""
    valid = (buf.length > 0).astype(jnp.float32)
    idx = jax.random.choice(key, valid.shape[0], (batch_size,), p=valid / jnp.sum(valid))
    return _gathered(buf, lambda x: x[idx], buf.length[idx])


def sample_transitions(buf: EpisodeBuffer, key: jax.Array, batch_size: int) -> Batch:
    """Uniformly samples single transitions of finished episodes with replacement, each
    as a one-transition episode (rows t and t+1, length 1), batch-major ([B, 2, ...]).

    For Markovian networks, which read no history: a batch of B independent transitions
    instead of whole episodes, whose steps are strongly correlated (train.sample)."""
    key_slot, key_t = jax.random.split(key)
    length = buf.length.astype(jnp.float32)
    idx = jax.random.choice(key_slot, length.shape[0], (batch_size,), p=length / jnp.sum(length))
    t = jnp.floor(jax.random.uniform(key_t, (batch_size,)) * length[idx]).astype(jnp.int32)
    rows = t[:, None] + jnp.arange(2)
    return _gathered(buf, lambda x: x[idx[:, None], rows], jnp.ones((batch_size,), jnp.int32))
