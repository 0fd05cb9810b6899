"""The losses of the on-policy learners, recurrent PPO and ADV-On (cosil_jax/training/on_policy.py
collects the rollouts and runs the updates):

    L = mean_t[ l_t ] + c_V mean_t (V(h_t) - R_t)^2 / 2
    l_t = -min(r_t A_t, clip(r_t, 1 - eps, 1 + eps) A_t) - c_H H(pi(h_t)),

r_t the probability ratio of the new policy to the collecting one, A_t the GAE advantage
normalised over the minibatch, R_t = A_t + V_old(h_t). ADV-On adds ADVISOR's auxiliary
head pi_IL, trained on D(mu, pi_IL) alone, and each step's policy loss becomes
w D(mu, pi) + (1 - w) l_t with w = exp(-advisor_alpha D(mu, pi_IL)) (appendix eq. 8-9;
no gradient through w).

Continuous actions: a tanh-Gaussian. The ratio is taken on the pre-tanh sample u, whose
density differs from the action's by the tanh's Jacobian, the same under both policies,
so it cancels; the entropy bonus is the Gaussian's, on u.
"""
import math
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
from jax import lax

from cosil_jax.algorithms.actor_critic import Trainable
from cosil_jax.algorithms.divergence import policy_divergence
from cosil_jax.core.config import AlgoConfig
from cosil_jax.nets.networks import Networks

sg = lax.stop_gradient


class Steps(NamedTuple):
    """A rollout, time-major [T, E, ...], with the carries its envs started it with."""

    obs: jax.Array
    prev_action: jax.Array  # the networks' action input (one-hot when discrete)
    first: jax.Array  # [T, E] bool: the step begins an episode (the RNN resets)
    action: jax.Array  # int32 index when discrete, else the pre-tanh sample u
    log_prob: jax.Array  # log pi_old(action | h)
    value: jax.Array  # V_old(h_t)
    next_value: jax.Array  # V_old of the next observation, before any reset
    reward: jax.Array
    terminal: jax.Array  # the episode ended in a terminal state (no bootstrap)
    done: jax.Array  # the episode ended, terminal or truncated
    expert_action: jax.Array  # mu(s_t) as the networks see it (ADV-On's imitation terms)
    actor_carry: Any  # [E, ...] at the rollout's first step
    critic_carry: Any


class Minibatch(NamedTuple):
    steps: Steps
    advantage: jax.Array  # [T, b]
    returns: jax.Array  # [T, b] GAE targets of V


def log_prob(networks: Networks, out, action):
    """log pi(action | h) per step: of the index when discrete, else of the pre-tanh u."""
    if networks.discrete:
        return jnp.take_along_axis(jax.nn.log_softmax(out), action[..., None], axis=-1)[..., 0]
    mean, log_std = out
    z = (action - mean) / jnp.exp(log_std)
    return jnp.sum(-0.5 * z * z - log_std - 0.5 * math.log(2 * math.pi), axis=-1)


def entropy(networks: Networks, out):
    """H(pi(h)) per step: the categorical's, or the pre-tanh Gaussian's."""
    if networks.discrete:
        log_p = jax.nn.log_softmax(out)
        return -jnp.sum(jnp.exp(log_p) * log_p, axis=-1)
    return jnp.sum(out[1] + 0.5 * (1.0 + math.log(2 * math.pi)), axis=-1)


def gae(reward, value, next_value, terminal, done, gamma, lam):
    """Advantages A_t = sum_k (gamma lam)^k delta_{t+k} up to the episode's end, with
    delta_t = r_t + gamma (1 - terminal_t) V(o_{t+1}) - V(h_t), and the value targets
    R_t = A_t + V(h_t). All [T, E]; a rollout's last step ends the sum like a done."""
    delta = reward + gamma * (1.0 - terminal) * next_value - value

    def step(a_next, x):
        d, dn = x
        a = d + gamma * lam * (1.0 - dn) * a_next
        return a, a

    _, advantage = lax.scan(step, jnp.zeros_like(reward[0]), (delta, done), reverse=True)
    return advantage, advantage + value


def clipped_surrogate(log_ratio, advantage, clip_eps):
    """PPO's per-step loss -min(r A, clip(r, 1 - eps, 1 + eps) A), r = exp(log_ratio): no
    gradient where the ratio has left the clip range in the direction A favours."""
    ratio = jnp.exp(log_ratio)
    return -jnp.minimum(ratio * advantage, jnp.clip(ratio, 1.0 - clip_eps, 1.0 + clip_eps) * advantage)


def make_ppo_loss(networks: Networks, algo: AlgoConfig):
    """loss(trainable, minibatch) -> (total, metrics) of PPO, or of ADV-On when the
    networks carry the pi_IL head."""

    def loss(trainable: Trainable, mb: Minibatch):
        st = mb.steps
        hs, _ = networks.actor_hidden(trainable.actor, st.prev_action, st.obs, st.actor_carry, resets=st.first)
        out = networks.policy(trainable.actor, hs)
        log_ratio = log_prob(networks, out, st.action) - st.log_prob
        ratio = jnp.exp(log_ratio)
        adv = (mb.advantage - jnp.mean(mb.advantage)) / (jnp.std(mb.advantage) + 1e-8)
        surrogate = clipped_surrogate(log_ratio, adv, algo.clip_eps)
        ent = entropy(networks, out)
        policy_loss = surrogate - algo.entropy_coef * ent
        metrics = {
            "policy_loss": jnp.mean(surrogate),
            "entropy": jnp.mean(ent),
            "approx_kl": jnp.mean(ratio - 1.0 - log_ratio),
            "clip_fraction": jnp.mean((jnp.abs(ratio - 1.0) > algo.clip_eps).astype(jnp.float32)),
        }
        il_loss = 0.0
        if networks.has_il_head:
            def divergence_of(head_out):
                return policy_divergence(networks.discrete, algo.divergence, st.expert_action, head_out)

            d_il = divergence_of(networks.il_policy(trainable.actor, hs))
            d = divergence_of(out)
            w = jnp.exp(-algo.advisor_alpha * sg(d_il))
            policy_loss = w * d + (1.0 - w) * policy_loss
            il_loss = jnp.mean(d_il)
            metrics.update(divergence=jnp.mean(d), il_divergence=il_loss, imitation_weight=jnp.mean(w))
        value, _ = networks.value(trainable.critic, st.prev_action, st.obs, st.critic_carry, resets=st.first)
        value_loss = 0.5 * jnp.mean((value - mb.returns) ** 2)
        metrics.update(value_loss=value_loss, value=jnp.mean(value))
        return jnp.mean(policy_loss) + algo.value_coef * value_loss + il_loss, metrics

    return loss
