"""Python environments inside the jitted loop, through host callbacks.

Every host operation is an unordered `io_callback` whose first argument is an env handle
(the id of a host instance, one int32 per env) that it also returns, so data dependence
orders the calls. A `custom_vmap` rule turns each vmap (over a run's envs, over a sweep's
seeds, nested) into one batched host call, which the pool (envs_py/pool.py) spreads over
its worker processes. Handles only name instances and never enter the numbers: a seed
gives the same results alone or in a sweep. Why: docs/design.md#why-the-code-is-as-it-is.
"""
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np
from brax.envs.base import State
from jax.custom_batching import custom_vmap
from jax.experimental import io_callback

from cosil_jax.envs.adapters import SizedEnv
from cosil_jax.storage.bucketing import broadcast_unbatched
from envs_py.pool import EnvPool

SEED_RANGE = 2**31 - 1


def host_op(host_fn: Callable, out_specs: Callable) -> Callable:
    """A JAX function of one env's arrays that runs host_fn on the host.

    host_fn(*numpy arrays) -> tuple of numpy arrays; every argument and result leads
    with the batch shape, which is the shape of the first argument (a per-env scalar).
    out_specs(batch_shape) gives the results' ShapeDtypeStructs.
    """

    def call(*arrays):
        results = host_fn(*(np.asarray(a) for a in arrays))
        return tuple(np.asarray(r, spec.dtype).reshape(spec.shape)
                     for r, spec in zip(results, out_specs(np.shape(arrays[0]))))

    @custom_vmap
    def op(*args):
        return io_callback(call, out_specs(args[0].shape), *args)

    @op.def_vmap
    def _batched(axis_size, in_batched, *args):
        args = broadcast_unbatched(axis_size, args, in_batched)
        out = op(*args)
        return out, tuple(True for _ in out)

    return op


class HostEnv(SizedEnv):
    """A Brax-protocol env over a pool of gymnasium instances; its obs is the instance's
    full observation. Besides reset/step it offers `reset_if` (reset in place only where
    an episode ended, cosil_jax/training/rollout.py) and `release` (give instances back to the pool
    for reuse, after an evaluation)."""

    def __init__(self, make_env: Callable, observation_size: int, action_size: int, max_episode_steps: int,
                 discrete: bool = False, num_workers: int = 0):
        self._observation_size, self._action_size, self._backend = observation_size, action_size, "host"
        self.max_episode_steps = max_episode_steps
        self.discrete = discrete
        self.pool = EnvPool(make_env, num_workers)
        obs = lambda b: jax.ShapeDtypeStruct(b + (observation_size,), jnp.float32)  # noqa: E731
        handle = lambda b: jax.ShapeDtypeStruct(b, jnp.int32)  # noqa: E731
        flag = lambda b: jax.ShapeDtypeStruct(b, jnp.float32)  # noqa: E731
        self._new = host_op(self._host_new, lambda b: (handle(b), obs(b)))
        self._step = host_op(self._host_step, lambda b: (handle(b), obs(b), flag(b), flag(b), flag(b)))
        self._reset_done = host_op(self._host_reset_done, lambda b: (handle(b), obs(b)))
        self._release = host_op(self._host_release, lambda b: (handle(b),))

    # -- host side: flat batches -------------------------------------------------------

    def _host_new(self, seeds):
        ids = self.pool.allocate(seeds.size)
        return ids, self.pool.reset(ids, seeds.ravel())

    def _host_step(self, handles, actions):
        flat = handles.ravel()
        actions = actions.reshape((flat.size,) + actions.shape[handles.ndim:])
        return (flat, *self.pool.step(flat, actions))

    def _host_reset_done(self, handles, done, seeds):
        flat, mask = handles.ravel(), done.ravel() > 0
        obs = np.zeros((flat.size, self.observation_size), np.float32)
        if mask.any():
            obs[mask] = self.pool.reset(flat[mask], seeds.ravel()[mask])
        return flat, obs

    def _host_release(self, handles):
        self.pool.release(handles)
        return (handles,)

    # -- the Brax protocol -------------------------------------------------------------

    def _state(self, handle, obs, reward, done, truncation) -> State:
        info = {"handle": handle, "truncation": truncation}
        return State(pipeline_state=None, obs=obs, reward=reward, done=done, metrics={}, info=info)

    def reset(self, rng: jax.Array) -> State:
        handle, obs = self._new(jax.random.randint(rng, (), 0, SEED_RANGE))
        zero = jnp.zeros(())
        return self._state(handle, obs, zero, zero, zero)

    def step(self, state: State, action: jax.Array) -> State:
        handle, obs, reward, terminated, truncated = self._step(state.info["handle"], action)
        done = jnp.maximum(terminated, truncated)
        return self._state(handle, obs, reward, done, truncated * (1.0 - terminated))

    def reset_if(self, done: jax.Array, state: State, rng: jax.Array) -> State:
        handle, fresh = self._reset_done(state.info["handle"], done.astype(jnp.float32),
                                         jax.random.randint(rng, (), 0, SEED_RANGE))
        zero = jnp.zeros(())
        return self._state(handle, jnp.where(done, fresh, state.obs), jnp.where(done, zero, state.reward),
                           jnp.where(done, zero, state.done), jnp.where(done, zero, state.info["truncation"]))

    def release(self, state: State) -> State:
        (handle,) = self._release(state.info["handle"])
        return state.replace(info=dict(state.info, handle=handle))

    def close(self) -> None:
        self.pool.close()
