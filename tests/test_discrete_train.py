"""The training loop on a discrete MJX domain: one-hot data into the buffer, learning signal."""
import math

import jax
import numpy as np
import pytest

import cosil_jax as cj
from cosil_jax.nets import exploration
from cosil_jax.nets.networks import networks_for_env
from cosil_jax.training import rollout

from .conftest import TINY


def test_collection_stores_one_hot_actions_and_expert_actions():
    cfg = cj.load_config("configs/bumps_1d/cosil.yaml", TINY)
    env = cj.make_env("bumps_1d")
    networks = networks_for_env(cfg.network, env)
    params = networks.init(jax.random.PRNGKey(0))["actor"]

    @jax.jit
    def collect(key):
        c = rollout.init_collector(env, networks, key, 2, 4)
        expert0 = c.env_state.info["expert_action"]
        sample = lambda k, out, expert, steps: exploration.sample(networks, cfg.algo, k, out, expert, 0.0)  # noqa: E731
        # DAgger at the start of a run (beta = 1): the expert acts in every env.
        dagger = lambda k, out, expert, steps: exploration.dagger(networks, cfg.algo, k, out, expert, 0.0)  # noqa: E731
        led = rollout.collect_step(env, networks, params, c, key, False, dagger)
        return rollout.collect_step(env, networks, params, c, key, False, sample), expert0, led

    c, expert0, led = jax.device_get(collect(jax.random.PRNGKey(1)))
    np.testing.assert_array_equal(np.argmax(led.buffer.action[:2, 0], -1), expert0)
    actions, experts = c.buffer.action[:2, 0], c.buffer.expert_action[:2, 0]
    np.testing.assert_array_equal(actions.sum(-1), [1.0, 1.0])  # one-hot rows
    np.testing.assert_array_equal(np.argmax(experts, -1), expert0)
    # The env received the index that the buffer stores: it is the env's last action
    # (a hard first action is made soft by the env, so compare through that rule).
    np.testing.assert_array_equal(np.argmax(actions, -1) & ~1, c.env_state.info["last_action"] & ~1)


@pytest.mark.slow
def test_discrete_cosil_trains_and_pulls_the_policy_toward_the_expert():
    cfg = cj.load_config("configs/bumps_1d/cosil.yaml", dict(TINY, **{"train.total_env_steps": 640}))
    out = jax.device_get(jax.jit(cj.make_train(cfg))(jax.random.PRNGKey(0)))
    m = out.metrics
    assert all(np.all(np.isfinite(v)) for v in m.values())
    # A freshly initialised categorical policy is near uniform: D = -log pi(mu) ~ log 4.
    # Imitating the expert through alpha D must bring it clearly below that.
    assert m["train/divergence"][-1] < math.log(4) - 0.2
    assert np.all((m["eval/success"] >= 0) & (m["eval/success"] <= 1))
