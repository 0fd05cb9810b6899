"""The recurrent actor-critic losses shared by SAC and COSIL (SPEC 2).

All arrays are time-major. For an episode of n transitions a batch row holds
obs o_0..o_n, actions a_0..a_{n-1}, rewards, terminal flags and expert actions
mu_0..mu_n; rows beyond n are padding. h_t is the RNN state after (a_{t-1}, o_t).

One forward pass of each recurrent encoder serves every term: the actor's pass gives
pi(h_t) for the actor loss and pi(h_{t+1}) for the target; the critic's pass gives
Q(h_t, a_t) and, with its parameters held fixed, Q(h_t, a~_t) for the actor loss.
Discrete actions (one-hot in the batch) replace the sampled actions by expectations
under pi(h), as in SAC-discrete and SPEC D.2.
"""
from typing import NamedTuple

import jax
import jax.numpy as jnp

from cosil_jax.algorithms import Bonus, cross_entropy, divergence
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


def _continuous_terms(bonus: Bonus):
    """(c, min Q) per step for a tanh-Gaussian policy, with a reparameterised sample."""

    def terms(out, key, expert, q_of):
        mean, log_std = out
        action, log_prob = tanh_gaussian_sample(key, mean, log_std)
        return bonus.continuous(mean, log_prob, expert), jnp.min(q_of(action), axis=0)

    return terms


def _discrete_terms(bonus: Bonus):
    """(c, pi^T min Q) per step for a categorical policy: exact expectations over actions."""

    def terms(logits, key, expert, q_of):
        log_probs = jax.nn.log_softmax(logits)
        probs = jnp.exp(log_probs)
        return bonus.discrete(probs, log_probs, expert), jnp.sum(probs * jnp.min(q_of(None), axis=0), axis=-1)

    return terms


def make_actor_critic_loss(networks: Networks, cfg: AlgoConfig, bonus: Bonus):
    """Returns loss(trainable, target_critic, batch, key) -> (total, metrics).

    The total is critic + actor + alpha loss; stop-gradients route each term's gradient
    to its own parameters only, so one backward pass yields all three gradients.
    """
    gamma = cfg.gamma
    c_bar = bonus.target(cfg, networks.action_size, networks.discrete)
    terms = (_discrete_terms if networks.discrete else _continuous_terms)(bonus)

    def q_of(params, hs):
        """Twin Q at given actions, or over all actions (action None, discrete)."""
        return lambda action: networks.q_all(params, hs) if action is None else networks.q(params, hs, action)

    def loss(trainable: Trainable, target_critic: dict, batch: Batch, key: jax.Array):
        steps, batch_size = batch.reward.shape
        # Valid transitions t < n; rows t = 0..T-1 carry the losses.
        mask = (jnp.arange(steps)[:, None] < batch.length[None, :]).astype(jnp.float32)[:-1]
        prev_action = previous_actions(batch.action)
        alpha = jnp.exp(trainable.log_alpha)

        out, _ = networks.actor(
            trainable.actor, prev_action, batch.obs, networks.initial_carry((batch_size,))
        )
        key_pi, key_next = jax.random.split(key)
        hs_q = networks.critic_hidden(trainable.critic, prev_action, batch.obs)
        hs_target = networks.critic_hidden(target_critic, prev_action, batch.obs)
        # The actor's terms see the critic with its parameters and hidden states held fixed.
        c_pi, q_pi = terms(out, key_pi, batch.expert_action, q_of(sg(trainable.critic), sg(hs_q)))
        # Row t+1 of the same actor pass is pi(h_{t+1}), compared with mu(s_{t+1}) (not mu(s_t)).
        c_next, q_next = terms(sg(out), key_next, batch.expert_action, q_of(target_critic, hs_target))

        q = networks.q(trainable.critic, hs_q, batch.action)[:, :-1]
        v_next = q_next - sg(alpha) * c_next
        y = sg(batch.reward[:-1] + gamma * (1.0 - batch.terminal[:-1]) * v_next[1:])
        critic_loss = jnp.sum(jax.vmap(lambda qi: masked_mean((qi - y) ** 2, mask))(q))

        actor_loss = masked_mean((sg(alpha) * c_pi - q_pi)[:-1], mask)
        alpha_loss = masked_mean(alpha * sg(c_bar - c_pi)[:-1], mask)

        if networks.discrete:
            d = cross_entropy(batch.expert_action, jax.nn.log_softmax(out))
        else:
            d = divergence(batch.expert_action, out[0])
        metrics = {
            "critic_loss": critic_loss,
            "actor_loss": actor_loss,
            "alpha": alpha,
            "divergence": masked_mean(d[:-1], mask),
            "q": masked_mean(q[0], mask),
        }
        return critic_loss + actor_loss + alpha_loss, metrics

    return loss
