"""One short run: COSIL must beat a random policy on Car-Flag, and gather information.

Under the authors' rule (green pays only after a visit to the blue zone) the expert
itself succeeds in half the episodes, so a policy that succeeds more often than 0.5 has
learned to look before it drives: imitation alone cannot get there.
"""
import jax
import jax.numpy as jnp

import cosil_jax as cj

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


def test_cosil_beats_random_on_car_flag(car_flag):
    random_success, random_return = random_policy(car_flag, jax.random.PRNGKey(1))
    assert random_success < 0.3  # a random walk rarely reaches a flag, and half of those are red
    cfg = cj.load_config("configs/car_flag/cosil.yaml", SMALL)
    # COSIL's evaluations oscillate from one point to the next (docs/RESULTS.md), so the
    # claim is about three seeds and the last three evaluation points together.
    keys = jax.random.split(jax.random.PRNGKey(0), 3)
    out = jax.device_get(jax.jit(jax.vmap(cj.make_train(cfg)))(keys))
    success, returns = out.metrics["eval/success"][:, 1:], out.metrics["eval/return"][:, 1:]
    assert success.mean() >= random_success + 0.25, (success, random_success)
    assert returns.mean() >= random_return + 0.5, (returns, random_return)
    assert success[:, -1].max() > EXPERT_SUCCESS + 0.2, success  # one seed looks first
    # The imitation term did its job: D fell well below its value for an untrained policy (~1).
    assert out.metrics["train/divergence"][:, -1].mean() < 0.6
