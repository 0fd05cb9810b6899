"""The host-callback bridge: exact Python-env results, seed sweeps, errors, workers."""
import threading

import gymnasium as gym
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cosil_jax.envs.bridge import SEED_RANGE, HostEnv
from envs_py.lunar_lander import MAX_EPISODE_STEPS, make_gym_env
from envs_py.pool import EnvError, EnvPool

NUM_STEPS = 60


def _rollout(env, num_envs):
    """Random actions through reset / step / reset_if, as the training loop uses them."""

    def run(key):
        state = jax.vmap(env.reset)(jax.random.split(key, num_envs))

        def body(s, k):
            action = jax.random.uniform(k, (num_envs, env.action_size), minval=-1, maxval=1)
            s = jax.vmap(env.step)(s, action)
            out = (action, s.obs, s.reward, s.done)
            s = jax.vmap(env.reset_if)(s.done > 0, s, jax.random.split(k, num_envs))
            return s, out

        return jax.lax.scan(body, state, jax.random.split(key, NUM_STEPS))[1]

    return run


@pytest.fixture(scope="module")
def lunar():
    env = HostEnv(make_gym_env, 8, 2, MAX_EPISODE_STEPS)
    yield env
    env.close()


def test_bridge_returns_exactly_what_the_python_env_returns(lunar):
    key = jax.random.PRNGKey(11)
    actions, obs, rewards, dones = jax.device_get(jax.jit(_rollout(lunar, 1))(key))
    seed = int(jax.random.randint(jax.random.split(key, 1)[0], (), 0, SEED_RANGE))
    direct = make_gym_env()
    direct.reset(seed=seed)
    for t in range(NUM_STEPS):
        o, r, terminated, truncated, _ = direct.step(actions[t, 0])
        np.testing.assert_array_equal(obs[t, 0], np.asarray(o, np.float32))
        assert rewards[t, 0] == np.float32(r)
        assert dones[t, 0] == float(terminated or truncated)
        if terminated or truncated:  # the bridge reset in place; stop comparing this episode
            break
    direct.close()


def test_seeds_vmapped_equal_seeds_alone(lunar):
    keys = jax.random.split(jax.random.PRNGKey(5), 2)
    run = _rollout(lunar, 3)
    swept = jax.device_get(jax.jit(jax.vmap(run))(keys))
    for i in range(2):
        alone = jax.device_get(jax.jit(run)(keys[i]))
        for a, b in zip(swept, alone):
            np.testing.assert_array_equal(a[i], b)


def test_one_host_call_per_step_for_all_seeds_and_envs():
    calls = []

    class Counting(HostEnv):
        def _host_step(self, handles, actions):
            calls.append(handles.shape)
            return super()._host_step(handles, actions)

    env = Counting(make_gym_env, 8, 2, MAX_EPISODE_STEPS)
    jax.block_until_ready(jax.jit(jax.vmap(_rollout(env, 3)))(jax.random.split(jax.random.PRNGKey(0), 2)))
    env.close()
    assert calls == [(2, 3)] * NUM_STEPS


class Exploding(gym.Env):
    """Raises at its third step."""

    observation_space = gym.spaces.Box(-1, 1, (8,))
    action_space = gym.spaces.Box(-1, 1, (2,))

    def reset(self, seed=None, options=None):
        self.t = 0
        return np.zeros(8, np.float32), {}

    def step(self, action):
        self.t += 1
        if self.t == 3:
            raise RuntimeError("thruster exploded (test)")
        return np.zeros(8, np.float32), 0.0, False, False, {}


def _exploding():
    return Exploding()


def _within(seconds, fn):
    box = {}
    thread = threading.Thread(target=lambda: box.update(result=_catch(fn)), daemon=True)
    thread.start()
    thread.join(seconds)
    assert not thread.is_alive(), f"no answer within {seconds} s: the bridge hangs"
    return box["result"]


def _catch(fn):
    try:
        fn()
    except Exception as error:  # the error is what the test checks
        return error
    return None


@pytest.mark.parametrize("workers", [0, 1])
def test_an_env_that_raises_stops_training_with_its_message(workers):
    env = HostEnv(_exploding, 8, 2, MAX_EPISODE_STEPS, num_workers=workers)
    error = _within(120, lambda: jax.block_until_ready(jax.jit(_rollout(env, 2))(jax.random.PRNGKey(0))))
    assert error is not None and "thruster exploded (test)" in str(error)
    env.close()


def test_workers_step_like_the_local_pool_and_are_cleaned_up():
    local, pooled = EnvPool(make_gym_env), EnvPool(make_gym_env, num_workers=2)
    assert pooled._workers == []  # started by the first command, not by building the pool
    ids = local.allocate(4)
    assert (ids == pooled.allocate(4)).all()
    seeds = [3, 4, 5, 6]
    np.testing.assert_array_equal(local.reset(ids, seeds), pooled.reset(ids, seeds))
    actions = np.random.default_rng(0).uniform(-1, 1, (4, 2)).astype(np.float32)
    for a, b in zip(local.step(ids, actions), pooled.step(ids, actions)):
        np.testing.assert_array_equal(a, b)
    processes = [p for p, _ in pooled._workers]
    assert all(p.is_alive() for p in processes)
    processes[1].kill()
    processes[1].join()
    with pytest.raises(EnvError, match="died|did not answer"):
        pooled.step(ids, actions)
    # A pipe may still hold a late answer: the pool refuses to go on rather than misread it.
    with pytest.raises(EnvError, match="stopped after an earlier error"):
        pooled.step(ids, actions)
    pooled.close()
    local.close()
    assert not any(p.is_alive() for p in processes)
    unused = EnvPool(make_gym_env, num_workers=2)
    unused.close()
    with pytest.raises(EnvError, match="was closed"):  # a closed pool does not start new workers
        unused.reset(ids, seeds)


def test_released_instances_are_reused():
    pool = EnvPool(make_gym_env)
    first = pool.allocate(3)
    pool.release(first[1:])
    np.testing.assert_array_equal(pool.allocate(3), [1, 2, 3])
    pool.close()


@pytest.mark.slow
def test_make_train_on_a_host_env_sweeps_seeds_like_single_runs():
    import cosil_jax as cj
    from tests.conftest import TINY

    cfg = cj.load_config("configs/lunarlander_p/sac.yaml", dict(TINY, **{"env.kwargs": {"expert": "none"}}))
    train = cj.make_train(cfg)
    keys = jnp.stack([jax.random.PRNGKey(0), jax.random.PRNGKey(1)])
    swept = jax.device_get(jax.jit(jax.vmap(train))(keys).metrics)
    alone = jax.device_get(jax.jit(train)(keys[1]).metrics)
    assert np.isfinite(swept["train/critic_loss"]).all()
    alone.pop("train/sequence_rows")  # a sweep pays for the longest bucket any seed needs
    for name, values in alone.items():
        np.testing.assert_allclose(swept[name][1], values, rtol=2e-4, atol=2e-5, err_msg=name)
    # Returns are LunarLander's, not zeros: a random start loses fuel and crashes or drifts.
    assert (swept["eval/return"] != 0).all()
