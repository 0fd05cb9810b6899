"""DPFRL's loop shape (Ma et al., ICLR 2020): A2C on a particle-filter belief
(cosil_jax/nets/particle_belief.py), on-policy as PPO's (cosil_jax/training/on_policy.py), with one
update per rollout instead of PPO's epochs.

One iteration (train.py's `advance`):
  1. every env takes T = train.steps_per_iteration steps (DPFRL's 5) with a sample of
     the policy on its belief; episodes cross the rollout's edges and restart inside it,
     with fresh particles;
  2. one A2C step on the rollout (cosil_jax/algorithms/a2c.py: n-step returns): RMSprop
     (decay 0.99, eps 1e-5, DPFRL's) at algo.actor_lr, gradients clipped to
     algo.max_grad_norm.

The belief of a step needs noise. The collector holds the key of its next step's belief;
each step draws the one after, and uses it also for V of the observation it reached, so
that the bootstrap of a rollout's last step is the value the next rollout starts from.
The rollout keeps its keys, so the training pass recomputes the collecting beliefs.
"""
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import optax
from jax import lax

from cosil_jax.algorithms.a2c import Rollout
from cosil_jax.algorithms.actor_critic import Trainable
from cosil_jax.algorithms.registry import Algorithm
from cosil_jax.core.config import Config
from cosil_jax.core.hyper import with_values
from cosil_jax.training import rollout
from cosil_jax.training.learner import Learner, LearnerState
from cosil_jax.training.on_policy import sample

RMSPROP_DECAY, RMSPROP_EPS = 0.99, 1e-5  # DPFRL's optimiser


class Collector(NamedTuple):
    env_state: Any  # batched Brax State of the E envs
    actor: rollout.ActorState  # the particles (fresh where an episode begins) and the last action
    first: jax.Array  # [E] bool: the env's next step begins an episode
    belief_key: jax.Array  # the noise of the next step's belief
    env_steps: jax.Array  # [] env steps taken so far, all envs together
    episodes: jax.Array  # [] episodes finished so far


def init_collector(env, networks, key, num_envs: int) -> Collector:
    k_env, k_belief = jax.random.split(key)
    return Collector(
        env_state=jax.vmap(env.reset)(jax.random.split(k_env, num_envs)),
        actor=rollout.initial_actor_state(networks, num_envs),
        first=jnp.ones((num_envs,), bool),
        belief_key=k_belief,
        env_steps=jnp.zeros((), jnp.int32),
        episodes=jnp.zeros((), jnp.int32),
    )


def restart_envs(env, networks, c: Collector, key) -> Collector:
    """New env instances for a resumed run of a host env (cosil_jax/envs/bridge.py)."""
    fresh = init_collector(env, networks, key, c.first.shape[0])
    return fresh._replace(env_steps=c.env_steps, episodes=c.episodes)


def collect_step(env, networks, params, c: Collector, key):
    """Every env takes one step with a sample of its policy; finished episodes restart."""
    k_act, k_reset, k_next = jax.random.split(key, 3)
    num_envs = c.first.shape[0]
    s = c.env_state
    beliefs, particles = networks.beliefs(params, c.actor.prev_action[None], s.obs[None], c.actor.carry,
                                          c.belief_key[None])
    out, value = networks.heads_of(params, beliefs)
    out = jax.tree.map(lambda x: x[0], out)
    action, env_action = sample(networks, k_act, out)
    nxt = jax.vmap(env.step)(s, env_action)
    taken = rollout.encode_action(networks, env_action)
    # V of the observation reached, with the noise that the next step's belief uses: the
    # bootstrap where an episode is truncated and where the rollout ends.
    reached, _ = networks.beliefs(params, taken[None], nxt.obs[None], particles, k_next[None])
    next_value = networks.heads_of(params, reached)[1][0]
    done = nxt.done > 0
    record = Rollout(
        obs=s.obs, prev_action=c.actor.prev_action, first=c.first, action=action, value=value[0],
        next_value=next_value, reward=nxt.reward, terminal=nxt.done * (1.0 - nxt.info["truncation"]),
        done=nxt.done, keys=c.belief_key, carry=(),
    )
    collector = Collector(
        env_state=rollout.reset_where(env, done, nxt, k_reset),
        actor=rollout.where_done(done, rollout.initial_actor_state(networks, num_envs),
                                 rollout.ActorState(particles, taken)),
        first=done,
        belief_key=k_next,
        env_steps=c.env_steps + num_envs,
        episodes=c.episodes + jnp.sum(done),
    )
    return collector, record


def collect(env, networks, params, c: Collector, key, steps: int):
    """T = steps steps of every env: (collector after, Rollout)."""
    after, record = lax.scan(lambda col, k: collect_step(env, networks, params, col, k), c,
                             jax.random.split(key, steps))
    return after, record._replace(carry=c.actor.carry)


def make_learner(networks, cfg: Config, algorithm: Algorithm) -> Learner:
    """Learner(init, update) whose update(state, Rollout, key, progress, hyper) is one A2C
    step on the rollout."""

    def optimiser(algo):
        return optax.chain(optax.clip_by_global_norm(algo.max_grad_norm),
                           optax.rmsprop(algo.actor_lr, decay=RMSPROP_DECAY, eps=RMSPROP_EPS))

    def init(key: jax.Array, hyper=None) -> LearnerState:
        params = networks.init(key)
        return LearnerState(
            actor=params["actor"], critic=params["critic"], target_actor={}, target_critic={},
            log_alpha=jnp.zeros((), jnp.float32),  # unused: every learner saves the same params
            actor_opt=optimiser(with_values(cfg.algo, hyper)).init(params["actor"]), critic_opt=optax.EmptyState(),
            alpha_opt=optax.EmptyState(), updates=jnp.zeros((), jnp.int32),
        )

    def update(state: LearnerState, steps: Rollout, key: jax.Array, progress=None, hyper=None):
        algo = with_values(cfg.algo, hyper)
        grads, metrics = jax.grad(algorithm.make_loss(networks, algo), has_aux=True)(
            Trainable(state.actor, state.critic, state.log_alpha), steps)
        step, actor_opt = optimiser(algo).update(grads.actor, state.actor_opt, state.actor)
        return state._replace(actor=optax.apply_updates(state.actor, step), actor_opt=actor_opt,
                              updates=state.updates + 1), metrics

    return Learner(init=init, update=update)


def make_advance(env, networks, cfg: Config, learner: Learner):
    """advance(hyper, learner_state, collector, key) -> (learner_state, collector, metrics):
    one rollout, then its update."""

    def advance(hyper, learner_state, collector, key):
        k_collect, k_update = jax.random.split(key)
        collector, steps = collect(env, networks, learner_state.actor, collector, k_collect,
                                   cfg.train.steps_per_iteration)
        learner_state, metrics = learner.update(learner_state, steps, k_update, None, hyper)
        return learner_state, collector, metrics

    return advance
