"""Discrete SAC and COSIL (docs/method.md#cosil, appendix D.2) against a hand computation on a tiny batch.

Stub networks: logits_k = w_k o, Q_i(h)_k = c_i o + d_ik. The batch carries one-hot
actions and one-hot expert actions, as the buffer stores them for discrete envs.
"""
import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cosil_jax.algorithms.actor_critic import Targets, Trainable
from cosil_jax.algorithms.registry import ALGORITHMS
from cosil_jax.core.batch import Batch
from cosil_jax.core.config import AlgoConfig

GAMMA, ALPHA, A = 0.9, 0.5, 3
PARAMS = {"w": [0.8, -0.3, 0.1], "w_il": [-0.5, 0.9, 0.2], "c": [1.5, 1.2], "d": [[0.7, -0.4, 0.2], [0.1, 0.5, -0.6]]}
TARGET = {"w": [0.0, 0.0, 0.0], "c": [1.1, 1.4], "d": [[0.6, 0.3, -0.2], [0.0, 0.4, 0.9]]}


class StubNetworks(NamedTuple):
    """h_t = o_t; logits = w h (pi_IL: w_il h); Q_i(h) = c_i h + d_i over the actions."""

    action_size: int = A
    discrete: bool = True
    has_il_head: bool = False

    def initial_carry(self, batch_shape):
        return jnp.zeros(batch_shape + (1,))

    def actor_hidden(self, params, prev_action, obs, carry, rows=None):
        return obs, carry

    def policy(self, params, hs, rows=None):
        return hs * jnp.asarray(params["w"])

    def il_policy(self, params, hs, rows=None):
        return hs * jnp.asarray(params["w_il"])

    def actor(self, params, prev_action, obs, carry, rows=None):
        return self.policy(params, obs), carry

    def critic_hidden(self, params, prev_action, obs, rows=None):
        return obs

    def q_all(self, params, hs, rows=None):
        return jnp.stack([params["c"][i] * hs + jnp.asarray(params["d"])[i] for i in range(2)])

    def q(self, params, hs, action, rows=None):
        return jnp.sum(self.q_all(params, hs) * action, -1)


def _batch(expert=(0, 2, 1, 1)):
    # One episode of 3 transitions, terminal at the end, padded to 5 rows.
    obs = np.array([0.3, -0.6, 0.9, 0.4, 7.0], np.float32)[:, None, None]
    actions = [2, 0, 1, 1, 1]
    reward = np.array([0.0, 0.0, 1.0, 5.0, 5.0], np.float32)[:, None]
    terminal = np.array([0, 0, 1, 0, 0], np.float32)[:, None]
    one_hot = lambda idx: jnp.asarray(np.eye(A, dtype=np.float32)[list(idx)])[:, None, :]  # noqa: E731
    return Batch(obs=jnp.asarray(obs), state=jnp.zeros_like(jnp.asarray(obs)), action=one_hot(actions),
                 reward=jnp.asarray(reward), terminal=jnp.asarray(terminal),
                 expert_action=one_hot(list(expert) + [0]), length=jnp.array([3], jnp.int32))


def _hand(algo, batch, dbar=0.4, ratio=0.7):
    """Appendix D.2 (COSIL) and SAC-discrete in numpy."""
    o = np.asarray(batch.obs)[:, 0, 0].astype(np.float64)
    a = np.argmax(np.asarray(batch.action)[:, 0], -1)
    mu = np.argmax(np.asarray(batch.expert_action)[:, 0], -1)
    r, d = np.asarray(batch.reward)[:, 0], np.asarray(batch.terminal)[:, 0]
    n = int(batch.length[0])

    def pi(t):
        z = o[t] * np.array(PARAMS["w"])
        z = z - z.max()
        return np.exp(z) / np.exp(z).sum()

    def q(p, i, t):
        return p["c"][i] * o[t] + np.array(p["d"][i])

    def c(t):
        p = pi(t)
        return -np.log(p[mu[t]]) if algo == "cosil" else float(np.sum(p * np.log(p)))

    c_bar = dbar if algo == "cosil" else -ratio * math.log(A)
    critic = actor = alpha = 0.0
    for t in range(n):
        p1 = pi(t + 1)
        if algo == "cosil":  # y = r + gamma pi'^T (min Qbar' + alpha mu'^T log pi')
            inner = np.minimum(q(TARGET, 0, t + 1), q(TARGET, 1, t + 1)) + ALPHA * np.log(p1[mu[t + 1]])
        else:
            inner = np.minimum(q(TARGET, 0, t + 1), q(TARGET, 1, t + 1)) - ALPHA * np.log(p1)
        y = r[t] + GAMMA * (1 - d[t]) * float(p1 @ inner)
        critic += sum((q(PARAMS, i, t)[a[t]] - y) ** 2 for i in range(2)) / n
        actor += (float(pi(t) @ -np.minimum(q(PARAMS, 0, t), q(PARAMS, 1, t))) + ALPHA * c(t)) / n
        alpha += ALPHA * (c_bar - c(t)) / n
    return critic, actor, alpha


def _loss(algo):
    cfg = AlgoConfig(name=algo, gamma=GAMMA, Dbar=0.4, target_entropy_ratio=0.7)
    return ALGORITHMS[algo].make_loss(StubNetworks(), cfg)


def _trainable():
    p = jax.tree.map(jnp.asarray, PARAMS)
    return Trainable(actor=p, critic=p, log_alpha=jnp.log(jnp.float32(ALPHA)))


@pytest.mark.parametrize("algo", ["cosil", "sac"])
def test_discrete_loss_values_match_hand_computation(algo):
    key, batch = jax.random.PRNGKey(3), _batch()
    total, metrics = jax.jit(_loss(algo))(_trainable(), Targets(None, jax.tree.map(jnp.asarray, TARGET)), batch, key)
    critic, actor, alpha = _hand(algo, batch)
    assert float(metrics["critic_loss"]) == pytest.approx(critic, rel=1e-5)
    assert float(metrics["actor_loss"]) == pytest.approx(actor, rel=1e-5)
    assert float(total) == pytest.approx(critic + actor + alpha, rel=1e-5)


@pytest.mark.parametrize("algo", ["cosil", "sac"])
def test_discrete_alpha_gradient_sign(algo):
    key, batch = jax.random.PRNGKey(3), _batch()
    loss = _loss(algo)
    grads = jax.grad(lambda tr: loss(tr, Targets(None, jax.tree.map(jnp.asarray, TARGET)), batch, key)[0])(_trainable())
    assert float(grads.log_alpha) == pytest.approx(_hand(algo, batch)[2], rel=1e-5)


def test_discrete_cosil_target_uses_next_state_expert():
    # One transition: y_0 depends on mu(s_1), never on mu(s_0).
    loss = jax.jit(_loss("cosil"))
    key, target = jax.random.PRNGKey(1), Targets(None, jax.tree.map(jnp.asarray, TARGET))

    def critic(mu0, mu1):
        b = _batch(expert=(mu0, mu1, 0, 0))._replace(length=jnp.array([1], jnp.int32), terminal=jnp.zeros((5, 1)))
        return float(loss(_trainable(), target, b, key)[1]["critic_loss"])

    assert critic(0, 1) == critic(2, 1)
    assert critic(0, 1) != pytest.approx(critic(0, 2), rel=1e-4)


def test_discrete_actor_is_pulled_toward_the_expert():
    # The alpha D term of the actor loss: its gradient raises the logit of mu(s).
    loss = _loss("cosil")
    batch = _batch(expert=(1, 1, 1, 1))
    target = Targets(None, jax.tree.map(jnp.asarray, TARGET))
    with_d = jax.grad(lambda tr: loss(tr, target, batch, jax.random.PRNGKey(0))[1]["actor_loss"])(_trainable())
    without = jax.grad(lambda tr: _loss("cosil")(tr._replace(log_alpha=jnp.float32(-30.0)), target, batch,
                                                  jax.random.PRNGKey(0))[1]["actor_loss"])(_trainable())
    # d/dw_1 of alpha * mean_t(-log pi_1(o_t)): with o = (0.3, -0.6, 0.9) the sum over t of
    # o_t (pi_1 - 1) is negative, so the imitation term lowers dL/dw_1 relative to pure RL.
    assert float(with_d.actor["w"][1]) < float(without.actor["w"][1])
