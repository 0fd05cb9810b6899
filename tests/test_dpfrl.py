"""DPFRL: the particle belief's filter, its departures from the authors' code, A2C's
n-step returns, and the loop (cosil_jax/nets/particle_belief.py, cosil_jax/algorithms/a2c.py,
cosil_jax/training/dpfrl.py).
The tests that compile the filter over sequences or the loop are in the slow tier: the
fast tier's ten minutes have no room for them."""
import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import cosil_jax as cj
from cosil_jax.algorithms.a2c import make_a2c_loss, n_step_returns
from cosil_jax.algorithms.actor_critic import Trainable
from cosil_jax.algorithms.registry import get_algorithm
from cosil_jax.core.config import NetworkConfig
from cosil_jax.nets.particle_belief import ParticleBelief, filter_step, make_belief_networks, soft_resample
from cosil_jax import cli
from cosil_jax.training import dpfrl
from tests.conftest import assert_rows_close, stop_and_continue

SMALL = NetworkConfig(rnn_size=8, particles=4, mgf_features=6)
OBS, ACTIONS = 3, 2


def _networks(config=SMALL, discrete=False):
    networks = make_belief_networks(config, OBS, ACTIONS, discrete)
    return networks, networks.init(jax.random.PRNGKey(0))["actor"]


def _sequence(t=6, b=3, seed=1):
    k1, k2 = jax.random.split(jax.random.PRNGKey(seed))
    return jax.random.normal(k1, (t, b, ACTIONS)), jax.random.normal(k2, (t, b, OBS))


@pytest.mark.slow
def test_log_weights_are_normalised_after_every_step_and_resampling():
    networks, params = _networks()
    prev, obs = _sequence()
    p = networks.initial_carry((3,))
    x = networks.belief.apply(params["belief"], prev, obs, method=ParticleBelief.embed)
    for t, key in enumerate(jax.random.split(jax.random.PRNGKey(2), 6)):
        p, _ = filter_step(networks.belief, params["belief"], p, x[t], key, 0.9)
        np.testing.assert_allclose(jax.nn.logsumexp(p.log_w, axis=-1), 0.0, atol=1e-5)
        assert not np.allclose(p.log_w, -math.log(4))  # the weights did move
    _, resampled = soft_resample(jax.random.PRNGKey(3), p.log_w, 0.5)
    np.testing.assert_allclose(jax.nn.logsumexp(resampled, axis=-1), 0.0, atol=1e-5)


def test_soft_resampling_weights_by_hand_and_alpha_1_gives_uniform_weights():
    log_w = jnp.log(jnp.array([[0.7, 0.2, 0.1, 0.0 + 1e-9]]))
    index, new = soft_resample(jax.random.PRNGKey(4), log_w, 0.5)
    w, q = np.exp(np.asarray(log_w))[0], 0.5 * np.exp(np.asarray(log_w))[0] + 0.5 / 4
    want = (w / q)[np.asarray(index)[0]]
    np.testing.assert_allclose(np.exp(new)[0], want / want.sum(), rtol=1e-5)
    _, plain = soft_resample(jax.random.PRNGKey(4), log_w, 1.0)
    np.testing.assert_array_equal(np.exp(plain), np.full((1, 4), 0.25, np.float32))
    # Drawn from q, not from w: with alpha 0 every particle is as likely.
    index, _ = soft_resample(jax.random.PRNGKey(5), jnp.tile(log_w, (2000, 1)), 1e-6)
    counts = np.bincount(np.asarray(index).ravel(), minlength=4) / index.size
    np.testing.assert_allclose(counts, 0.25, atol=0.02)


@pytest.mark.slow
def test_one_particle_without_noise_is_the_hand_written_recurrence():
    networks, params = _networks(dataclasses.replace(SMALL, particles=1))
    prev, obs = _sequence(t=4, b=2)
    keys = jax.random.split(jax.random.PRNGKey(6), 4)
    beliefs, _ = networks.beliefs(params, prev, obs, networks.initial_carry((2,)), keys, noise=False)
    v = jax.tree.map(np.asarray, params["belief"]["params"])

    def dense(layer, x):
        return x @ layer["kernel"] + layer.get("bias", 0.0)

    def layer_norm(layer, x):
        mu, var = x.mean(-1, keepdims=True), x.var(-1, keepdims=True)
        return (x - mu) / np.sqrt(var + 1e-6) * layer["scale"] + layer["bias"]

    relu = lambda x: np.maximum(x, 0.0)  # noqa: E731
    sigmoid = lambda x: 1 / (1 + np.exp(-x))  # noqa: E731
    h = np.zeros((2, 8))
    for t in range(4):
        f = relu(dense(v["obs_embed"]["Dense_1"], relu(dense(v["obs_embed"]["Dense_0"], np.asarray(obs[t])))))
        x = np.concatenate([relu(dense(v["action_embed"], np.asarray(prev[t]))), f], -1)
        z, r = np.split(sigmoid(dense(v["gates"], np.concatenate([h, x], -1))), 2, -1)
        m, _ = np.split(dense(v["candidate"], np.concatenate([r * h, x], -1)), 2, -1)
        h = (1 - z) * relu(layer_norm(v["candidate_norm"], m)) + z * h
        moments = relu(layer_norm(v["mgf_norm"], h @ v["mgf"]["kernel"]))  # the one weight is 1
        b = relu(dense(v["merge"], np.concatenate([h, moments], -1)))
        np.testing.assert_allclose(beliefs[t], b, rtol=2e-4, atol=2e-5)


@pytest.mark.slow
def test_an_episode_start_gives_fresh_particles_and_no_gradient_to_the_past():
    networks, params = _networks()
    prev, obs = _sequence(t=6, b=2)
    keys = jax.random.split(jax.random.PRNGKey(7), 6)
    resets = jnp.zeros((6, 2), bool).at[3].set(True)
    start = networks.initial_carry((2,))
    beliefs, _ = networks.beliefs(params, prev, obs, start, keys, resets)
    other, _ = networks.beliefs(params, prev, obs.at[:3].set(-obs[:3]), start, keys, resets)  # another past
    fresh, _ = networks.beliefs(params, prev[3:], obs[3:], start, keys[3:])
    np.testing.assert_allclose(beliefs[3:], fresh, atol=1e-6)
    np.testing.assert_allclose(beliefs[3:], other[3:], atol=1e-6)
    assert not np.allclose(beliefs[:3], other[:3])
    grad = jax.grad(lambda o: jnp.sum(networks.beliefs(params, prev, o, start, keys, resets)[0][3:]))(obs)
    assert np.all(grad[:3] == 0) and np.any(grad[3:] != 0)


@pytest.mark.slow
def test_one_envs_belief_does_not_depend_on_the_others():
    # The departure from the authors' code: a LayerNorm per env, not a BatchNorm over envs.
    networks, params = _networks()
    prev, obs = _sequence(t=5, b=3)
    keys = jax.random.split(jax.random.PRNGKey(8), 5)
    start = networks.initial_carry((3,))
    beliefs, _ = networks.beliefs(params, prev, obs, start, keys)
    changed, _ = networks.beliefs(params, prev, obs.at[:, 1:].multiply(3.0), start, keys)
    np.testing.assert_allclose(beliefs[:, 0], changed[:, 0], atol=1e-6)
    assert not np.allclose(beliefs[:, 1], changed[:, 1])


def test_the_observation_weighs_the_particles_beyond_their_states():
    # The other departure: f mixes h' and x non-linearly, so x changes the relative
    # weights of particles with the same h'; a linear f's x term would cancel.
    networks, params = _networks()
    h = jax.random.normal(jax.random.PRNGKey(9), (1, 4, 8))
    x = networks.belief.apply(params["belief"], *(a[0] for a in _sequence(t=1, b=1)), method=ParticleBelief.embed)
    logits = [jax.nn.log_softmax(networks.belief.apply(params["belief"], h, x * s, method=ParticleBelief.weigh))
              for s in (1.0, -2.0)]
    assert float(jnp.max(jnp.abs(logits[0] - logits[1]))) > 1e-3


def test_n_step_returns_by_hand():
    gamma = 0.5
    # One env, 5 steps: a terminal at step 1, a truncation at step 3, the rollout ends at 4.
    reward = jnp.array([1.0, 2.0, 3.0, 4.0, 5.0])[:, None]
    terminal = jnp.array([0, 1, 0, 0, 0.0])[:, None]
    done = jnp.array([0, 1, 0, 1, 0.0])[:, None]
    next_value = jnp.array([9.0, 9.0, 9.0, 10.0, 20.0])[:, None]
    got = n_step_returns(reward, terminal, done, next_value, gamma)[:, 0]
    r4 = 5 + 0.5 * 20  # bootstrapped where the rollout ends
    r3 = 4 + 0.5 * 10  # truncated: from V of its last observation
    r2 = 3 + 0.5 * r3
    r1 = 2.0  # terminal
    r0 = 1 + 0.5 * r1
    np.testing.assert_allclose(got, [r0, r1, r2, r3, r4])


TINY_DPFRL = {"network.rnn_size": 8, "network.particles": 4, "network.mgf_features": 8,
              "train.total_env_steps": 320, "train.eval_every": 160, "train.num_envs": 4,
              "train.steps_per_iteration": 5, "train.num_eval_episodes": 4}


@pytest.fixture(scope="module")
def tiny():
    cfg = cj.load_config("configs/car_flag/dpfrl.yaml", TINY_DPFRL)
    return cfg, jax.jit(cj.make_train(cfg))


@pytest.mark.slow
def test_the_training_pass_recomputes_the_collecting_beliefs():
    cfg = cj.load_config("configs/car_flag/dpfrl.yaml", TINY_DPFRL)
    env = cj.make_env("car_flag")
    networks = make_belief_networks(cfg.network, env.observation_size, env.action_size, env.discrete)
    learner = dpfrl.make_learner(networks, cfg, get_algorithm("dpfrl"))
    state = learner.init(jax.random.PRNGKey(0))
    collector = dpfrl.init_collector(env, networks, jax.random.PRNGKey(1), 4)
    collect = jax.jit(lambda s, c, k: dpfrl.collect(env, networks, s.actor, c, k, 40))
    collector, _ = collect(state, collector, jax.random.PRNGKey(2))  # so that the next rollout starts mid-episode
    _, steps = collect(state, collector, jax.random.PRNGKey(3))
    assert not steps.first[0].all()  # carried over from the first rollout
    _, metrics = jax.jit(make_a2c_loss(networks, cfg.algo))(Trainable(state.actor, state.critic, state.log_alpha),
                                                            steps)
    # Same params, same keys, the particles the envs began with: the values as collected.
    np.testing.assert_allclose(float(metrics["value"]), float(np.mean(steps.value)), rtol=1e-5, atol=1e-6)
    # Within an episode, the bootstrap of a step is the next step's value (same noise).
    inside = np.asarray(1 - steps.done[:-1], bool)
    np.testing.assert_allclose(np.asarray(steps.next_value[:-1])[inside], np.asarray(steps.value[1:])[inside],
                               rtol=1e-5, atol=1e-6)


@pytest.mark.slow
def test_a_tiny_run_records_a2c_terms_and_the_same_key_gives_the_same_run(tiny):
    cfg, train = tiny
    out = jax.device_get(train(jax.random.PRNGKey(3)))
    for name in ("eval/return", "eval/success", "train/policy_loss", "train/value_loss", "train/entropy"):
        assert out.metrics[name].shape == (2,) and np.isfinite(out.metrics[name]).all()
    np.testing.assert_array_equal(out.metrics["env_steps"], [160, 320])
    again = jax.device_get(train(jax.random.PRNGKey(3)))
    for a, b in zip(jax.tree.leaves(out), jax.tree.leaves(again)):
        np.testing.assert_array_equal(a, b)


@pytest.mark.slow
def test_vmapped_seeds_equal_seeds_one_by_one(tiny):
    cfg, train = tiny
    keys = jnp.stack([jax.random.PRNGKey(3), jax.random.PRNGKey(5)])
    swept = jax.device_get(jax.jit(jax.vmap(cj.make_train(cfg)))(keys))
    for i, key in enumerate(keys):
        alone = jax.device_get(train(key))
        for a, b in zip(jax.tree.leaves(swept), jax.tree.leaves(alone)):
            np.testing.assert_allclose(a[i], b, rtol=2e-4, atol=6e-5)


@pytest.mark.slow
def test_cosil_compare_trains_dpfrl_and_continues_it_where_it_stopped(tmp_path, monkeypatch, capsys):
    """Two vmapped seeds, three evaluations, through `cosil compare`: stopped by Ctrl-C in
    the second evaluation, the same command continues the run, and its rows are those of
    an uninterrupted `cosil train`."""
    sets = [f"--set={k}={v}" for k, v in {**TINY_DPFRL, "train.total_env_steps": 480}.items()]
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    assert cli.main(["train", "configs/car_flag/dpfrl.yaml", "--seeds", "2", "--no-progress", *sets,
                     "--out", str(whole)]) == 0
    command = ["compare", "car_flag", "--algos", "dpfrl", "--seeds", "2", "--no-progress", *sets, "--out", str(cut)]
    stop_and_continue(command, "dpfrl", monkeypatch, capsys)
    for seed in (0, 1):
        assert_rows_close(whole / f"seed_{seed}" / "metrics.csv", cut / "dpfrl" / f"seed_{seed}" / "metrics.csv")
    assert (cut / "comparison.md").is_file()


def test_every_domain_has_a_dpfrl_config_with_the_authors_settings():
    from pathlib import Path

    for domain in sorted(p.name for p in Path("configs").iterdir() if p.is_dir()):
        cfg = cj.load_config(f"configs/{domain}/dpfrl.yaml")
        n, a, t = cfg.network, cfg.algo, cfg.train
        assert (n.particles, n.rnn_size, n.mgf_features, n.resample_alpha) == (30, 128, 256, 0.9), domain
        assert (a.gamma, a.actor_lr, a.max_grad_norm, a.entropy_coef) == (0.99, 3e-4, 0.5, 0.01), domain
        assert (t.num_envs, t.steps_per_iteration) == (16, 5), domain
        assert t.total_env_steps == cj.load_config(f"configs/{domain}/ppo.yaml").train.total_env_steps, domain
