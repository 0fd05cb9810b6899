"""One gradient update of a recurrent actor-critic: losses, Adam steps, Polyak targets.

The algorithm (cosil_jax/algorithms/registry.py) supplies the loss; the update is the same for
all of them. Critics step every update; the actor and the targets step every
policy_delay updates (TD3's delay; 1 for the others). The actor's gradient sees the
critic of before this update's critic step, since one forward pass serves both.
"""
from typing import Callable, NamedTuple, Optional

import jax
import jax.numpy as jnp
import optax

from cosil_jax.algorithms.actor_critic import Batch, Targets, Trainable
from cosil_jax.algorithms.registry import Algorithm
from cosil_jax.core.config import Config
from cosil_jax.core.hyper import with_values
from cosil_jax.nets.networks import Networks
from cosil_jax.nets.packing import valid_rows
from cosil_jax.storage.bucketing import bucket_sizes, length_bucketed, pack_sizes


class LearnerState(NamedTuple):
    actor: dict
    critic: dict
    target_actor: dict  # TD3's Polyak copy of the actor; {} for the others, which never read it
    target_critic: dict
    log_alpha: jax.Array
    actor_opt: optax.OptState
    critic_opt: optax.OptState
    alpha_opt: optax.OptState
    updates: jax.Array  # [] int32, updates done so far


class Learner(NamedTuple):
    init: Callable[..., LearnerState]  # init(key, hyper=None)
    # update(state, batch-major Batch, key, progress, hyper=None) -> (state, metrics);
    # progress is the fraction of the run's env steps taken (BC2SAC's phase switch reads
    # it); hyper, traced values of some shape-free algo settings (cosil_jax/core/hyper.py)
    # that replace the config's, or None for the config's own
    update: Callable
    # after_warmup(state, buffer, key, hyper=None) -> state, once the warm-up has filled
    # the buffer (VRM pretrains its first-impression model there); None: nothing to do
    after_warmup: Optional[Callable] = None


def time_major(batch: Batch, rows: int) -> Batch:
    """The first `rows` steps of a batch-major batch, as [rows, B, ...]."""
    return jax.tree.map(
        lambda x: jnp.swapaxes(x[:, :rows], 0, 1) if x.ndim > 1 else x, batch
    )


def _select(pred, new, old):
    return jax.tree.map(lambda n, o: jnp.where(pred, n, o), new, old)


def make_learner(networks: Networks, cfg: Config, algorithm: Algorithm, max_episode_steps: int) -> Learner:
    policy_delay = algorithm.policy_delay(cfg.algo)

    def optimisers(algo):
        return optax.adam(algo.actor_lr), optax.adam(algo.critic_lr), optax.adam(algo.alpha_lr)

    def init(key: jax.Array, hyper=None) -> LearnerState:
        algo = with_values(cfg.algo, hyper)
        actor_tx, critic_tx, alpha_tx = optimisers(algo)
        params = networks.init(key)
        log_alpha = jnp.log(jnp.asarray(algo.init_alpha, jnp.float32))
        return LearnerState(
            actor=params["actor"],
            critic=params["critic"],
            target_actor=params["actor"] if algorithm.target_actor else {},
            target_critic=params["critic"],
            log_alpha=log_alpha,
            actor_opt=actor_tx.init(params["actor"]),
            critic_opt=critic_tx.init(params["critic"]),
            alpha_opt=alpha_tx.init(log_alpha),
            updates=jnp.zeros((), jnp.int32),
        )

    def update_at(size: tuple[int, int], state: LearnerState, batch: Batch, key: jax.Array, progress: jax.Array,
                  hyper=None):
        # The loss and optimisers are built here, not once outside, so that traced hyper
        # values arrive as arguments: length_bucketed's custom_vmap cannot close over a
        # value batched by an outer vmap (a grid's Dbar).
        algo = with_values(cfg.algo, hyper)
        loss_fn = algorithm.make_loss(networks, algo)
        actor_tx, critic_tx, alpha_tx = optimisers(algo)
        rows, packed = size
        trainable = Trainable(state.actor, state.critic, state.log_alpha)
        targets = Targets(state.target_actor, state.target_critic)
        batch = time_major(batch, rows)
        if packed < rows * batch.length.shape[0]:
            batch = batch._replace(rows=valid_rows(batch.length, rows, packed))
        grads, metrics = jax.grad(loss_fn, has_aux=True)(trainable, targets, batch, key, progress)
        actor_step, actor_opt = actor_tx.update(grads.actor, state.actor_opt)
        actor = optax.apply_updates(state.actor, actor_step)
        critic, critic_opt, target_critic = state.critic, state.critic_opt, state.target_critic
        if algorithm.critic:
            critic_step, critic_opt = critic_tx.update(grads.critic, state.critic_opt)
            critic = optax.apply_updates(state.critic, critic_step)
            target_critic = optax.incremental_update(critic, state.target_critic, algo.tau)
        log_alpha, alpha_opt = state.log_alpha, state.alpha_opt
        if algo.autotune_alpha and algorithm.critic:  # BC and DAgger have no alpha term
            alpha_step, alpha_opt = alpha_tx.update(grads.log_alpha, state.alpha_opt)
            log_alpha = optax.apply_updates(state.log_alpha, alpha_step)
        target_actor = state.target_actor
        if algorithm.target_actor:
            target_actor = optax.incremental_update(actor, state.target_actor, algo.tau)
        if policy_delay > 1:
            # The actor and the targets keep their old values between delayed steps.
            delayed = state.updates % policy_delay == 0
            actor, actor_opt, target_actor, target_critic = _select(
                delayed, (actor, actor_opt, target_actor, target_critic),
                (state.actor, state.actor_opt, state.target_actor, state.target_critic))
        metrics = dict(metrics, sequence_rows=jnp.float32(rows))  # the bucket this update paid for
        if cfg.train.pack_buckets > 1:
            metrics["packed_rows"] = jnp.float32(packed)  # the per-step layers' rows
        return LearnerState(actor, critic, target_actor, target_critic, log_alpha, actor_opt, critic_opt,
                            alpha_opt, state.updates + 1), metrics

    # A batch of single transitions has two rows (t, t+1); episodes are cut to buckets of
    # rows (the recurrence's), and within each the per-step layers' rows to buckets of the
    # batch's total length (train.pack_buckets; 1 packs nothing).
    batch_size = cfg.train.batch_size
    row_sizes = ((2,) if cfg.train.sample == "transitions"
                 else bucket_sizes(max_episode_steps + 1, cfg.train.length_buckets))
    pack_buckets = 1 if cfg.train.sample == "transitions" else cfg.train.pack_buckets
    sizes = [(rows, packed) for rows in row_sizes for packed in pack_sizes(rows, batch_size, pack_buckets)]

    def needed(state, batch, key, progress, hyper=None):
        return jnp.max(batch.length) + 1, jnp.sum(batch.length + 1)

    update = length_bucketed(update_at, sizes, rows_needed=needed)
    return Learner(init=init, update=update)
