"""The recurrent actor-critic losses shared by SAC and COSIL (SPEC 2).

All arrays are time-major. For an episode of n transitions a batch row holds
obs o_0..o_n, actions a_0..a_{n-1}, rewards, terminal flags and expert actions
mu_0..mu_n; rows beyond n are padding. h_t is the RNN state after (a_{t-1}, o_t).

One forward pass of each recurrent encoder serves every term: the actor's pass gives
pi(h_t) for the actor loss and pi(h_{t+1}) for the target; the critic's pass gives
Q(h_t, a_t) and, with its parameters held fixed, Q(h_t, a~_t) for the actor loss.
"""
from typing import NamedTuple

import jax
import jax.numpy as jnp

from cosil_jax.algorithms import Bonus, divergence
from cosil_jax.config import AlgoConfig
from cosil_jax.distributions import tanh_gaussian_sample
from cosil_jax.networks import Networks

sg = jax.lax.stop_gradient


class Batch(NamedTuple):
    """B sampled episodes: time-major [T+1, B, ...] in the losses, except `length` ([B])."""

    obs: jax.Array  # [T+1, B, O]
    state: jax.Array  # [T+1, B, S]; privileged state s_t
    action: jax.Array  # [T+1, B, A]; a_t, the last row is padding
    reward: jax.Array  # [T+1, B]
    terminal: jax.Array  # [T+1, B]; true termination, not time-out
    expert_action: jax.Array  # [T+1, B, A]; mu(s_t)
    length: jax.Array  # [B]; n, the number of transitions


class Trainable(NamedTuple):
    actor: dict
    critic: dict
    log_alpha: jax.Array


def previous_actions(action: jax.Array) -> jax.Array:
    """The RNN's action input at step t is a_{t-1}, zeros at t = 0."""
    return jnp.concatenate([jnp.zeros_like(action[:1]), action[:-1]], axis=0)


def masked_mean(x: jax.Array, mask: jax.Array) -> jax.Array:
    return jnp.sum(x * mask) / jnp.maximum(jnp.sum(mask), 1.0)


def make_actor_critic_loss(networks: Networks, cfg: AlgoConfig, bonus: Bonus):
    """Returns loss(trainable, target_critic, batch, key) -> (total, metrics).

    The total is critic + actor + alpha loss; stop-gradients route each term's gradient
    to its own parameters only, so one backward pass yields all three gradients.
    """
    gamma = cfg.gamma
    c_bar = bonus.target(cfg, networks.action_size)

    def loss(trainable: Trainable, target_critic: dict, batch: Batch, key: jax.Array):
        steps, batch_size = batch.reward.shape
        # Valid transitions t < n; rows t = 0..T-1 carry the losses.
        mask = (jnp.arange(steps)[:, None] < batch.length[None, :]).astype(jnp.float32)[:-1]
        prev_action = previous_actions(batch.action)
        alpha = jnp.exp(trainable.log_alpha)

        (mean, log_std), _ = networks.actor(
            trainable.actor, prev_action, batch.obs, networks.initial_carry((batch_size,))
        )
        key_pi, key_next = jax.random.split(key)
        a_pi, log_pi = tanh_gaussian_sample(key_pi, mean, log_std)
        a_next, log_next = tanh_gaussian_sample(key_next, sg(mean), sg(log_std))
        c_pi = bonus.penalty(mean, log_pi, batch.expert_action)
        # Row t+1 of the same pass is pi(h_{t+1}), compared with mu(s_{t+1}) (not mu(s_t)).
        c_next = bonus.penalty(sg(mean), log_next, batch.expert_action)

        hs_q = networks.critic_hidden(trainable.critic, prev_action, batch.obs)
        q = networks.q(trainable.critic, hs_q, batch.action)[:, :-1]
        hs_target = networks.critic_hidden(target_critic, prev_action, batch.obs)
        q_next = jnp.min(networks.q(target_critic, hs_target, a_next), axis=0)
        v_next = q_next - sg(alpha) * c_next
        y = sg(batch.reward[:-1] + gamma * (1.0 - batch.terminal[:-1]) * v_next[1:])
        critic_loss = jnp.sum(jax.vmap(lambda qi: masked_mean((qi - y) ** 2, mask))(q))

        q_pi = jnp.min(networks.q(sg(trainable.critic), sg(hs_q), a_pi), axis=0)
        actor_loss = masked_mean((sg(alpha) * c_pi - q_pi)[:-1], mask)
        alpha_loss = masked_mean(alpha * sg(c_bar - c_pi)[:-1], mask)

        metrics = {
            "critic_loss": critic_loss,
            "actor_loss": actor_loss,
            "alpha": alpha,
            "divergence": masked_mean(divergence(batch.expert_action, mean)[:-1], mask),
            "q": masked_mean(q[0], mask),
        }
        return critic_loss + actor_loss + alpha_loss, metrics

    return loss
