"""A2C's loss on DPFRL's belief (cosil_jax/training/dpfrl.py collects the rollouts):

    L = c_V mean_t A_t^2 - mean_t sg(A_t) log pi(a_t | b_t) - c_H mean_t H(pi(b_t)),
    A_t = R_t - V(b_t),

with c_V = algo.value_coef (DPFRL's 0.5) and c_H = algo.entropy_coef (0.01). R_t is the
rollout's n-step return: r_t + gamma R_{t+1} inside an episode, from V of the observation
reached where the rollout ends or an episode is truncated, and r_t alone at a terminal
step. The beliefs b_t are recomputed from the particles the rollout began with and the
keys its collector drew, so they are the collecting beliefs, and the gradient runs back
through the whole rollout and stops at its start (truncated BPTT over a fixed window).
The entropy is the categorical's, or the Gaussian's before the tanh (as for PPO).
"""
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
from jax import lax

from cosil_jax.algorithms.actor_critic import Trainable
from cosil_jax.algorithms.ppo import entropy, log_prob
from cosil_jax.core.config import AlgoConfig

sg = lax.stop_gradient


class Rollout(NamedTuple):
    """A rollout, time-major [T, E, ...], with the particles its envs began it with."""

    obs: jax.Array
    prev_action: jax.Array  # the networks' action input (one-hot when discrete)
    first: jax.Array  # [T, E] bool: the step begins an episode (fresh particles)
    action: jax.Array  # int32 index when discrete, else the pre-tanh sample u
    value: jax.Array  # V(b_t) while collecting
    next_value: jax.Array  # V of the belief after the observation reached, before any reset
    reward: jax.Array
    terminal: jax.Array  # the episode ended in a terminal state (no bootstrap)
    done: jax.Array  # the episode ended, terminal or truncated
    keys: jax.Array  # [T, 2]: each step's belief noise
    carry: Any  # Particles [E, ...] at the rollout's first step


def n_step_returns(reward, terminal, done, next_value, gamma):
    """R_t [T, E]: r_t + gamma (1 - terminal_t) x (V(o_{t+1}) where the episode ended or the
    rollout does, else R_{t+1})."""
    def step(later, x):
        r, term, d, v_next = x
        ret = r + gamma * (1.0 - term) * jnp.where(d > 0, v_next, later)
        return ret, ret

    _, returns = lax.scan(step, next_value[-1], (reward, terminal, done, next_value), reverse=True)
    return returns


def make_a2c_loss(networks, algo: AlgoConfig):
    """loss(trainable, rollout) -> (total, metrics); the networks are BeliefNetworks."""

    def loss(trainable: Trainable, rollout: Rollout):
        params = trainable.actor
        beliefs, _ = networks.beliefs(params, rollout.prev_action, rollout.obs, rollout.carry, rollout.keys,
                                      resets=rollout.first)
        out, value = networks.heads_of(params, beliefs)
        returns = n_step_returns(rollout.reward, rollout.terminal, rollout.done, rollout.next_value, algo.gamma)
        advantage = returns - value
        policy_loss = -jnp.mean(sg(advantage) * log_prob(networks, out, rollout.action))
        value_loss = jnp.mean(advantage ** 2)
        ent = jnp.mean(entropy(networks, out))
        total = algo.value_coef * value_loss + policy_loss - algo.entropy_coef * ent
        return total, {"policy_loss": policy_loss, "value_loss": value_loss, "entropy": ent,
                       "value": jnp.mean(value), "advantage": jnp.mean(advantage)}

    return loss
