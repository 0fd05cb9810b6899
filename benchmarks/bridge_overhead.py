"""Steps/s of LunarLander through the host bridge versus stepping the gymnasium envs
directly in a Python loop (random actions, resets in place), at a few env counts and
worker-process counts.

    python benchmarks/bridge_overhead.py
"""
import time

import jax
import numpy as np

from cosil_jax.envs.bridge import HostEnv
from envs_py.lunar_lander import MAX_EPISODE_STEPS, make_gym_env

STEPS = 400


def direct(num_envs: int) -> float:
    envs = [make_gym_env() for _ in range(num_envs)]
    for i, env in enumerate(envs):
        env.reset(seed=i)
    rng = np.random.default_rng(0)
    start = time.perf_counter()
    for _ in range(STEPS):
        actions = rng.uniform(-1, 1, (num_envs, 2)).astype(np.float32)
        for i, env in enumerate(envs):
            _, _, terminated, truncated, _ = env.step(actions[i])
            if terminated or truncated:
                env.reset()
    seconds = time.perf_counter() - start
    for env in envs:
        env.close()
    return num_envs * STEPS / seconds


def bridged(num_envs: int, workers: int) -> float:
    env = HostEnv(make_gym_env, 8, 2, MAX_EPISODE_STEPS, num_workers=workers)

    def run(key):
        state = jax.vmap(env.reset)(jax.random.split(key, num_envs))

        def body(s, k):
            s = jax.vmap(env.step)(s, jax.random.uniform(k, (num_envs, 2), minval=-1, maxval=1))
            return jax.vmap(env.reset_if)(s.done > 0, s, jax.random.split(k, num_envs)), None

        return jax.lax.scan(body, state, jax.random.split(key, STEPS))[0].obs

    run = jax.jit(run)
    jax.block_until_ready(run(jax.random.PRNGKey(0)))
    start = time.perf_counter()
    jax.block_until_ready(run(jax.random.PRNGKey(1)))
    seconds = time.perf_counter() - start
    env.close()
    return num_envs * STEPS / seconds


def main():
    print("| envs | direct Python loop (steps/s) | bridge, in process | bridge, 2 workers |")
    print("| --- | --- | --- | --- |")
    for n in (1, 16, 64):
        d, b0, b2 = direct(n), bridged(n, 0), bridged(n, 2)
        print(f"| {n} | {d:.0f} | {b0:.0f} ({b0 / d:.2f}x) | {b2:.0f} ({b2 / d:.2f}x) |")


if __name__ == "__main__":
    main()
