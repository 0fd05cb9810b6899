"""The recurrent actor-critic losses shared by SAC, COSIL, BC2SAC, BC+SAC and ADVISOR.

All arrays are time-major. For an episode of n transitions a batch row holds
obs o_0..o_n, actions a_0..a_{n-1}, rewards, terminal flags and expert actions
mu_0..mu_n; rows beyond n are padding. h_t is the RNN state after (a_{t-1}, o_t).

The algorithms differ in two places only (cosil_jax/algorithms/registry.py):
- the per-step penalty c_t that alpha weighs (the Bonus):
    SAC:   c = log pi(a~|h)   (discrete: pi^T log pi)      alpha steers c toward -target_entropy
    COSIL: c = D(mu(s), pi(h)) (discrete: -mu^T log pi)    alpha steers c toward Dbar
  The critic target is min Qbar(h', a') - alpha c' (discrete: expectations under pi
  instead of a sampled a), and L_alpha = alpha (cbar - c): alpha grows while c is above
  its target;
- the imitation weight w_t of the actor loss  w D(mu(s), pi(h)) + (1 - w) L_RL, with
  L_RL = alpha c - min Q: 0 for SAC and COSIL, w_BC for BC+SAC, 1 during BC2SAC's BC
  phase, exp(-alpha_adv D(mu, pi_IL)) for ADVISOR.

alpha is the multiplier of a constraint on c, and the actor pays alpha c only on the RL
share 1 - w of each step, so alpha's loss is the (1 - w)-weighted mean of alpha (cbar - c):
alpha answers for the steps where it acts. With a constant w this is the plain mean; in
BC2SAC's BC phase (w = 1) alpha does not move; under ADVISOR's per-step w, the plain mean
would count the imitated steps (w near 1, entropy driven to 0 by the imitation term and
out of alpha's reach) and alpha would grow without bound (docs/history.md, Bumps-1D).

One forward pass of each recurrent encoder serves every term: the actor's pass gives
pi(h_t) for the actor loss and pi(h_{t+1}) for the target; the critic's pass gives
Q(h_t, a_t) and, with its parameters held fixed, Q(h_t, a~_t) for the actor loss.
"""
import math
from typing import Callable, NamedTuple, Optional

import jax
import jax.numpy as jnp

from cosil_jax.algorithms.divergence import cross_entropy, divergence, policy_divergence
from cosil_jax.core.batch import Batch
from cosil_jax.core.config import AlgoConfig
from cosil_jax.nets.distributions import tanh_gaussian_sample
from cosil_jax.nets.networks import Networks

sg = jax.lax.stop_gradient


class Trainable(NamedTuple):
    actor: dict
    critic: dict
    log_alpha: jax.Array


class Targets(NamedTuple):
    """Polyak-averaged copies: the critic's for every critic target, the actor's for TD3."""

    actor: Optional[dict]
    critic: dict


class Bonus(NamedTuple):
    # c_t from (policy mean, log pi of the sampled action, expert action, D's form).
    continuous: Callable
    # c_t from (pi(h) probabilities, log pi(h), one-hot expert action).
    discrete: Callable
    # cbar, the value alpha steers c toward, from (algo config, action size, discrete).
    target: Callable[[AlgoConfig, int, bool], float]


def _entropy_target(cfg: AlgoConfig, action_size: int, discrete: bool) -> float:
    if cfg.target_entropy is not None:
        target_entropy = cfg.target_entropy
    elif discrete:
        target_entropy = cfg.target_entropy_ratio * math.log(action_size)  # SAC-discrete: beta log|A|
    else:
        target_entropy = -float(action_size)
    return -target_entropy


ENTROPY = Bonus(
    continuous=lambda mean, log_prob, expert, form: log_prob,
    discrete=lambda probs, log_probs, expert: jnp.sum(probs * log_probs, axis=-1),
    target=_entropy_target,
)
IMITATION = Bonus(
    continuous=lambda mean, log_prob, expert, form: divergence(expert, mean, form),
    discrete=lambda probs, log_probs, expert: cross_entropy(expert, log_probs),
    target=lambda cfg, action_size, discrete: cfg.Dbar,
)


def previous_actions(action: jax.Array) -> jax.Array:
    """The RNN's action input at step t is a_{t-1}, zeros at t = 0."""
    return jnp.concatenate([jnp.zeros_like(action[:1]), action[:-1]], axis=0)


def masked_mean(x: jax.Array, mask: jax.Array) -> jax.Array:
    """The mean of x over the mask (0/1, or weights: a weighted mean). The divisor is at
    least 1, so a total weight below 1 scales the mean down, to 0 at zero weight."""
    return jnp.sum(x * mask) / jnp.maximum(jnp.sum(mask), 1.0)


def transition_mask(batch: Batch) -> jax.Array:
    """[T, B]: 1 on the valid transitions t < n, whose rows t = 0..T-1 carry the losses."""
    steps = batch.reward.shape[0]
    return (jnp.arange(steps)[:, None] < batch.length[None, :]).astype(jnp.float32)[:-1]


def twin_q_loss(q: jax.Array, y: jax.Array, mask: jax.Array) -> jax.Array:
    """Sum over the twin heads of the masked mean squared TD error."""
    return jnp.sum(jax.vmap(lambda qi: masked_mean((qi - y) ** 2, mask))(q))


def _continuous_terms(bonus: Bonus, form: str):
    """(c, min Q) per step for a tanh-Gaussian policy, with a reparameterised sample."""

    def terms(out, key, expert, q_of):
        mean, log_std = out
        action, log_prob = tanh_gaussian_sample(key, mean, log_std)
        return bonus.continuous(mean, log_prob, expert, form), jnp.min(q_of(action), axis=0)

    return terms


def _discrete_terms(bonus: Bonus):
    """(c, pi^T min Q) per step for a categorical policy: exact expectations over actions."""

    def terms(logits, key, expert, q_of):
        log_probs = jax.nn.log_softmax(logits)
        probs = jnp.exp(log_probs)
        return bonus.discrete(probs, log_probs, expert), jnp.sum(probs * jnp.min(q_of(None), axis=0), axis=-1)

    return terms


def no_imitation(cfg: AlgoConfig, progress, d_il):
    return 0.0


def make_actor_critic_loss(networks: Networks, cfg: AlgoConfig, bonus: Bonus,
                           imitation_weight: Callable = no_imitation):
    """Returns loss(trainable, targets, batch, key, progress) -> (total, metrics).

    imitation_weight(cfg, progress, d_il) gives w (a scalar or per step); d_il is
    D(mu, pi_IL) of the auxiliary imitation head when the networks have one, else None.
    `progress` is the fraction of the run's env steps taken. The total is critic + actor + alpha
    (+ pi_IL) loss; stop-gradients route each term's gradient to its own parameters
    only, so one backward pass yields all of them.
    """
    gamma = cfg.gamma
    c_bar = bonus.target(cfg, networks.action_size, networks.discrete)
    terms = _discrete_terms(bonus) if networks.discrete else _continuous_terms(bonus, cfg.divergence)

    def q_of(params, hs, rows):
        """Twin Q at given actions, or over all actions (action None, discrete)."""
        return lambda action: networks.q_all(params, hs, rows) if action is None else networks.q(params, hs, action, rows)

    def loss(trainable: Trainable, targets: Targets, batch: Batch, key: jax.Array, progress=0.0):
        batch_size = batch.reward.shape[1]
        mask = transition_mask(batch)
        prev_action = previous_actions(batch.action)
        alpha = jnp.exp(trainable.log_alpha)

        rows = batch.rows
        hs_pi, _ = networks.actor_hidden(
            trainable.actor, prev_action, batch.obs, networks.initial_carry((batch_size,)), rows
        )
        out = networks.policy(trainable.actor, hs_pi, rows)
        key_pi, key_next = jax.random.split(key)
        hs_q = networks.critic_hidden(trainable.critic, prev_action, batch.obs, rows)
        hs_target = networks.critic_hidden(targets.critic, prev_action, batch.obs, rows)
        # The actor's terms see the critic with its parameters and hidden states held fixed.
        c_pi, q_pi = terms(out, key_pi, batch.expert_action, q_of(sg(trainable.critic), sg(hs_q), rows))
        # Row t+1 of the same actor pass is pi(h_{t+1}), compared with mu(s_{t+1}) (not mu(s_t)).
        c_next, q_next = terms(sg(out), key_next, batch.expert_action, q_of(targets.critic, hs_target, rows))

        q = networks.q(trainable.critic, hs_q, batch.action, rows)[:, :-1]
        v_next = q_next - sg(alpha) * c_next
        y = sg(batch.reward[:-1] + gamma * (1.0 - batch.terminal[:-1]) * v_next[1:])
        critic_loss = twin_q_loss(q, y, mask)

        d = policy_divergence(networks.discrete, cfg.divergence, batch.expert_action, out)
        metrics = {}
        il_loss, d_il = 0.0, None
        if networks.has_il_head:
            d_il = policy_divergence(networks.discrete, cfg.divergence, batch.expert_action,
                                     networks.il_policy(trainable.actor, hs_pi, rows))
            il_loss = masked_mean(d_il[:-1], mask)
            metrics["il_divergence"] = il_loss
            d_il = sg(d_il)
        w = jnp.broadcast_to(imitation_weight(cfg, progress, d_il), d.shape)
        rl_loss = sg(alpha) * c_pi - q_pi
        actor_loss = masked_mean((w * d + (1.0 - w) * rl_loss)[:-1], mask)
        alpha_loss = masked_mean(alpha * sg(c_bar - c_pi)[:-1], mask * (1.0 - w[:-1]))

        metrics.update({
            "critic_loss": critic_loss,
            "actor_loss": actor_loss,
            "alpha": alpha,
            "divergence": masked_mean(d[:-1], mask),
            "q": masked_mean(q[0], mask),
        })
        if imitation_weight is not no_imitation:
            metrics["imitation_weight"] = masked_mean(w[:-1], mask)
        return critic_loss + actor_loss + alpha_loss + il_loss, metrics

    return loss
