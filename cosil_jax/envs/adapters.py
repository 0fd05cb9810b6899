"""Bring your own environment: any fully observable env, an observation function and
an expert function make a cosil-jax env.

    env = cj.from_gymnax(gymnax_env, env_params, observe=lambda s: s[:2], expert=my_expert)
    env = cj.from_brax(brax_env, observe=..., expert=..., max_episode_steps=1000)
    cj.register_env("cartpole_p", lambda: env)        # then env.name: cartpole_p in a config

The base env's observation is the privileged state s (or holds it: `privileged` picks
it out); the agent sees observe(base observation), and mu(s) = expert(s) is the
expert's action (an int32 index for discrete actions). The
adapter also carries the episode's step count and truncates at max_episode_steps.
"""
from typing import Callable, Optional

import jax
import jax.numpy as jnp
from brax.envs.base import Env, State


def fresh_where(done, fresh: State, state: State) -> State:
    """One env's state: the fresh episode's where done, else the running one's."""
    return jax.tree.map(lambda a, b: jnp.where(done, a, b), fresh, state)


def reset_if(env, done, state: State, rng) -> State:
    """One env restarted where done: in place for an env with reset_if (host envs,
    cosil_jax/envs/bridge.py), else a fresh pure reset selected where done."""
    if hasattr(env, "reset_if"):
        return env.reset_if(done, state, rng)
    return fresh_where(done, env.reset(rng), state)


class SizedEnv(Env):
    """A Brax Env whose sizes are set per instance (Brax declares them as properties)."""

    _observation_size: int
    _action_size: int
    _backend: str = "jax"

    @property
    def observation_size(self) -> int:
        return self._observation_size

    @property
    def action_size(self) -> int:
        return self._action_size

    @property
    def backend(self) -> str:
        return self._backend


class PartiallyObserved(SizedEnv):
    """A cosil-jax env over a base env whose obs is the full state, or holds it."""

    def __init__(self, base, observe: Callable, expert: Callable, max_episode_steps: int,
                 success: Optional[Callable] = None, discrete: Optional[bool] = None,
                 privileged: Optional[Callable] = None):
        """privileged(s) picks the privileged state from the base obs (default: all of it,
        for a base whose obs is the state; a host env may send the state beside images
        that only the agent's observation needs). The expert reads privileged(s)."""
        self.base = base
        self.observe, self.success_fn = observe, success
        self.privileged = privileged or (lambda s: s)
        self.expert = expert
        self.max_episode_steps = int(max_episode_steps)
        self.discrete = bool(getattr(base, "discrete", False) if discrete is None else discrete)
        base_obs = jnp.zeros(int(base.observation_size))
        state = jax.eval_shape(self.privileged, base_obs)
        self._state_size, self.state_dtype = int(state.shape[-1]), state.dtype
        observed = jax.eval_shape(observe, base_obs)
        self._observation_size = int(observed.shape[-1])
        self.observation_dtype = observed.dtype
        self._action_size = int(base.action_size)
        self._backend = getattr(base, "backend", "jax")
        self.reports_success = success is not None

    @property
    def state_size(self) -> int:
        return self._state_size

    def _wrap(self, base_state: State, steps) -> State:
        s = self.privileged(base_state.obs)
        truncated = (steps >= self.max_episode_steps) * (1.0 - base_state.done)
        done = jnp.maximum(base_state.done, truncated)
        base_truncation = base_state.info.get("truncation", jnp.zeros(()))
        info = {
            "privileged_state": s,
            "expert_action": self.expert(s),
            "success": jnp.zeros(()) if self.success_fn is None else self.success_fn(base_state),
            "truncation": jnp.maximum(base_truncation, truncated),
            "steps": steps,
        }
        return State(pipeline_state=base_state, obs=self.observe(base_state.obs), reward=base_state.reward, done=done,
                     metrics={}, info=info)

    def reset(self, rng: jax.Array) -> State:
        return self._wrap(self.base.reset(rng), jnp.zeros((), jnp.int32))

    def step(self, state: State, action: jax.Array) -> State:
        return self._wrap(self.base.step(state.pipeline_state, action), state.info["steps"] + 1)

    def reset_if(self, done: jax.Array, state: State, rng: jax.Array) -> State:
        """A fresh episode where done, in place for a host base (cosil_jax/envs/bridge.py)."""
        if hasattr(self.base, "reset_if"):
            base_state = self.base.reset_if(done, state.pipeline_state, rng)
            return self._wrap(base_state, jnp.where(done, 0, state.info["steps"]))
        return fresh_where(done, self.reset(rng), state)

    def release(self, state: State) -> State:
        if hasattr(self.base, "release"):
            return state.replace(pipeline_state=self.base.release(state.pipeline_state))
        return state


class GymnaxEnv(SizedEnv):
    """A gymnax environment in the Brax protocol, without gymnax's auto-reset."""

    def __init__(self, env, params):
        self.env, self.params = env, params
        space = env.action_space(params)
        self.discrete = hasattr(space, "n")
        self._action_size = int(space.n) if self.discrete else int(space.shape[0])
        self._observation_size = int(env.observation_space(params).shape[0])
        self._backend = "gymnax"

    def reset(self, rng: jax.Array) -> State:
        key_reset, key_steps = jax.random.split(rng)
        obs, env_state = self.env.reset_env(key_reset, self.params)
        zero = jnp.zeros(())
        return State(pipeline_state=(env_state, key_steps), obs=obs.astype(jnp.float32), reward=zero, done=zero,
                     metrics={}, info={})

    def step(self, state: State, action: jax.Array) -> State:
        env_state, key = state.pipeline_state
        key, key_step = jax.random.split(key)
        obs, env_state, reward, done, _ = self.env.step_env(key_step, env_state, action, self.params)
        return State(pipeline_state=(env_state, key), obs=obs.astype(jnp.float32),
                     reward=jnp.asarray(reward, jnp.float32), done=jnp.asarray(done, jnp.float32), metrics={}, info={})


def from_gymnax(env, params, observe: Callable, expert: Callable, max_episode_steps: Optional[int] = None,
                success: Optional[Callable] = None) -> PartiallyObserved:
    """A gymnax env seen through observe(s), with expert mu(s). max_episode_steps
    defaults to the env's params.max_steps_in_episode."""
    steps = max_episode_steps or int(params.max_steps_in_episode)
    return PartiallyObserved(GymnaxEnv(env, params), observe, expert, steps, success)


def from_brax(env, observe: Callable, expert: Callable, max_episode_steps: int, discrete: bool = False,
              success: Optional[Callable] = None) -> PartiallyObserved:
    """A Brax env (its obs the full state) seen through observe(s), with expert mu(s)."""
    return PartiallyObserved(env, observe, expert, max_episode_steps, success, discrete=discrete)


class _MappedEnv(SizedEnv):
    """An env that passes every state its inner env returns through _map."""

    def __init__(self, env):
        self.env = env
        self.discrete, self.max_episode_steps = env.discrete, env.max_episode_steps
        self.reports_success = getattr(env, "reports_success", True)
        self.has_expert = getattr(env, "has_expert", True)
        self.state_size = env.state_size
        self.observation_dtype = getattr(env, "observation_dtype", jnp.float32)
        self.state_dtype = getattr(env, "state_dtype", jnp.float32)
        self._observation_size, self._action_size, self._backend = env.observation_size, env.action_size, env.backend

    def _map(self, state: State) -> State:
        raise NotImplementedError

    def reset(self, rng):
        return self._map(self.env.reset(rng))

    def step(self, state, action):
        return self._map(self.env.step(state, action))

    def reset_if(self, done, state, rng):
        return self._map(reset_if(self.env, done, state, rng))

    def release(self, state):
        return self.env.release(state) if hasattr(self.env, "release") else state

    @property
    def base(self):
        """A host env's instances (cosil_jax/envs/bridge.py), which render closes."""
        return self.env.base


class FullyObserved(_MappedEnv):
    """A cosil-jax env whose observation is its privileged state: for Markovian agents,
    such as the state expert itself (`env.observe_state: true`)."""

    def __init__(self, env):
        super().__init__(env)
        self._observation_size = env.state_size
        self.observation_dtype = self.state_dtype

    def _map(self, state: State) -> State:
        return state.replace(obs=state.info["privileged_state"])


class TimeLimitTerminal(_MappedEnv):
    """An env whose time limit ends the task (`env.time_limit_terminal: true`): the step
    at the limit is reported as terminal, not as a truncation, so the critic does not
    bootstrap through it. Meant for a task that must be done within the limit (a state
    expert for LunarLander's 160 steps): bootstrapping values a state by all that follows
    it, however late. An agent that does not see the clock then learns from targets that
    depend on it; on LunarLander it did not make the expert land sooner (docs/results/lunarlander.md)."""

    def _map(self, state: State) -> State:
        return state.replace(info={**state.info, "truncation": jnp.zeros_like(state.info["truncation"])})


class ObservePreviousReward(_MappedEnv):
    """An env whose observation ends in the previous step's reward, [o_t, r_{t-1}] (0 after
    a reset): for models that predict the rewards they have seen (VRM's x_t). Read as
    float32, whatever the inner env's observation dtype. The inner observation rides in
    info["inner_obs"], so that the inner env always gets back the states it made."""

    KEY = "inner_obs"

    def __init__(self, env):
        super().__init__(env)
        self._observation_size = env.observation_size + 1
        self.observation_dtype = jnp.float32

    def _map(self, state: State) -> State:
        obs = jnp.concatenate([state.obs.astype(jnp.float32), jnp.asarray(state.reward, jnp.float32)[..., None]], -1)
        return state.replace(obs=obs, info={**state.info, self.KEY: state.obs})

    def _inner(self, state: State) -> State:
        info = {k: v for k, v in state.info.items() if k != self.KEY}
        return state.replace(obs=state.info[self.KEY], info=info)

    def step(self, state, action):
        return self._map(self.env.step(self._inner(state), action))

    def reset_if(self, done, state, rng):
        return self._map(reset_if(self.env, done, self._inner(state), rng))

    def release(self, state):
        return self._map(super().release(self._inner(state)))
