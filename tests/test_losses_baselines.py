"""BC, DAgger, BC2SAC, BC+SAC, ADVISOR and TD3 losses against hand computations.

The stub networks and the tiny episode are those of the SAC/COSIL tests: h_t = o_t,
mean = w o (pi_IL: w_il o), Q_i = c_i o + d_i a; the SAC terms come from their numpy
reference, so each baseline is checked as its own formula over those terms.
"""
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cosil_jax.algorithms.actor_critic import Targets, Trainable
from cosil_jax.algorithms.registry import ALGORITHMS
from cosil_jax.core.config import AlgoConfig
from cosil_jax.nets import exploration
from tests import test_losses as cont
from tests import test_losses_discrete as disc

KEY = jax.random.PRNGKey(7)


def _run(algo, stub, params, progress=0.0, **cfg):
    loss = ALGORITHMS[algo].make_loss(stub, AlgoConfig(name=algo, gamma=cont.GAMMA, **cfg))
    trainable = Trainable(params, params, jnp.log(jnp.float32(cont.ALPHA)))
    targets = Targets(jax.tree.map(jnp.asarray, TARGET_ACTOR), jax.tree.map(jnp.asarray, cont.TARGET))
    value_and_grad = jax.value_and_grad(lambda tr: loss(tr, targets, batch_for(stub), KEY, progress), has_aux=True)
    (total, metrics), grads = jax.jit(value_and_grad)(trainable)
    return float(total), jax.tree.map(float, metrics), grads


def batch_for(stub):
    return disc._batch() if stub.discrete else cont._batch()


def _params(module):
    return jax.tree.map(jnp.asarray, module.PARAMS)


TARGET_ACTOR = {"w": 0.5, "w_il": 0.0, "log_std": -0.5}


def _obs_mu():
    b = cont._batch()
    n = int(b.length[0])
    return np.asarray(b.obs)[:n, 0, 0].astype(np.float64), np.asarray(b.expert_action)[:n, 0, 0]


FORMS = ["pre_tanh", "squashed"]


def _divergence(w, form):
    """Continuous D_t for t < n: (mu_t - w o_t)^2 pre-tanh, (mu_t - tanh(w o_t))^2 squashed."""
    o, mu = _obs_mu()
    mean = w * o
    return (mu - (mean if form == "pre_tanh" else np.tanh(mean))) ** 2


def _cross_entropy(w):
    b = disc._batch()
    n = int(b.length[0])
    o = np.asarray(b.obs)[:n, 0, 0].astype(np.float64)
    mu = np.argmax(np.asarray(b.expert_action)[:n, 0], -1)
    z = o[:, None] * np.asarray(w)[None]
    log_pi = z - z.max(-1, keepdims=True) - np.log(np.exp(z - z.max(-1, keepdims=True)).sum(-1, keepdims=True))
    return -log_pi[np.arange(n), mu]


@pytest.mark.parametrize("form", FORMS)
@pytest.mark.parametrize("algo", ["bc", "dagger"])
def test_bc_is_the_coil_objective(algo, form):
    total, metrics, grads = _run(algo, cont.StubNetworks(), _params(cont), divergence=form)
    assert total == pytest.approx(float(np.mean(_divergence(cont.PARAMS["w"], form))), rel=1e-5)
    assert "critic_loss" not in metrics
    # No critic, no alpha: their gradients are exactly zero.
    assert all(g == 0 for g in jax.tree.leaves(grads.critic)) and float(grads.log_alpha) == 0
    total_d, _, _ = _run(algo, disc.StubNetworks(), _params(disc))
    assert total_d == pytest.approx(float(np.mean(_cross_entropy(disc.PARAMS["w"]))), rel=1e-5)


@pytest.mark.parametrize("form", FORMS)
def test_bc_sac_mixes_bc_and_the_sac_actor_loss(form):
    w_bc = 0.3
    _, metrics, _ = _run("bc_sac", cont.StubNetworks(), _params(cont), w_bc=w_bc, divergence=form)
    critic, sac_actor, _ = cont._hand("sac", cont._batch(), KEY)
    bc = float(np.mean(_divergence(cont.PARAMS["w"], form)))
    assert metrics["actor_loss"] == pytest.approx(w_bc * bc + (1 - w_bc) * sac_actor, rel=1e-5)
    assert metrics["critic_loss"] == pytest.approx(critic, rel=1e-5)


@pytest.mark.parametrize("form", FORMS)
@pytest.mark.parametrize("progress,in_bc", [(0.05, True), (0.5, False)])
def test_bc2sac_switches_at_p_bc_and_freezes_alpha_during_bc(progress, in_bc, form):
    _, metrics, grads = _run("bc2sac", cont.StubNetworks(), _params(cont), progress=progress, p_bc=0.1,
                             divergence=form)
    critic, sac_actor, sac_alpha = cont._hand("sac", cont._batch(), KEY)
    bc = float(np.mean(_divergence(cont.PARAMS["w"], form)))
    assert metrics["actor_loss"] == pytest.approx(bc if in_bc else sac_actor, rel=1e-5)
    assert metrics["critic_loss"] == pytest.approx(critic, rel=1e-5)  # the critic learns in both phases
    assert float(grads.log_alpha) == (0.0 if in_bc else pytest.approx(sac_alpha, rel=1e-5))


@pytest.mark.parametrize("form", FORMS)
def test_advisor_weights_each_step_by_the_imitation_head(form):
    a_adv = 4.0
    _, metrics, grads = _run("advisor", cont.StubNetworks(has_il_head=True), _params(cont), advisor_alpha=a_adv,
                             divergence=form)
    _, sac_steps, _ = cont._hand("sac", cont._batch(), KEY, per_step=True)
    d = _divergence(cont.PARAMS["w"], form)
    d_il = _divergence(cont.PARAMS["w_il"], form)
    w = np.exp(-a_adv * d_il)
    assert metrics["actor_loss"] == pytest.approx(float(np.mean(w * d + (1 - w) * sac_steps)), rel=1e-5)
    assert metrics["il_divergence"] == pytest.approx(float(np.mean(d_il)), rel=1e-5)
    assert metrics["imitation_weight"] == pytest.approx(float(np.mean(w)), rel=1e-5)
    # alpha answers for the RL share of each step: the (1 - w)-weighted mean of its terms.
    _, _, sac_alpha_steps = cont._hand("sac", cont._batch(), KEY, per_step=True)
    want_alpha = float(np.sum((1 - w) * sac_alpha_steps) / np.sum(1 - w))
    assert float(grads.log_alpha) == pytest.approx(want_alpha, rel=1e-5)
    assert want_alpha != pytest.approx(float(np.mean(sac_alpha_steps)), rel=1e-3)  # the weighting matters here
    # pi_IL learns from the imitation loss alone (w is a stop-gradient):
    # d/dw_il mean (mu - w_il o)^2 = mean -2 (mu - w_il o) o pre-tanh, and
    # d/dw_il mean (mu - tanh(w_il o))^2 = mean -2 (mu - tanh) (1 - tanh^2) o squashed.
    o, mu = _obs_mu()
    m = cont.PARAMS["w_il"] * o
    if form == "pre_tanh":
        want = float(np.mean(-2 * (mu - m) * o))
    else:
        want = float(np.mean(-2 * (mu - np.tanh(m)) * (1 - np.tanh(m) ** 2) * o))
    assert float(grads.actor["w_il"]) == pytest.approx(want, rel=1e-5)


def test_advisor_discrete_uses_cross_entropy_for_both_heads():
    a_adv = 2.0
    _, metrics, _ = _run("advisor", disc.StubNetworks(has_il_head=True), _params(disc), advisor_alpha=a_adv)
    w = np.exp(-a_adv * _cross_entropy(disc.PARAMS["w_il"]))
    assert metrics["imitation_weight"] == pytest.approx(float(np.mean(w)), rel=1e-5)
    assert metrics["il_divergence"] == pytest.approx(float(np.mean(_cross_entropy(disc.PARAMS["w_il"]))), rel=1e-5)


def test_td3_losses_match_hand_computation():
    cfg = dict(target_noise=0.2, target_noise_clip=0.5)
    _, metrics, grads = _run("td3", cont.StubNetworks(), _params(cont), **cfg)
    b = cont._batch()
    n = int(b.length[0])
    o = np.asarray(b.obs)[:, 0, 0].astype(np.float64)
    a = np.asarray(b.action)[:, 0, 0]
    r, d = np.asarray(b.reward)[:, 0], np.asarray(b.terminal)[:, 0]
    eps = np.asarray(jax.random.normal(KEY, b.obs.shape))[:, 0, 0]
    a_next = np.clip(np.tanh(TARGET_ACTOR["w"] * o) + np.clip(0.2 * eps, -0.5, 0.5), -1, 1)
    p, tg = cont.PARAMS, cont.TARGET
    critic = actor = 0.0
    for t in range(n):
        y = r[t] + cont.GAMMA * (1 - d[t]) * min(tg["c"][i] * o[t + 1] + tg["d"][i] * a_next[t + 1] for i in (0, 1))
        critic += sum((p["c"][i] * o[t] + p["d"][i] * a[t] - y) ** 2 for i in (0, 1)) / n
        actor += -(p["c"][0] * o[t] + p["d"][0] * math.tanh(p["w"] * o[t])) / n  # Q_1 only
    assert metrics["critic_loss"] == pytest.approx(critic, rel=1e-5)
    assert metrics["actor_loss"] == pytest.approx(actor, rel=1e-5)
    assert float(grads.log_alpha) == 0.0


def test_dagger_beta_schedule_and_mixing():
    cfg = AlgoConfig(name="dagger", dagger_decay_fraction=0.5)
    for progress, beta in [(-0.1, 1.0), (0.0, 1.0), (0.25, 0.5), (0.5, 0.0), (0.9, 0.0)]:
        assert float(exploration.dagger_beta(cfg, progress)) == pytest.approx(beta)
    stub = disc.StubNetworks()
    logits = jnp.tile(jnp.array([[0.0, 3.0, 0.0]]), (2000, 1))  # the learner's mode is action 1
    expert = jnp.zeros((2000,), jnp.int32)
    key = jax.random.PRNGKey(0)
    assert (exploration.dagger(stub, cfg, key, logits, expert, 0.0) == 0).all()
    assert (exploration.dagger(stub, cfg, key, logits, expert, 0.6) == 1).all()
    share = float(jnp.mean(exploration.dagger(stub, cfg, key, logits, expert, 0.25) == 0))
    assert abs(share - 0.5) < 0.05  # beta = 0.5, 2000 envs


def test_td3_exploration_noise_and_bounds():
    cfg = AlgoConfig(name="td3", exploration_noise=0.1)
    mean = jnp.full((5000, 1), 0.3)
    actions = exploration.gaussian_noise(cont.StubNetworks(), cfg, jax.random.PRNGKey(1), (mean, mean), None, 0.0)
    assert float(jnp.std(actions)) == pytest.approx(0.1, rel=0.05)
    assert float(jnp.mean(actions)) == pytest.approx(math.tanh(0.3), abs=0.01)
    edge = exploration.gaussian_noise(cont.StubNetworks(), cfg, jax.random.PRNGKey(1), (mean + 10, mean), None, 0.0)
    assert float(jnp.max(edge)) <= 1.0
