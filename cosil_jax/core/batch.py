"""Batch: B sampled episodes as the losses read them, time-major.

The one type that the replay buffer (which builds it) and the losses (which read it)
share, so it lives below both.
"""
from typing import NamedTuple, Optional

import jax


class Batch(NamedTuple):
    """B sampled episodes: time-major [T+1, B, ...] in the losses, except `length` ([B])."""

    obs: jax.Array  # [T+1, B, O]
    state: jax.Array  # [T+1, B, S]; privileged state s_t
    action: jax.Array  # [T+1, B, A]; a_t, the last row is padding
    reward: jax.Array  # [T+1, B]
    terminal: jax.Array  # [T+1, B]; true termination, not time-out
    expert_action: jax.Array  # [T+1, B, A]; mu(s_t)
    length: jax.Array  # [B]; n, the number of transitions
    # [P] flat indices of the valid rows t <= n (cosil_jax/nets/packing.py), set by the learner
    # when the per-step layers run on them alone; None: on every row.
    rows: Optional[jax.Array] = None
