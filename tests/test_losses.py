"""SAC and COSIL losses against a hand computation of docs/method.md#cosil on a tiny batch.

The networks are replaced by a stub with closed-form outputs (mean = w o, Q_i = c_i o + d_i a)
so that every term can be computed by hand in numpy from the formulas.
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

GAMMA, ALPHA = 0.9, 0.5


class StubNetworks(NamedTuple):
    """h_t = o_t; pi: mean = w h (pi_IL: w_il h), log_std fixed; Q_i = c_i h + d_i a."""

    action_size: int = 1
    discrete: bool = False
    has_il_head: bool = False

    def initial_carry(self, batch_shape):
        return jnp.zeros(batch_shape + (1,))

    def actor_hidden(self, params, prev_action, obs, carry, rows=None):
        return obs, carry

    def policy(self, params, hs, rows=None):
        return params["w"] * hs, jnp.full_like(hs, params["log_std"])

    def il_policy(self, params, hs, rows=None):
        return params["w_il"] * hs, jnp.full_like(hs, params["log_std"])

    def actor(self, params, prev_action, obs, carry, rows=None):
        return self.policy(params, obs), carry

    def critic_hidden(self, params, prev_action, obs, rows=None):
        return obs

    def q(self, params, hs, action, rows=None):
        return jnp.stack([params["c"][i] * hs[..., 0] + params["d"][i] * action[..., 0] for i in range(2)])


def _batch(expert=(0.5, -1.0, 1.0, 0.2)):
    # One episode of 3 transitions, terminal at the end, padded to 5 rows.
    obs = np.array([0.3, -0.6, 0.9, 0.4, 7.0], np.float32)[:, None, None]
    action = np.array([0.2, -0.7, 0.5, 9.0, 9.0], np.float32)[:, None, None]
    reward = np.array([-0.01, -0.01, 1.0, 5.0, 5.0], np.float32)[:, None]
    terminal = np.array([0, 0, 1, 0, 0], np.float32)[:, None]
    mu = np.array(list(expert) + [3.0], np.float32)[:, None, None]
    return Batch(obs=jnp.asarray(obs), state=jnp.zeros_like(jnp.asarray(obs)), action=jnp.asarray(action),
                 reward=jnp.asarray(reward), terminal=jnp.asarray(terminal), expert_action=jnp.asarray(mu),
                 length=jnp.array([3], jnp.int32))


PARAMS = {"w": 0.8, "w_il": -0.4, "log_std": -0.5, "c": [1.5, 1.2], "d": [0.7, -0.4]}
TARGET = {"c": [1.1, 1.4], "d": [0.6, 0.3]}


def _hand(algo, batch, key, dbar=1.0, target_entropy=-1.0, per_step=False, form="pre_tanh"):
    """docs/method.md#cosil in plain numpy for the stub networks: the critic loss, and the actor and
    alpha losses (their mean, or with per_step their terms for t < n). D is taken on the
    pre-tanh mean, or on tanh(mean) with form="squashed"."""
    o = np.asarray(batch.obs)[:, 0, 0].astype(np.float64)
    a = np.asarray(batch.action)[:, 0, 0]
    r, d = np.asarray(batch.reward)[:, 0], np.asarray(batch.terminal)[:, 0]
    mu = np.asarray(batch.expert_action)[:, 0, 0]
    n = int(batch.length[0])
    key_pi, key_next = jax.random.split(key)
    eps_pi = np.asarray(jax.random.normal(key_pi, batch.obs.shape))[:, 0, 0]
    eps_next = np.asarray(jax.random.normal(key_next, batch.obs.shape))[:, 0, 0]
    mean, std = PARAMS["w"] * o, math.exp(PARAMS["log_std"])

    def sample(eps):
        u = mean + std * eps
        log_prob = -0.5 * eps**2 - PARAMS["log_std"] - 0.5 * math.log(2 * math.pi) - np.log(1 - np.tanh(u) ** 2)
        return np.tanh(u), log_prob

    a_pi, logp_pi = sample(eps_pi)
    a_next, logp_next = sample(eps_next)
    divergence = (mu - (mean if form == "pre_tanh" else np.tanh(mean))) ** 2
    c_pi, c_next = (divergence, divergence) if algo == "cosil" else (logp_pi, logp_next)
    c_bar = dbar if algo == "cosil" else -target_entropy

    def q(p, i, obs, act):
        return p["c"][i] * obs + p["d"][i] * act

    critic, actor, alpha = 0.0, [], []
    for t in range(n):
        v_next = min(q(TARGET, 0, o[t + 1], a_next[t + 1]), q(TARGET, 1, o[t + 1], a_next[t + 1]))
        y = r[t] + GAMMA * (1 - d[t]) * (v_next - ALPHA * c_next[t + 1])  # mu(s_{t+1}) here
        critic += sum((q(PARAMS, i, o[t], a[t]) - y) ** 2 for i in range(2)) / n
        actor.append(ALPHA * c_pi[t] - min(q(PARAMS, 0, o[t], a_pi[t]), q(PARAMS, 1, o[t], a_pi[t])))
        alpha.append(ALPHA * (c_bar - c_pi[t]))
    if per_step:
        return critic, np.array(actor), np.array(alpha)
    return critic, float(np.mean(actor)), float(np.mean(alpha))


def _loss(algo, form="pre_tanh"):
    cfg = AlgoConfig(name=algo, gamma=GAMMA, Dbar=1.0, divergence=form)
    return ALGORITHMS[algo].make_loss(StubNetworks(), cfg)


def _trainable():
    p = jax.tree.map(jnp.asarray, PARAMS)
    return Trainable(actor=p, critic=p, log_alpha=jnp.log(jnp.float32(ALPHA)))


@pytest.mark.parametrize("algo,form", [("cosil", "pre_tanh"), ("cosil", "squashed"), ("sac", "pre_tanh")])
def test_loss_values_match_hand_computation(algo, form):
    key, batch = jax.random.PRNGKey(7), _batch()
    loss = jax.jit(_loss(algo, form))
    total, metrics = loss(_trainable(), Targets(None, jax.tree.map(jnp.asarray, TARGET)), batch, key)
    critic, actor, alpha = _hand(algo, batch, key, form=form)
    assert float(metrics["critic_loss"]) == pytest.approx(critic, rel=1e-5)
    assert float(metrics["actor_loss"]) == pytest.approx(actor, rel=1e-5)
    assert float(total) == pytest.approx(critic + actor + alpha, rel=1e-5)


@pytest.mark.parametrize("algo", ["cosil", "sac"])
def test_alpha_gradient_sign(algo):
    # dL/dlog(alpha) = alpha (cbar - c): negative (alpha grows) while c is above its target.
    key, batch = jax.random.PRNGKey(7), _batch()
    loss = _loss(algo)
    grads = jax.grad(lambda tr: loss(tr, Targets(None, jax.tree.map(jnp.asarray, TARGET)), batch, key)[0])(_trainable())
    _, _, alpha_term = _hand(algo, batch, key)
    assert float(grads.log_alpha) == pytest.approx(alpha_term, rel=1e-5)


def test_cosil_target_uses_next_state_expert():
    # With one transition, the critic target is y_0 = r_0 + gamma (Qbar(h_1, a') - alpha D(mu(s_1), pi(h_1))):
    # mu(s_0) must not move the critic loss, mu(s_1) must (the reference's off-by-one defect).
    loss = jax.jit(_loss("cosil"))
    key, target = jax.random.PRNGKey(1), Targets(None, jax.tree.map(jnp.asarray, TARGET))

    def critic(mu0, mu1):
        b = _batch(expert=(mu0, mu1, 0.0, 0.0))._replace(length=jnp.array([1], jnp.int32),
                                                       terminal=jnp.zeros((5, 1)))
        return float(loss(_trainable(), target, b, key)[1]["critic_loss"])

    assert critic(0.9, -0.5) == critic(-0.9, -0.5)
    assert critic(0.9, -0.5) != pytest.approx(critic(0.9, 0.8), rel=1e-3)


def test_cosil_target_penalises_divergence():
    # The imitation bonus enters the target as -alpha D: a next-step expert further from
    # the policy lowers y, which shows as the fitted Q values exceeding y (positive dL/dQ).
    loss = _loss("cosil")
    key, target = jax.random.PRNGKey(1), Targets(None, jax.tree.map(jnp.asarray, TARGET))
    mean_1 = PARAMS["w"] * -0.6  # D(mu, pi(h_1)) = (mu - mean_1)^2, pre-tanh

    def y_shift(mu1):
        b = _batch(expert=(0.0, mu1, 0.0, 0.0))._replace(length=jnp.array([1], jnp.int32))
        g = jax.grad(lambda tr: loss(tr, target, b, key)[1]["critic_loss"])(_trainable())
        return float(g.critic["c"][0])  # d/dc_1 of (Q_1 - y)^2 = 2 (Q_1 - y) o_0

    near, far = y_shift(mean_1), y_shift(mean_1 + 1.5)
    assert far > near  # y fell, so Q - y rose


def test_padding_and_padding_values_are_ignored():
    # Rows past the episode end (and their absurd values) must not enter any loss.
    key, target = jax.random.PRNGKey(2), Targets(None, jax.tree.map(jnp.asarray, TARGET))
    loss = jax.jit(_loss("sac"))
    b = _batch()
    poisoned = b._replace(obs=b.obs.at[4].set(1e6), reward=b.reward.at[3:].set(-1e6),
                          action=b.action.at[3:].set(1e3))
    m1, m2 = loss(_trainable(), target, b, key)[1], loss(_trainable(), target, poisoned, key)[1]
    for name in ("critic_loss", "actor_loss", "divergence"):
        assert float(m1[name]) == pytest.approx(float(m2[name]), rel=1e-6)
