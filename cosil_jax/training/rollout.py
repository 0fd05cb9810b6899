"""Acting in vmapped environments: collection into the episode buffer, and evaluation.

The policy carries its RNN state across steps; at an episode's end the env is reset in
place (its terminal observation is stored first) and the RNN state is zeroed.
"""
from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp
from jax import lax

from cosil_jax.envs import adapters
from cosil_jax.nets.exploration import policy_mode
from cosil_jax.nets.networks import Networks
from cosil_jax.storage import buffer as buffer_lib


class ActorState(NamedTuple):
    """What a running policy remembers between steps, per env."""

    carry: Any  # RNN state [E, H] (a pair for an LSTM)
    prev_action: jax.Array  # [E, A]


class Collector(NamedTuple):
    env_state: Any  # batched Brax State of the E training envs
    actor: ActorState
    slot: jax.Array  # [E] buffer slot of each env's running episode
    t: jax.Array  # [E] step index inside that episode
    buffer: buffer_lib.EpisodeBuffer
    env_steps: jax.Array  # [] env steps taken so far, all envs together
    episodes: jax.Array  # [] episodes finished so far


def initial_actor_state(networks: Networks, num_envs: int) -> ActorState:
    return ActorState(networks.initial_carry((num_envs,)), jnp.zeros((num_envs, networks.action_size)))


def encode_action(networks: Networks, action: jax.Array) -> jax.Array:
    """The action as the networks and the buffer see it: one-hot when discrete."""
    return jax.nn.one_hot(action, networks.action_size) if networks.discrete else action


def policy_step(networks: Networks, actor_params, actor: ActorState, obs, choose: Callable, key=None):
    """One action per env from the history summarised by the actor's RNN state: the
    env's action (an int32 index when discrete), chosen by choose(policy head output),
    and the updated actor state. key: the step's noise, for networks whose history
    summary is stochastic (their `needs_key`: DPFRL's particle belief)."""
    noise = {"key": key} if getattr(networks, "needs_key", False) else {}
    out, carry = networks.actor(actor_params, actor.prev_action[None], obs[None], actor.carry, **noise)
    action = choose(jax.tree.map(lambda x: x[0], out))
    return action, ActorState(carry, encode_action(networks, action))


def where_done(done, new, old):
    """Per-env select over pytrees whose leaves lead with the env axis."""
    def pick(n, o):
        return jnp.where(done.reshape(done.shape + (1,) * (n.ndim - 1)), n, o)

    return jax.tree.map(pick, new, old)


def reset_where(env, done, state, key):
    """Restarts the envs whose episode ended. A host env (cosil_jax/envs/bridge.py) resets
    those instances in place; a pure env computes fresh states for all and selects."""
    return jax.vmap(lambda d, s, k: adapters.reset_if(env, d, s, k))(done, state, jax.random.split(key, done.shape[0]))


def is_host_env(env) -> bool:
    """Whether env's instances live in Python (cosil_jax/envs/bridge.py), outside any saved
    state. Wrappers (cosil_jax/envs/adapters.py) pass their inner env's backend on."""
    return getattr(env, "backend", None) == "host"


def release(env, state):
    """Gives a host env's instances back for reuse (evaluation episodes); pure envs have none."""
    return jax.vmap(env.release)(state) if is_host_env(env) else state


def init_collector(env, networks: Networks, key, num_envs: int, capacity: int) -> Collector:
    env_state = jax.vmap(env.reset)(jax.random.split(key, num_envs))
    buffer = buffer_lib.init_buffer(
        capacity, env.max_episode_steps, env.observation_size, env.state_size, networks.action_size,
        getattr(env, "observation_dtype", jnp.float32), getattr(env, "state_dtype", jnp.float32),
    )
    return Collector(
        env_state=env_state,
        actor=initial_actor_state(networks, num_envs),
        slot=jnp.arange(num_envs, dtype=jnp.int32),
        t=jnp.zeros((num_envs,), jnp.int32),
        buffer=buffer._replace(next_slot=jnp.asarray(num_envs, jnp.int32)),
        env_steps=jnp.zeros((), jnp.int32),
        episodes=jnp.zeros((), jnp.int32),
    )


def restart_envs(env, networks: Networks, c: Collector, key) -> Collector:
    """New env instances for a resumed run of a host env, whose instances died with the
    process: each env's running episode is dropped, and its buffer slot (never sampleable
    while running) is rewritten from step 0 by the next episode."""
    num_envs = c.slot.shape[0]
    return c._replace(env_state=jax.vmap(env.reset)(jax.random.split(key, num_envs)),
                      actor=initial_actor_state(networks, num_envs), t=jnp.zeros_like(c.t))


def collect_step(env, networks: Networks, actor_params, c: Collector, key, random_actions: bool,
                 behaviour: Callable) -> Collector:
    """Every env takes one step; finished episodes become sampleable and restart.

    behaviour(key, policy output, expert action, env_steps) -> action is the algorithm's
    behaviour policy (cosil_jax/nets/exploration.py)."""
    key_act, key_random, key_reset = jax.random.split(key, 3)
    num_envs = c.slot.shape[0]
    s = c.env_state
    # A stochastic history summary (VRM's models) draws its own noise; the other keys stay
    # as they were, so runs of the other algorithms keep their numbers.
    key_summary = jax.random.fold_in(key_act, 1) if getattr(networks, "needs_key", False) else None
    action, actor = policy_step(
        networks, actor_params, c.actor, s.obs,
        lambda out: behaviour(key_act, out, s.info["expert_action"], c.env_steps), key_summary,
    )
    if random_actions:
        # The RNN still reads the history, so that the policy can take over mid-episode.
        if networks.discrete:
            action = jax.random.randint(key_random, action.shape, 0, networks.action_size)
        else:
            action = jax.random.uniform(key_random, action.shape, minval=-1.0, maxval=1.0)
        actor = actor._replace(prev_action=encode_action(networks, action))
    nxt = jax.vmap(env.step)(s, action)
    terminal = nxt.done * (1.0 - nxt.info["truncation"])
    buf = buffer_lib.write_step(
        c.buffer, c.slot, c.t,
        s.obs, s.info["privileged_state"], encode_action(networks, s.info["expert_action"]), actor.prev_action,
        nxt.reward, terminal,
        nxt.obs, nxt.info["privileged_state"], encode_action(networks, nxt.info["expert_action"]),
    )
    done = nxt.done > 0
    buf, slot = buffer_lib.finish_episodes(buf, c.slot, c.t + 1, done)
    return Collector(
        env_state=reset_where(env, done, nxt, key_reset),
        actor=where_done(done, initial_actor_state(networks, num_envs), actor),
        slot=slot,
        t=jnp.where(done, 0, c.t + 1),
        buffer=buf,
        env_steps=c.env_steps + num_envs,
        episodes=c.episodes + jnp.sum(done),
    )


def evaluate_policy(env, networks: Networks, actor_params, key, num_episodes: int) -> dict:
    """Deterministic episodes, all in parallel: mean return and success rate."""
    # The second half once drove sampling; kept so that evaluations stay comparable. It
    # is the noise of a stochastic belief's steps (DPFRL's), where there is one.
    key_reset, key_noise = jax.random.split(key)
    state = jax.vmap(env.reset)(jax.random.split(key_reset, num_episodes))
    actor = initial_actor_state(networks, num_episodes)

    def step(carry, k):
        state, actor, alive, ret, success = carry
        action, actor = policy_step(networks, actor_params, actor, state.obs, lambda out: policy_mode(networks, out), k)
        state = jax.vmap(env.step)(state, action)
        ret = ret + alive * state.reward
        success = jnp.maximum(success, alive * state.info["success"])
        alive = alive * (1.0 - state.done)
        return (state, actor, alive, ret, success), None

    init = (state, actor, jnp.ones(num_episodes), jnp.zeros(num_episodes), jnp.zeros(num_episodes))
    (state, _, _, ret, success), _ = lax.scan(step, init, jax.random.split(key_noise, env.max_episode_steps))
    release(env, state)  # a host callback with effects: kept although its result is unused
    return {"return": jnp.mean(ret), "success": jnp.mean(success)}
