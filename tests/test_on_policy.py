"""Recurrent PPO and ADV-On (cosil_jax/training/on_policy.py, cosil_jax/algorithms/ppo.py): GAE and
the clipped objective against hand computations, the RNN reset at episode boundaries,
ADV-On's weight and pi_IL gradient, and whole runs: vmapped seeds against one by one,
and a resumed run against the uninterrupted one."""
import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import cosil_jax as cj
from cosil_jax import cli
from cosil_jax.algorithms.actor_critic import Trainable
from cosil_jax.algorithms.ppo import Minibatch, clipped_surrogate, gae, make_ppo_loss
from cosil_jax.nets.gru import gru_scan
from cosil_jax.nets.networks import make_networks
from cosil_jax.training import on_policy
from cosil_jax.training.train import plan_run
from tests.conftest import assert_rows_close, ctrl_c_at_second_evaluation

# Bumps-1D (discrete, MJX) small enough to compile in seconds: 4 envs, rollouts of 25
# steps (shorter than an episode, so episodes cross rollouts), 3 evaluations.
TINY_PPO = {
    "network.rnn_size": 16,
    "network.head_sizes": [16, 16],
    "network.obs_embed": 8,
    "network.action_embed": 4,
    "train.num_envs": 4,
    "train.steps_per_iteration": 25,
    "train.eval_every": 200,
    "train.total_env_steps": 600,
    "train.num_eval_episodes": 4,
    "algo.ppo_epochs": 2,
    "algo.num_minibatches": 2,
}


def test_gae_by_hand_with_terminal_and_truncated_episodes():
    gamma, lam = 0.9, 0.5
    # Env 0: an episode truncated at t=1 (bootstraps from the final obs' value 5.0), then
    # one running to the rollout's end (bootstraps from 0.9). Env 1: terminal at t=2.
    reward = jnp.array([[1.0, 0.0], [2.0, 1.0], [3.0, 2.0], [4.0, 0.5]])
    value = jnp.array([[0.5, 0.1], [0.6, 0.2], [0.7, 0.3], [0.8, 0.4]])
    next_value = jnp.array([[0.6, 0.2], [5.0, 0.3], [0.8, 7.0], [0.9, 0.6]])
    done = jnp.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [0.0, 0.0]])
    terminal = jnp.array([[0.0, 0.0], [0.0, 0.0], [0.0, 1.0], [0.0, 0.0]])
    adv, ret = gae(reward, value, next_value, terminal, done, gamma, lam)
    g = gamma * lam
    d0 = [1.0 + 0.9 * 0.6 - 0.5, 2.0 + 0.9 * 5.0 - 0.6, 3.0 + 0.9 * 0.8 - 0.7, 4.0 + 0.9 * 0.9 - 0.8]
    a0 = [d0[0] + g * d0[1], d0[1], d0[2] + g * d0[3], d0[3]]
    d1 = [0.0 + 0.9 * 0.2 - 0.1, 1.0 + 0.9 * 0.3 - 0.2, 2.0 - 0.3, 0.5 + 0.9 * 0.6 - 0.4]  # t=2 terminal: no V(7.0)
    a1 = [d1[0] + g * d1[1] + g * g * d1[2], d1[1] + g * d1[2], d1[2], d1[3]]
    np.testing.assert_allclose(adv, np.stack([a0, a1], 1), rtol=1e-6)
    np.testing.assert_allclose(ret, np.stack([a0, a1], 1) + value, rtol=1e-6)


def test_clipped_surrogate_gradient_vanishes_outside_the_clip_range_only():
    eps = 0.2
    # (log ratio, advantage): inside the range; above it with A > 0 (clipped, no
    # gradient); above it with A < 0 (unclipped: the min keeps r A); below it with A < 0
    # (clipped); below with A > 0 (unclipped).
    log_ratio = jnp.log(jnp.array([1.1, 1.5, 1.5, 0.5, 0.5]))
    adv = jnp.array([2.0, 2.0, -1.0, -1.0, 3.0])
    loss = clipped_surrogate(log_ratio, adv, eps)
    np.testing.assert_allclose(loss, [-2.2, -1.2 * 2.0, 1.5, 0.8, -1.5], rtol=1e-6)
    grad = jax.grad(lambda x: jnp.sum(clipped_surrogate(x, adv, eps)))(log_ratio)
    # d(-r A)/d log r = -r A where unclipped.
    np.testing.assert_allclose(grad, [-2.2, 0.0, 1.5, 0.0, -1.5], rtol=1e-6)


def _plain_gru(w, b, xp, h0, resets):
    """Autodiff reference of the GRU with resets (PyTorch gate layout)."""
    def step(h, inputs):
        x, reset = inputs
        h = jnp.where(reset[:, None], 0.0, h)
        hr, hz, hn = jnp.split(h @ w + b, 3, -1)
        xr, xz, xn = jnp.split(x, 3, -1)
        r, z = jax.nn.sigmoid(xr + hr), jax.nn.sigmoid(xz + hz)
        n = jnp.tanh(xn + r * hn)
        h = (1 - z) * n + z * h
        return h, h

    return jax.lax.scan(step, h0, (xp, resets))[1]


def test_gru_resets_cut_the_history_and_its_gradient():
    k = jax.random.split(jax.random.PRNGKey(0), 4)
    steps, batch, hidden = 6, 3, 5
    w = 0.5 * jax.random.normal(k[0], (hidden, 3 * hidden))
    b = 0.1 * jax.random.normal(k[1], (3 * hidden,))
    xp = jax.random.normal(k[2], (steps, batch, 3 * hidden))
    h0 = jax.random.normal(k[3], (batch, hidden))
    resets = jnp.zeros((steps, batch), bool).at[3, 0].set(True).at[0, 1].set(True)
    hs = gru_scan(w, b, xp, h0, resets=resets)
    np.testing.assert_allclose(hs, _plain_gru(w, b, xp, h0, resets), atol=2e-6)
    # Env 0 after its reset at t=3 is the GRU run from a zero state on steps 3.. alone.
    alone = gru_scan(w, b, xp[3:, :1], jnp.zeros((1, hidden)))
    np.testing.assert_allclose(hs[3:, :1], alone, atol=1e-6)
    # No gradient crosses the boundary: steps 3.. of env 0 do not depend on its inputs
    # before 3 nor on its h0; env 1, reset at t=0, not on its h0 at all.
    grads = jax.grad(lambda xp, h0: jnp.sum(gru_scan(w, b, xp, h0, resets=resets)[3:, 0]), argnums=(0, 1))(xp, h0)
    assert np.all(np.asarray(grads[0])[:3, 0] == 0.0) and np.all(np.asarray(grads[1])[0] == 0.0)
    assert np.any(np.asarray(grads[0])[3:, 0] != 0.0)
    d_h0 = jax.grad(lambda h0: jnp.sum(gru_scan(w, b, xp, h0, resets=resets)))(h0)
    assert np.all(np.asarray(d_h0)[1] == 0.0) and np.any(np.asarray(d_h0)[0] != 0.0)
    # The hand-written backward with resets against autodiff of the reference.
    cot = jax.random.normal(k[0], hs.shape)
    ours = jax.grad(lambda *a: jnp.sum(gru_scan(*a, resets=resets) * cot), argnums=(0, 1, 2, 3))(w, b, xp, h0)
    ref = jax.grad(lambda w, b, xp, h0: jnp.sum(_plain_gru(w, b, xp, h0, resets) * cot),
                   argnums=(0, 1, 2, 3))(w, b, xp, h0)
    for a, r in zip(ours, ref):
        np.testing.assert_allclose(a, r, atol=5e-5)


@pytest.mark.parametrize("rnn", ["gru", "lstm"])
def test_a_history_across_a_reset_does_not_leak_into_the_policy(rnn):
    cfg = cj.load_config(None, {**{k: v for k, v in TINY_PPO.items() if k.startswith("network")},
                                "network.rnn": rnn})
    networks = make_networks(cfg.network, obs_size=3, action_size=2)
    params = networks.init(jax.random.PRNGKey(1))["actor"]
    k1, k2 = jax.random.split(jax.random.PRNGKey(2))
    obs, prev = jax.random.normal(k1, (7, 2, 3)), jax.random.normal(k2, (7, 2, 2))
    carry = jax.tree.map(lambda x: x + 1.0, networks.initial_carry((2,)))  # a history before the rollout
    resets = jnp.zeros((7, 2), bool).at[4].set(True)
    (mean, _), _ = networks.actor(params, prev, obs, carry, resets=resets)
    other_past = obs.at[:4].set(-obs[:4])  # another history before the boundary
    (mean_other, _), _ = networks.actor(params, prev, other_past, carry, resets=resets)
    (fresh, _), _ = networks.actor(params, prev[4:], obs[4:], networks.initial_carry((2,)))
    np.testing.assert_allclose(mean[4:], fresh, atol=1e-6)
    np.testing.assert_allclose(mean[4:], mean_other[4:], atol=1e-6)
    assert not np.allclose(mean[:4], mean_other[:4])


@pytest.fixture(scope="module")
def rollout():
    """One collected rollout of the tiny ADV-On config, and what made it."""
    cfg = cj.load_config("configs/bumps_1d/adv_on.yaml", TINY_PPO)
    plan = plan_run(cfg)
    env, networks, learner = plan.env, plan.networks, plan.learner
    state = learner.init(jax.random.PRNGKey(0))
    collector = on_policy.init_collector(env, networks, jax.random.PRNGKey(1), cfg.train.num_envs)
    collect = jax.jit(lambda s, c, k: on_policy.collect(env, networks, s, c, k, cfg.train.steps_per_iteration))
    collector, _ = collect(state, collector, jax.random.PRNGKey(2))  # so the next rollout starts mid-episode
    _, steps = collect(state, collector, jax.random.PRNGKey(3))
    return cfg, networks, state, jax.device_get(steps)


@pytest.mark.slow
def test_the_training_pass_recomputes_the_collecting_policy(rollout):
    cfg, networks, state, steps = rollout
    assert steps.first[1:].any() and not steps.first[0].all()  # resets inside, and carries from before
    assert steps.done.sum() > 0
    advantage, returns = gae(steps.reward, steps.value, steps.next_value, steps.terminal, steps.done, 0.99, 1.0)
    _, metrics = make_ppo_loss(networks, cfg.algo)(Trainable(state.actor, state.critic, state.log_alpha),
                                                   Minibatch(steps, advantage, returns))
    # Same params, resets at the same steps, the carries the envs began with: ratio 1
    # and the critic's values as collected.
    assert float(metrics["approx_kl"]) < 1e-10 and float(metrics["clip_fraction"]) == 0.0
    np.testing.assert_allclose(float(metrics["value"]), float(np.mean(steps.value)), rtol=1e-5)


def test_adv_on_weight_and_pi_il_gradient(rollout):
    cfg, networks, state, steps = rollout
    advantage, returns = gae(steps.reward, steps.value, steps.next_value, steps.terminal, steps.done, 0.99, 1.0)
    mb = Minibatch(steps, advantage, returns)
    trainable = Trainable(state.actor, state.critic, state.log_alpha)

    def loss_with(alpha):
        return make_ppo_loss(networks, dataclasses.replace(cfg.algo, advisor_alpha=alpha))

    _, metrics = loss_with(8.0)(trainable, mb)
    hs, _ = networks.actor_hidden(state.actor, steps.prev_action, steps.obs, steps.actor_carry, resets=steps.first)
    il_log_probs = jax.nn.log_softmax(networks.il_policy(state.actor, hs))
    d_il = -jnp.sum(steps.expert_action * il_log_probs, -1)  # cross entropy to the one-hot expert
    np.testing.assert_allclose(float(metrics["il_divergence"]), float(jnp.mean(d_il)), rtol=1e-5)
    np.testing.assert_allclose(float(metrics["imitation_weight"]), float(jnp.mean(jnp.exp(-8.0 * d_il))), rtol=1e-5)
    # pi_IL's head learns from D(mu, pi_IL) alone, whatever the PPO terms.
    grads = jax.grad(lambda t: loss_with(8.0)(t, mb)[0])(trainable)
    il_only = jax.grad(lambda a: jnp.mean(-jnp.sum(steps.expert_action * jax.nn.log_softmax(
        networks.il_policy(a, hs)), -1)))(state.actor)
    for g, r in zip(jax.tree.leaves(grads.actor["il_head"]), jax.tree.leaves(il_only["il_head"])):
        np.testing.assert_allclose(g, r, rtol=1e-4, atol=1e-7)
    # alpha 0: w = 1, and the policy head's gradient is that of D(mu, pi) alone.
    head_grad = jax.grad(lambda t: loss_with(0.0)(t, mb)[0])(trainable).actor["head"]
    bc_grad = jax.grad(lambda a: jnp.mean(-jnp.sum(steps.expert_action * jax.nn.log_softmax(
        networks.policy(a, hs)), -1)))(state.actor)["head"]
    for g, r in zip(jax.tree.leaves(head_grad), jax.tree.leaves(bc_grad)):
        np.testing.assert_allclose(g, r, rtol=1e-4, atol=1e-7)


def test_adv_on_refuses_continuous_actions_with_the_reason():
    with pytest.raises(cj.ConfigError, match="ADV-On is defined for discrete actions only.*valid for it:.*ppo"):
        cj.load_config("configs/car_flag/ppo.yaml", {"algo.name": "adv_on"})
    with pytest.raises(cj.ConfigError, match="num_minibatches \\(3\\) must divide train.num_envs \\(16\\)"):
        cj.load_config("configs/car_flag/ppo.yaml", {"algo.num_minibatches": 3})


@pytest.mark.slow
def test_ppo_runs_vmapped_and_one_by_one_alike_and_resumes_where_it_stopped(tmp_path, monkeypatch, capsys):
    sets = [f"--set={k}={v}" for k, v in TINY_PPO.items()]
    common = ["train", "configs/bumps_1d/ppo.yaml", "--no-progress", *sets]
    whole, cut, single = tmp_path / "whole", tmp_path / "cut", tmp_path / "single"
    assert cli.main([*common, "--seeds", "2", "--out", str(whole)]) == 0
    # Seed 1 alone, in its own compile, is the vmapped run's seed 1 to float tolerance.
    assert cli.main([*common, "--seeds", "1", "--set=seed=1", "--out", str(single)]) == 0
    assert_rows_close(whole / "seed_1" / "metrics.csv", single / "seed_1" / "metrics.csv")
    # Interrupted in its second evaluation and resumed: the same rows, to float tolerance.
    # Through the pure API one seed resumes bit for bit (as the off-policy loop); this
    # 2-seed vmapped resume differed in the last digits of policy_loss (3e-5 relative).
    ctrl_c_at_second_evaluation(monkeypatch)
    assert cli.main([*common, "--seeds", "2", "--out", str(cut)]) == 130
    monkeypatch.undo()
    assert cli.main(["resume", str(cut), "--no-progress"]) == 0
    for seed in (0, 1):
        assert_rows_close(whole / f"seed_{seed}" / "metrics.csv", cut / f"seed_{seed}" / "metrics.csv")


def test_every_domain_has_the_table_2_on_policy_configs():
    from pathlib import Path

    from cosil_jax.envs import env_spec

    domains = sorted(p.name for p in Path("configs").iterdir() if p.is_dir())
    for domain in domains:
        ppo = cj.load_config(f"configs/{domain}/ppo.yaml")
        spec = env_spec(ppo.env.name)
        assert (ppo.train.num_envs, ppo.train.steps_per_iteration) == (16, spec.max_episode_steps), domain
        assert (ppo.algo.gae_lambda, ppo.network.rnn, ppo.network.rnn_size) == (0.95, "gru", 128), domain
        adv_on = Path(f"configs/{domain}/adv_on.yaml")
        assert adv_on.is_file() == spec.discrete, domain
        if spec.discrete:
            a = cj.load_config(adv_on).algo
            assert (a.name, a.gae_lambda, a.gamma, a.value_coef, a.advisor_alpha) == ("adv_on", 1.0, 0.99, 0.5, 8.0)
            assert cj.load_config(adv_on).network.rnn == "lstm"
