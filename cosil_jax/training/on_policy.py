"""The on-policy loop shape of recurrent PPO and ADV-On (appendix table 2): collection
of rollouts and the updates over them; the losses are in cosil_jax/algorithms/ppo.py.

One iteration (train.py's `advance`):
  1. every env takes T = train.steps_per_iteration steps with a sample of the current
     policy; episodes cross the rollout's edges and restart inside it;
  2. GAE advantages from the critic's values V(h), taken while collecting;
  3. algo.ppo_epochs passes, each over algo.num_minibatches minibatches of whole env
     sequences [T, E / M], with one Adam step (gradients clipped to max_grad_norm) each.

The RNN states are zeroed at the steps that begin an episode, while collecting (as the
off-policy collector does) and in the training pass (the encoders' `resets`), so no
history and no gradient crosses an episode boundary, and each minibatch row starts from
the carry its env had when the rollout began. The training pass then recomputes exactly
the collecting policy: the first minibatch's probability ratio is 1.

Time limits: a truncated step bootstraps from V of its final observation (taken while
collecting, before the env resets); a terminal step does not; both end the advantage's
sum. A rollout's last step bootstraps from V of the observation it reached.
"""
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import optax
from jax import lax

from cosil_jax.algorithms.actor_critic import Trainable
from cosil_jax.algorithms.ppo import Minibatch, Steps, gae, log_prob
from cosil_jax.algorithms.registry import Algorithm
from cosil_jax.core.config import Config
from cosil_jax.core.hyper import with_values
from cosil_jax.nets.distributions import categorical_sample
from cosil_jax.nets.networks import Networks
from cosil_jax.training import rollout
from cosil_jax.training.learner import Learner, LearnerState


class Collector(NamedTuple):
    env_state: Any  # batched Brax State of the E envs
    actor: rollout.ActorState  # zeroed where an episode begins
    critic_carry: Any  # the critic's RNN state, zeroed likewise
    first: jax.Array  # [E] bool: the env's next step begins an episode
    env_steps: jax.Array  # [] env steps taken so far, all envs together
    episodes: jax.Array  # [] episodes finished so far


def sample(networks: Networks, key, out):
    """(the action as log_prob reads it, the env's action)."""
    if networks.discrete:
        index = categorical_sample(key, out)
        return index, index
    mean, log_std = out
    u = mean + jnp.exp(log_std) * jax.random.normal(key, mean.shape)
    return u, jnp.tanh(u)


def _critic_carry(networks: Networks, num_envs: int):
    return networks.initial_carry((num_envs,))


def init_collector(env, networks: Networks, key, num_envs: int) -> Collector:
    return Collector(
        env_state=jax.vmap(env.reset)(jax.random.split(key, num_envs)),
        actor=rollout.initial_actor_state(networks, num_envs),
        critic_carry=_critic_carry(networks, num_envs),
        first=jnp.ones((num_envs,), bool),
        env_steps=jnp.zeros((), jnp.int32),
        episodes=jnp.zeros((), jnp.int32),
    )


def restart_envs(env, networks: Networks, c: Collector, key) -> Collector:
    """New env instances for a resumed run of a host env (cosil_jax/envs/bridge.py): each env's
    running episode is dropped and a new one begins."""
    fresh = init_collector(env, networks, key, c.first.shape[0])
    return fresh._replace(env_steps=c.env_steps, episodes=c.episodes)


def collect_step(env, networks: Networks, learner: LearnerState, c: Collector, key):
    """Every env takes one step with a sample of the policy; finished episodes restart."""
    k_act, k_reset = jax.random.split(key)
    num_envs = c.first.shape[0]
    s = c.env_state
    prev_action, obs = c.actor.prev_action[None], s.obs[None]
    value, critic_carry = networks.value(learner.critic, prev_action, obs, c.critic_carry)
    out, actor_carry = networks.actor(learner.actor, prev_action, obs, c.actor.carry)
    out = jax.tree.map(lambda x: x[0], out)
    action, env_action = sample(networks, k_act, out)
    nxt = jax.vmap(env.step)(s, env_action)
    taken = rollout.encode_action(networks, env_action)
    # V of the observation the step reached, before a reset replaces it: the bootstrap of
    # a truncated episode and of the rollout's last step (elsewhere the next step's V).
    next_value, _ = networks.value(learner.critic, taken[None], nxt.obs[None], critic_carry)
    done = nxt.done > 0
    record = Steps(
        obs=s.obs, prev_action=c.actor.prev_action, first=c.first, action=action,
        log_prob=log_prob(networks, out, action), value=value[0], next_value=next_value[0],
        reward=nxt.reward, terminal=nxt.done * (1.0 - nxt.info["truncation"]), done=nxt.done,
        expert_action=rollout.encode_action(networks, s.info["expert_action"]),
        actor_carry=(), critic_carry=(),
    )
    collector = Collector(
        env_state=rollout.reset_where(env, done, nxt, k_reset),
        actor=rollout.where_done(done, rollout.initial_actor_state(networks, num_envs),
                                 rollout.ActorState(actor_carry, taken)),
        critic_carry=rollout.where_done(done, _critic_carry(networks, num_envs), critic_carry),
        first=done,
        env_steps=c.env_steps + num_envs,
        episodes=c.episodes + jnp.sum(done),
    )
    return collector, record


def collect(env, networks: Networks, learner: LearnerState, c: Collector, key, steps: int):
    """T = steps steps of every env: (collector after, Steps)."""
    after, record = lax.scan(lambda col, k: collect_step(env, networks, learner, col, k), c,
                             jax.random.split(key, steps))
    return after, record._replace(actor_carry=c.actor.carry, critic_carry=c.critic_carry)


def _env_rows(data: Minibatch, index) -> Minibatch:
    """The envs `index` of a Minibatch: axis 1 of the [T, E, ...] leaves, axis 0 of the carries."""
    st = data.steps
    rows = jax.tree.map(lambda x: x[:, index], st._replace(actor_carry=(), critic_carry=()))
    rows = rows._replace(actor_carry=jax.tree.map(lambda x: x[index], st.actor_carry),
                         critic_carry=jax.tree.map(lambda x: x[index], st.critic_carry))
    return Minibatch(rows, data.advantage[:, index], data.returns[:, index])


def make_learner(networks: Networks, cfg: Config, algorithm: Algorithm) -> Learner:
    """Learner(init, update) whose update(state, Steps, key, progress, hyper) runs the
    epochs and minibatches over one rollout."""

    def optimisers(algo):
        def clipped_adam(lr):
            return optax.chain(optax.clip_by_global_norm(algo.max_grad_norm), optax.adam(lr))
        return clipped_adam(algo.actor_lr), clipped_adam(algo.critic_lr)

    def init(key: jax.Array, hyper=None) -> LearnerState:
        algo = with_values(cfg.algo, hyper)
        actor_tx, critic_tx = optimisers(algo)
        params = networks.init(key)
        log_alpha = jnp.zeros((), jnp.float32)  # unused: kept so that every learner saves the same params
        return LearnerState(
            actor=params["actor"], critic=params["critic"], target_actor={}, target_critic={},
            log_alpha=log_alpha, actor_opt=actor_tx.init(params["actor"]),
            critic_opt=critic_tx.init(params["critic"]), alpha_opt=optax.EmptyState(),
            updates=jnp.zeros((), jnp.int32),
        )

    def update(state: LearnerState, steps: Steps, key: jax.Array, progress=None, hyper=None):
        algo = with_values(cfg.algo, hyper)
        actor_tx, critic_tx = optimisers(algo)
        loss_fn = algorithm.make_loss(networks, algo)
        advantage, returns = gae(steps.reward, steps.value, steps.next_value, steps.terminal, steps.done,
                                 algo.gamma, algo.gae_lambda)
        data = Minibatch(steps, advantage, returns)
        num_envs = steps.reward.shape[1]
        m = cfg.algo.num_minibatches

        def minibatch_step(ls: LearnerState, index):
            grads, metrics = jax.grad(loss_fn, has_aux=True)(Trainable(ls.actor, ls.critic, ls.log_alpha),
                                                              _env_rows(data, index))
            actor_step, actor_opt = actor_tx.update(grads.actor, ls.actor_opt, ls.actor)
            critic_step, critic_opt = critic_tx.update(grads.critic, ls.critic_opt, ls.critic)
            return ls._replace(actor=optax.apply_updates(ls.actor, actor_step), actor_opt=actor_opt,
                               critic=optax.apply_updates(ls.critic, critic_step), critic_opt=critic_opt,
                               updates=ls.updates + 1), metrics

        def epoch(ls, k):
            order = jax.random.permutation(k, num_envs).reshape(m, num_envs // m)
            return lax.scan(minibatch_step, ls, order)

        state, metrics = lax.scan(epoch, state, jax.random.split(key, cfg.algo.ppo_epochs))
        metrics = jax.tree.map(jnp.mean, metrics)
        metrics["advantage"] = jnp.mean(advantage)
        return state, metrics

    return Learner(init=init, update=update)


def make_advance(env, networks: Networks, cfg: Config, learner: Learner):
    """advance(hyper, learner_state, collector, key) -> (learner_state, collector, metrics):
    one rollout, then its updates."""

    def advance(hyper, learner_state, collector, key):
        k_collect, k_update = jax.random.split(key)
        collector, steps = collect(env, networks, learner_state, collector, k_collect, cfg.train.steps_per_iteration)
        learner_state, metrics = learner.update(learner_state, steps, k_update, None, hyper)
        return learner_state, collector, metrics

    return advance
