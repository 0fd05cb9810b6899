"""One gradient update of the recurrent actor-critic: losses, Adam steps, Polyak targets."""
from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import optax

from cosil_jax.algorithms import ALGORITHMS
from cosil_jax.bucketing import bucket_sizes, length_bucketed
from cosil_jax.config import Config
from cosil_jax.losses import Batch, Trainable, make_actor_critic_loss
from cosil_jax.networks import Networks


class LearnerState(NamedTuple):
    actor: dict
    critic: dict
    target_critic: dict
    log_alpha: jax.Array
    actor_opt: optax.OptState
    critic_opt: optax.OptState
    alpha_opt: optax.OptState


class Learner(NamedTuple):
    init: Callable[[jax.Array], LearnerState]
    # update(state, batch-major Batch, key) -> (state, metrics)
    update: Callable


def time_major(batch: Batch, rows: int) -> Batch:
    """The first `rows` steps of a batch-major batch, as [rows, B, ...]."""
    return jax.tree.map(
        lambda x: jnp.swapaxes(x[:, :rows], 0, 1) if x.ndim > 1 else x, batch
    )


def make_learner(networks: Networks, cfg: Config, max_episode_steps: int) -> Learner:
    algo = cfg.algo
    loss_fn = make_actor_critic_loss(networks, algo, ALGORITHMS[algo.name])
    actor_tx = optax.adam(algo.actor_lr)
    critic_tx = optax.adam(algo.critic_lr)
    alpha_tx = optax.adam(algo.alpha_lr)

    def init(key: jax.Array) -> LearnerState:
        params = networks.init(key)
        log_alpha = jnp.log(jnp.asarray(algo.init_alpha, jnp.float32))
        return LearnerState(
            actor=params["actor"],
            critic=params["critic"],
            target_critic=params["critic"],
            log_alpha=log_alpha,
            actor_opt=actor_tx.init(params["actor"]),
            critic_opt=critic_tx.init(params["critic"]),
            alpha_opt=alpha_tx.init(log_alpha),
        )

    def update_at(rows: int, state: LearnerState, batch: Batch, key: jax.Array):
        trainable = Trainable(state.actor, state.critic, state.log_alpha)
        grads, metrics = jax.grad(loss_fn, has_aux=True)(
            trainable, state.target_critic, time_major(batch, rows), key
        )
        actor_step, actor_opt = actor_tx.update(grads.actor, state.actor_opt)
        critic_step, critic_opt = critic_tx.update(grads.critic, state.critic_opt)
        actor = optax.apply_updates(state.actor, actor_step)
        critic = optax.apply_updates(state.critic, critic_step)
        log_alpha, alpha_opt = state.log_alpha, state.alpha_opt
        if algo.autotune_alpha:
            alpha_step, alpha_opt = alpha_tx.update(grads.log_alpha, state.alpha_opt)
            log_alpha = optax.apply_updates(state.log_alpha, alpha_step)
        target = optax.incremental_update(critic, state.target_critic, algo.tau)
        metrics = dict(metrics, sequence_rows=jnp.float32(rows))  # the bucket this update paid for
        return LearnerState(actor, critic, target, log_alpha, actor_opt, critic_opt, alpha_opt), metrics

    sizes = bucket_sizes(max_episode_steps + 1, cfg.train.length_buckets)
    update = length_bucketed(update_at, sizes, rows_needed=lambda state, batch, key: jnp.max(batch.length) + 1)
    return Learner(init=init, update=update)
