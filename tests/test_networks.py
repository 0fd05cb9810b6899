"""Networks: acting step by step must see the same history as training on the sequence."""
import dataclasses
import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import cosil_jax as cj
from cosil_jax.algorithms.actor_critic import previous_actions
from cosil_jax.nets.exploration import policy_mode
from cosil_jax.nets.networks import make_networks
from cosil_jax.training.rollout import ActorState, policy_step


@pytest.mark.parametrize("rnn", ["gru", "lstm", "none"])
def test_stepwise_policy_equals_sequence_pass(rnn):
    cfg = cj.load_config("configs/car_flag/cosil.yaml", {"network.rnn": rnn, "network.rnn_size": 8,
                                                        "network.head_sizes": [8]})
    networks = make_networks(cfg.network, obs_size=3, action_size=1)
    params = networks.init(jax.random.PRNGKey(0))
    steps, envs = 6, 2
    obs = jax.random.normal(jax.random.PRNGKey(1), (steps, envs, 3))
    # Acting: deterministic actions, each fed back as the next step's previous action.
    actor = ActorState(networks.initial_carry((envs,)), jnp.zeros((envs, 1)))
    actions = []
    for t in range(steps):
        a, actor = policy_step(networks, params["actor"], actor, obs[t], lambda out: policy_mode(networks, out))
        actions.append(a)
    actions = jnp.stack(actions)
    # Training: one pass over the stored sequence with the shifted actions as input.
    (mean, _), _ = networks.actor(params["actor"], previous_actions(actions), obs, networks.initial_carry((envs,)))
    np.testing.assert_allclose(jnp.tanh(mean), actions, atol=1e-6)
    # Q heads: twin values per step.
    hs = networks.critic_hidden(params["critic"], previous_actions(actions), obs)
    q = networks.q(params["critic"], hs, actions)
    assert q.shape == (2, steps, envs) and not np.allclose(q[0], q[1])


def test_reference_sizes():
    cfg = cj.load_config("configs/car_flag/cosil.yaml")
    networks = make_networks(cfg.network, obs_size=3, action_size=1)
    params = networks.init(jax.random.PRNGKey(0))
    enc = params["actor"]["encoder"]["params"]
    assert enc["obs_embed"]["kernel"].shape == (3, 32)
    assert enc["action_embed"]["kernel"].shape == (1, 8)
    assert enc["core"]["input"]["kernel"].shape == (40, 384)  # GRU(128) on (8 + 32) inputs
    assert enc["core"]["hidden_kernel"].shape == (128, 384)
    head = params["critic"]["head"]["params"]["q1"]
    assert [head[f"Dense_{i}"]["kernel"].shape for i in range(3)] == [(129, 128), (128, 128), (128, 1)]
    # Separate recurrent encoders for actor and critic.
    assert not np.allclose(enc["core"]["hidden_kernel"], params["critic"]["encoder"]["params"]["core"]["hidden_kernel"])


def test_memoryless_encoder_sees_only_the_current_observation():
    # network.rnn: none (Markovian SAC, state experts): the output at step t is a function
    # of o_t alone; earlier observations and previous actions do not reach it.
    cfg = cj.load_config("configs/car_flag/cosil.yaml", {"network.rnn": "none", "network.rnn_size": 8,
                                                        "network.head_sizes": [8]})
    networks = make_networks(cfg.network, obs_size=3, action_size=1)
    params = networks.init(jax.random.PRNGKey(0))["actor"]
    obs = jax.random.normal(jax.random.PRNGKey(1), (5, 2, 3))
    actions = jax.random.normal(jax.random.PRNGKey(2), (5, 2, 1))
    (mean, _), _ = networks.actor(params, actions, obs, networks.initial_carry((2,)))
    shuffled = obs.at[:4].set(obs[:4][::-1])
    (mean2, _), _ = networks.actor(params, actions * 3, shuffled, networks.initial_carry((2,)))
    np.testing.assert_allclose(mean[4], mean2[4], rtol=1e-6)
    assert not np.allclose(mean[0], mean2[0])


@pytest.mark.parametrize("shape", [(128, 384), (128, 512), (384, 128), (32, 32)])
def test_orthogonal_init_without_lapack(shape):
    from cosil_jax.nets.networks import orthogonal

    w = np.asarray(orthogonal(jax.random.PRNGKey(0), shape), np.float64)
    gram = w @ w.T if shape[0] <= shape[1] else w.T @ w
    np.testing.assert_allclose(gram, np.eye(min(shape)), atol=2e-5)
    assert not np.allclose(w, orthogonal(jax.random.PRNGKey(1), shape))


def test_vmapped_network_init_has_no_qr():
    # A batched LAPACK QR under vmap deadlocked XLA's thread pool (see networks.orthogonal).
    cfg = cj.load_config("configs/car_flag/cosil.yaml", {"network.rnn_size": 8, "network.head_sizes": [8]})
    for rnn in ("gru", "lstm"):
        networks = make_networks(dataclasses.replace(cfg.network, rnn=rnn), obs_size=3, action_size=1)
        jaxpr = str(jax.make_jaxpr(jax.vmap(networks.init))(jax.random.split(jax.random.PRNGKey(0), 4)))
        assert not re.search(r"= (qr|householder_product|geqrf|orgqr)\b", jaxpr)
