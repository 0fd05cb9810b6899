"""One short run: COSIL must beat a random policy on Car-Flag, and gather information.

Under the authors' rule (green pays only after a visit to the blue zone) the expert
itself succeeds in half the episodes, so a policy that succeeds more often than 0.5 has
learned to look before it drives: imitation alone cannot get there.
"""
import jax
import jax.numpy as jnp
import pytest

import cosil_jax as cj

pytestmark = pytest.mark.slow

SMALL = {
    "network.rnn_size": 32, "network.head_sizes": [64, 64], "train.batch_size": 8,
    "train.total_env_steps": 2000, "train.eval_every": 500, "train.random_init_episodes": 2,
    "train.num_eval_episodes": 40,
}


EXPERT_SUCCESS = 0.5  # tests/test_car_flag.py: it drives straight to green


def random_policy(env, key, episodes=1000):
    """Success rate and return of uniform random actions, simulated directly."""
    def episode(k):
        k_reset, k_act = jax.random.split(k)

        def step(c, ka):
            s, alive, ret, success = c
            s = env.step(s, jax.random.uniform(ka, (1,), minval=-1.0, maxval=1.0))
            return (s, alive * (1 - s.done), ret + alive * s.reward, jnp.maximum(success, alive * s.info["success"])), None

        init = (env.reset(k_reset), 1.0, 0.0, 0.0)
        (_, _, ret, success), _ = jax.lax.scan(step, init, jax.random.split(k_act, env.max_episode_steps))
        return ret, success

    ret, success = jax.jit(jax.vmap(episode))(jax.random.split(key, episodes))
    return float(success.mean()), float(ret.mean())


# The claims are about many seeds together: one seed's outcome is close to a coin toss
# (it learns to look first, or not at all), and the same seeds give other numbers on
# another CPU model or release, since training amplifies float differences. 16 seeds of
# this config (keys of PRNGKey(12345), 2026-12-21, AMD EPYC; docs/performance.md, "The
# learning test"): success over the last three evaluations 0.45 on average (random
# actions: 0.078), per seed from 0.00 (5 seeds) to 1.00; return -0.68 (random: -1.57);
# final D 0.27 +- 0.13; 7 of 16 seeds above 0.7 at one of those points. Drawing 12 of
# those 16 seeds with replacement 200,000 times, the bounds below fail together in 0.2%
# of draws; the mean over 3 seeds with the 0.25 margin used before failed alone in 30%.
SEEDS = 12


def test_cosil_beats_random_on_car_flag(car_flag):
    random_success, random_return = random_policy(car_flag, jax.random.PRNGKey(1))
    assert random_success < 0.3  # a random walk rarely reaches a flag, and half of those are red
    cfg = cj.load_config("configs/car_flag/cosil.yaml", SMALL)
    keys = jax.random.split(jax.random.PRNGKey(0), SEEDS)
    out = jax.device_get(jax.jit(jax.vmap(cj.make_train(cfg)))(keys))
    # COSIL's evaluations oscillate from one point to the next: the last three of each seed.
    success, returns = out.metrics["eval/success"][:, 1:], out.metrics["eval/return"][:, 1:]
    assert success.mean() >= random_success + 0.05, (success, random_success)
    assert returns.mean() >= random_return + 0.3, (returns, random_return)
    assert success.max() > EXPERT_SUCCESS + 0.2, success  # some seed looks first, as the expert cannot
    # The imitation term did its job: D fell well below its value for an untrained policy (~1).
    assert out.metrics["train/divergence"][:, -1].mean() < 0.6
