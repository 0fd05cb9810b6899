"""Recurrent TD3 (docs/method.md#baselines): a deterministic history policy a = tanh(mean(h)), twin
critics, target policy smoothing, and delayed actor and target updates (the delay is
applied by the learner, cosil_jax/training/learner.py).

    a'  = clip(tanh(mean_target(h')) + clip(N(0, sigma_target), -c, c), -1, 1)
    y   = r + gamma (1 - d) min_i Qbar_i(h', a')
    L_Q = sum_i (Q_i(h, a) - y)^2        L_pi = -Q_1(h, tanh(mean(h)))

The policy head is the tanh-Gaussian head of SAC with its log_std unused, so that TD3
shares the networks, the buffer and the evaluation of every other algorithm.
"""
import jax
import jax.numpy as jnp

from cosil_jax.algorithms.actor_critic import (
    Targets,
    Trainable,
    masked_mean,
    previous_actions,
    sg,
    transition_mask,
    twin_q_loss,
)
from cosil_jax.algorithms.divergence import divergence
from cosil_jax.core.batch import Batch
from cosil_jax.core.config import AlgoConfig
from cosil_jax.nets.distributions import tanh_gaussian_mode
from cosil_jax.nets.networks import Networks


def smoothed_target_action(key, target_mean, cfg: AlgoConfig):
    """Target policy smoothing: clipped Gaussian noise on the target actor's action."""
    noise = jnp.clip(cfg.target_noise * jax.random.normal(key, target_mean.shape),
                     -cfg.target_noise_clip, cfg.target_noise_clip)
    return jnp.clip(tanh_gaussian_mode(target_mean) + noise, -1.0, 1.0)


def make_td3_loss(networks: Networks, cfg: AlgoConfig):
    """Returns loss(trainable, targets, batch, key, progress) -> (total, metrics)."""
    gamma = cfg.gamma

    def loss(trainable: Trainable, targets: Targets, batch: Batch, key: jax.Array, progress=0.0):
        batch_size = batch.reward.shape[1]
        mask = transition_mask(batch)
        prev_action = previous_actions(batch.action)
        carry = networks.initial_carry((batch_size,))
        rows = batch.rows
        (mean, _), _ = networks.actor(trainable.actor, prev_action, batch.obs, carry, rows)
        (target_mean, _), _ = networks.actor(targets.actor, prev_action, batch.obs, carry, rows)
        hs_q = networks.critic_hidden(trainable.critic, prev_action, batch.obs, rows)
        hs_target = networks.critic_hidden(targets.critic, prev_action, batch.obs, rows)

        next_action = smoothed_target_action(key, target_mean, cfg)
        q_next = jnp.min(networks.q(targets.critic, hs_target, next_action, rows), axis=0)
        y = sg(batch.reward[:-1] + gamma * (1.0 - batch.terminal[:-1]) * q_next[1:])
        q = networks.q(trainable.critic, hs_q, batch.action, rows)[:, :-1]
        critic_loss = twin_q_loss(q, y, mask)

        q_pi = networks.q(sg(trainable.critic), sg(hs_q), tanh_gaussian_mode(mean), rows)[0]
        actor_loss = masked_mean(-q_pi[:-1], mask)
        metrics = {
            "critic_loss": critic_loss,
            "actor_loss": actor_loss,
            "divergence": masked_mean(divergence(batch.expert_action, mean, cfg.divergence)[:-1], mask),
            "q": masked_mean(q[0], mask),
        }
        return critic_loss + actor_loss, metrics

    return loss
