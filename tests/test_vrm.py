"""VRM: the variational recurrent model's terms and filter, its departures from the
authors' code, the learner's schedule, and the loop (cosil_jax/nets/variational_model.py,
cosil_jax/algorithms/vrm.py, cosil_jax/training/vrm.py). The tests that train a model or
compile the loop are in the slow tier."""
import math

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

import cosil_jax as cj
from cosil_jax.algorithms.vrm import gaussian_kl, gaussian_log_prob, negative_elbo
from cosil_jax.core.config import NetworkConfig
from cosil_jax.nets.variational_model import Gaussian, VariationalModel, filter_sequence, init_model, initial_carry
from cosil_jax import cli
from cosil_jax.training import vrm
from tests.conftest import assert_rows_close, stop_and_continue

SMALL = NetworkConfig(vrm_rnn_size=8, vrm_latent=3, vrm_features=6)
OBS, ACTIONS, T, B = 4, 2, 12, 3


def _model(config=SMALL, obs=OBS):
    model = VariationalModel(config, obs, ACTIONS)
    return model, init_model(model, jax.random.PRNGKey(0))


def _rows(t=T, b=B, seed=1):
    k1, k2, k3 = jax.random.split(jax.random.PRNGKey(seed), 3)
    return (jax.random.normal(k1, (t, b, ACTIONS)), jax.random.normal(k2, (t, b, OBS)),
            jax.random.normal(k3, (t, b, SMALL.vrm_latent)))


def test_gaussian_kl_by_hand_by_sampling_and_zero_against_itself():
    q, p = Gaussian(jnp.array([0.0]), jnp.array([1.0])), Gaussian(jnp.array([1.0]), jnp.array([2.0]))
    # log(2/1) + (1 + 1) / (2 * 4) - 1/2
    np.testing.assert_allclose(gaussian_kl(q, p), [math.log(2.0) + 0.25 - 0.5], rtol=1e-6)
    x = q.mean + q.std * jax.random.normal(jax.random.PRNGKey(0), (400_000, 1))
    monte_carlo = jnp.mean(gaussian_log_prob(x, q) - gaussian_log_prob(x, p))
    np.testing.assert_allclose(monte_carlo, gaussian_kl(q, p)[0], atol=5e-3)
    wide = Gaussian(jnp.array([0.3, -2.0]), jnp.array([0.1, 5.0]))
    np.testing.assert_allclose(gaussian_kl(wide, wide), [0.0, 0.0], atol=1e-7)
    np.testing.assert_allclose(gaussian_log_prob(jnp.array([2.0]), p), [-0.125 - math.log(2.0) - 0.5 * math.log(2 * math.pi)],
                               rtol=1e-6)


@pytest.mark.slow
def test_the_decoder_reads_the_posteriors_sample():
    model, params = _model()
    prev_actions, xs, noise = _rows()
    mask = jnp.ones((T, B))
    loss, metrics = negative_elbo(model, params, prev_actions, xs, mask, noise)
    filtered, _ = filter_sequence(model, params, prev_actions, xs, initial_carry(SMALL, (B,)), noise)
    np.testing.assert_allclose(filtered.z, filtered.posterior.mean + filtered.posterior.std * noise, rtol=1e-5,
                               atol=1e-6)
    from_posterior = model.apply(params, filtered.d_prev, filtered.z, method=VariationalModel.decode)
    nll = -jnp.mean(gaussian_log_prob(xs, from_posterior), axis=-1)
    np.testing.assert_allclose(metrics["nll"], jnp.mean(nll), rtol=1e-5)
    prior_z = filtered.prior.mean + filtered.prior.std * noise
    from_prior = model.apply(params, filtered.d_prev, prior_z, method=VariationalModel.decode)
    assert not np.isclose(float(metrics["nll"]), float(jnp.mean(-jnp.mean(gaussian_log_prob(xs, from_prior), -1))))
    np.testing.assert_allclose(loss, metrics["kl"] + metrics["nll"], rtol=1e-6)


@pytest.mark.slow
def test_padding_changes_neither_the_loss_nor_its_gradient():
    model, params = _model()
    prev_actions, xs, noise = _rows()
    lengths = jnp.array([5, 12, 8])
    mask = (jnp.arange(T)[:, None] < lengths[None, :]).astype(jnp.float32)
    garbage = jnp.where(mask[..., None] > 0, xs, 1e3)
    more = jnp.concatenate([garbage, jnp.full((4, B, OBS), -7.0)])  # and longer padding
    more_mask = jnp.concatenate([mask, jnp.zeros((4, B))])

    def loss(p, x, a, m, eps):
        return negative_elbo(model, p, a, x, m, eps)[0]

    pad = lambda z, fill: jnp.concatenate([z, jnp.full((4,) + z.shape[1:], fill)])  # noqa: E731
    base, grads = jax.value_and_grad(loss)(params, xs, prev_actions, mask, noise)
    for x, a, m, eps in ((garbage, prev_actions, mask, noise), (more, pad(prev_actions, 3.0), more_mask, pad(noise, 2.0))):
        value, other = jax.value_and_grad(loss)(params, x, a, m, eps)
        np.testing.assert_allclose(value, base, rtol=1e-6)
        for g, h in zip(jax.tree.leaves(grads), jax.tree.leaves(other)):
            np.testing.assert_allclose(g, h, rtol=1e-5, atol=1e-7)


@pytest.mark.slow
def test_a_burn_in_that_covers_the_prefix_equals_filtering_it_and_a_shorter_one_restarts():
    model, params = _model()
    prev_actions, xs, noise = _rows()
    lengths = jnp.array([11, 11, 11])
    windows = vrm.choose_windows(jax.random.PRNGKey(4), lengths, T, window=4, burn_in=5)
    start = np.asarray(windows.start)
    assert ((start >= 0) & (start <= 11 + 1 - 4)).all()
    carry = initial_carry(SMALL, (B,))
    whole, _ = filter_sequence(model, params, prev_actions, xs, carry, noise)
    burnt, _ = filter_sequence(model, params, prev_actions, xs, carry, noise, windows.resets, windows.stops)
    for b, s in enumerate(start):
        rows = slice(s, s + 4)
        if s <= 5:  # the burn-in reaches back to the episode's start
            np.testing.assert_allclose(burnt.d[rows, b], whole.d[rows, b], rtol=1e-6)
        else:
            assert not np.allclose(burnt.d[s, b], whole.d[s, b])
    # The window rows alone count, and no gradient reaches the burn-in's rows.
    mask = windows.loss
    np.testing.assert_array_equal(np.asarray(mask).sum(0), [4, 4, 4])

    def loss(x):
        return negative_elbo(model, params, prev_actions, x, mask, noise, windows.resets, windows.stops)[0]

    grad = np.asarray(jax.grad(loss)(xs))
    for b, s in enumerate(start):
        assert np.all(grad[:s, b] == 0) and np.any(grad[s:s + 4, b] != 0) and np.all(grad[s + 4:, b] == 0)


def test_windows_by_hand():
    """Episodes of 2 and 9 transitions (3 and 10 rows) in 12 rows, windows of 4 rows after
    a burn-in of up to 3: the short episode's window is the whole of it from row 0."""
    key = jax.random.PRNGKey(0)
    windows = vrm.choose_windows(key, jnp.array([2, 9]), 12, window=4, burn_in=3)
    start = np.asarray(windows.start)
    assert start[0] == 0 and 0 <= start[1] <= 10 - 4
    loss = np.zeros((12, 2))
    loss[0:3, 0] = 1
    loss[start[1]:start[1] + 4, 1] = 1
    np.testing.assert_array_equal(windows.loss, loss)
    np.testing.assert_array_equal(np.argmax(np.asarray(windows.resets), 0), [0, max(start[1] - 3, 0)])
    np.testing.assert_array_equal(np.argmax(np.asarray(windows.stops), 0), start)
    np.testing.assert_array_equal(np.asarray(windows.resets).sum(0), [1, 1])
    # Starts are drawn uniformly among the 7 that fit.
    many = vrm.choose_windows(key, jnp.full((7000,), 9), 12, window=4, burn_in=3).start
    counts = np.bincount(np.asarray(many), minlength=7)
    assert counts.shape == (7,) and counts.min() > 850


def test_vrm_refuses_discrete_actions_with_the_reason():
    with pytest.raises(cj.ConfigError, match="VRM is SAC on a tanh-Gaussian policy"):
        cj.load_config("configs/car_flag/vrm.yaml", {"env.name": "minigrid_memory"})


def test_the_four_continuous_domains_have_vrm_configs_with_the_authors_settings():
    for domain in ("car_flag", "lunarlander_p", "lunarlander_v", "block_picking"):
        cfg = cj.load_config(f"configs/{domain}/vrm.yaml")
        n, a, t = cfg.network, cfg.algo, cfg.train
        assert (a.name, n.rnn, n.vrm_rnn_size, n.vrm_latent, n.vrm_features) == ("vrm", "none", 256, 64, 128)
        assert (a.gamma, a.actor_lr, a.critic_lr, a.model_lr, a.init_alpha, a.target_entropy) == (
            0.99, 3e-4, 3e-4, 8e-4, 1.0, None)
        assert (a.model_window, a.model_burn_in, a.klm_update_period, a.fim_pretrain_updates) == (64, 64, 5, 5000)
        assert (t.batch_size, t.num_envs, t.updates_per_step) == (4, 1, 1.0)
        assert t.total_env_steps == cj.load_config(f"configs/{domain}/sac.yaml").train.total_env_steps
        warmup = math.ceil(t.random_init_episodes / t.num_envs) * cj.envs.env_spec(cfg.env.name).max_episode_steps
        assert 1000 <= warmup <= 1200  # the authors pretrain the FIM at step 1000


TINY_VRM = {"network.rnn_size": 16, "network.obs_embed": 16, "network.head_sizes": [16], "network.vrm_rnn_size": 16,
            "network.vrm_latent": 4, "network.vrm_features": 8, "algo.fim_pretrain_updates": 3,
            "algo.model_window": 16, "algo.model_burn_in": 8, "train.total_env_steps": 320, "train.eval_every": 160,
            "train.random_init_episodes": 2, "train.num_eval_episodes": 2, "train.length_buckets": 2}


@pytest.mark.slow
def test_the_negative_elbo_falls_on_one_batch_and_a_copying_env_is_learnt():
    """A toy env whose observation is the previous action, o_t = a_{t-1}: after training,
    the prior alone (which sees a_{t-1}, not x_t) predicts x_t near exactly."""
    model, params = _model(obs=ACTIONS)
    key_a, key_train = jax.random.split(jax.random.PRNGKey(2))
    actions = jax.random.uniform(key_a, (T, 16, ACTIONS), minval=-1.0, maxval=1.0)
    prev_actions = jnp.concatenate([jnp.zeros_like(actions[:1]), actions[:-1]])
    xs, mask = prev_actions, jnp.ones((T, 16))
    optimiser = optax.adam(3e-3)

    @jax.jit
    def step(p, opt, k):
        eps = jax.random.normal(k, (T, 16, SMALL.vrm_latent))
        (value, _), grads = jax.value_and_grad(
            lambda q: negative_elbo(model, q, prev_actions, xs, mask, eps), has_aux=True)(p)
        updates, opt = optimiser.update(grads, opt, p)
        return optax.apply_updates(p, updates), opt, value

    opt, losses = optimiser.init(params), []
    for k in jax.random.split(key_train, 5000):
        params, opt, value = step(params, opt, k)
        losses.append(float(value))
    assert np.mean(losses[-20:]) < np.mean(losses[:20]) - 2.0
    filtered, _ = filter_sequence(model, params, prev_actions, xs, initial_carry(SMALL, (16,)),
                                  jnp.zeros((T, 16, SMALL.vrm_latent)))
    predicted = model.apply(params, filtered.d_prev, filtered.prior.mean, method=VariationalModel.decode).mean
    # Measured (2026-12-22): the mean error is 0.21 up to ~2,500 updates, while the posterior
    # (which sees x_t) carries the reconstruction; then the KL term moves it into the prior:
    # 0.022 at 3,000 and 0.010 at 4,000 updates, against 0.45 for predicting 0.
    assert float(jnp.mean(jnp.abs(predicted - xs))) < 0.05


@pytest.mark.slow
def test_the_frozen_fim_stays_bit_identical_while_the_klm_learns_every_fifth_update():
    from cosil_jax.training.train import plan_run

    cfg = cj.load_config("configs/car_flag/vrm.yaml", TINY_VRM)
    plan = plan_run(cfg)
    state, fresh_fim = jax.device_get(jax.jit(lambda k: _warmed_up(plan, cfg, k))(jax.random.PRNGKey(0)))
    assert not all(np.array_equal(x, y) for x, y in zip(jax.tree.leaves(fresh_fim),
                                                       jax.tree.leaves(state.learner.models["fim"])))
    learner = plan.learner
    update = jax.jit(lambda s, b, k: learner.update(s, b, k, 0.0))
    fim, klm = state.learner.models["fim"], state.learner.models["klm"]
    changed = []
    ls = state.learner
    for i, k in enumerate(jax.random.split(jax.random.PRNGKey(1), 7)):
        batch = jax.device_get(_sample(state.collector.buffer, k, cfg.train.batch_size))
        before = ls.models["klm"]
        ls, metrics = update(ls, batch, k)
        changed.append(any(not np.array_equal(x, y) for x, y in zip(jax.tree.leaves(before), jax.tree.leaves(ls.models["klm"]))))
        assert np.isfinite(float(metrics["klm_loss"]))
    assert changed == [True, False, False, False, False, True, False]
    for x, y in zip(jax.tree.leaves(fim), jax.tree.leaves(ls.models["fim"])):
        np.testing.assert_array_equal(x, y)
    assert not all(np.array_equal(x, y) for x, y in zip(jax.tree.leaves(klm), jax.tree.leaves(ls.models["klm"])))


@pytest.mark.slow
def test_on_block_pickings_height_maps_the_controller_reads_the_models_states_and_features():
    """Images: the models' phi reads the height map through the CNN, and the controller's
    S_t holds d_FIM, d_KLM and the KLM's features f_t instead of the 7,059 pixels."""
    from cosil_jax.core.batch import Batch
    from cosil_jax.training.train import plan_run

    cfg = cj.load_config("configs/block_picking/vrm.yaml", {**TINY_VRM, "train.batch_size": 2})
    plan = plan_run(cfg)
    assert plan.networks.image and plan.env.observation_size == 7059
    state = plan.learner.init(jax.random.PRNGKey(0))
    n = cfg.network
    embed = state.sac.actor["encoder"]["params"]["obs_embed"]["kernel"]
    assert embed.shape[0] == 2 * n.vrm_rnn_size + n.vrm_features == 40
    rows, actions, key = plan.env.max_episode_steps + 1, plan.networks.action_size, jax.random.PRNGKey(1)
    batch = Batch(obs=jax.random.uniform(key, (2, rows, 7059)), state=jnp.zeros((2, rows, plan.env.state_size)),
                  action=jnp.tanh(jax.random.normal(key, (2, rows, actions))), reward=jnp.zeros((2, rows)),
                  terminal=jnp.zeros((2, rows)), expert_action=jnp.zeros((2, rows, actions)),
                  length=jnp.array([rows - 1, 20], jnp.int32))
    new, metrics = jax.device_get(jax.jit(plan.learner.update)(state, batch, key, 0.5))
    assert all(np.isfinite(v) for v in metrics.values())
    changed = lambda a, b: any(not np.array_equal(x, y) for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)))  # noqa: E731
    # Update 0 is due for the KLM (its CNN included); the FIM is trained only after the warm-up.
    assert changed(state.models["klm"], new.models["klm"]) and not changed(state.models["fim"], new.models["fim"])
    assert changed(state.models["klm"]["params"]["image"], new.models["klm"]["params"]["image"])  # the CNN learns
    assert changed(state.sac.actor, new.sac.actor) and changed(state.sac.critic, new.sac.critic)


def _warmed_up(plan, cfg, key):
    """A TrainState after the warm-up and the FIM's pretraining (train's init), and the FIM before it."""
    from cosil_jax.training.train import _initial_state

    from cosil_jax.training import rollout

    state = _initial_state(cfg, plan, key, jax.random.fold_in(key, 1))
    fresh_fim = state.learner.models["fim"]

    def behaviour(k, out, expert_action, env_steps):
        return plan.algorithm.explore(plan.networks, cfg.algo, k, out, expert_action, 0.0)

    def step(c, k):
        return rollout.collect_step(plan.env, plan.networks, state.learner.actor, c, k, True, behaviour), None

    collector = jax.lax.scan(step, state.collector, jax.random.split(key, plan.shape.warmup_steps))[0]
    learner_state = plan.learner.after_warmup(state.learner, collector.buffer, jax.random.fold_in(key, 2))
    return state._replace(learner=learner_state, collector=collector), fresh_fim


def _sample(buffer, key, batch_size):
    from cosil_jax.storage.buffer import sample_episodes

    return sample_episodes(buffer, key, batch_size)


@pytest.mark.slow
def test_vmapped_seeds_equal_seeds_one_by_one_and_compare_continues_a_stopped_run(tmp_path, monkeypatch, capsys):
    """Through the CLI: two vmapped seeds against seed 1 alone, and `cosil compare` stopped
    by Ctrl-C in the second of three evaluations and continued by the same command."""
    sets = [f"--set={k}={v}" for k, v in {**TINY_VRM, "train.total_env_steps": 480}.items()]
    whole, single, cut = tmp_path / "whole", tmp_path / "single", tmp_path / "cut"
    common = ["train", "configs/car_flag/vrm.yaml", "--no-progress", *sets]
    assert cli.main([*common, "--seeds", "2", "--out", str(whole)]) == 0
    assert cli.main([*common, "--seeds", "1", "--set=seed=1", "--out", str(single)]) == 0
    assert_rows_close(whole / "seed_1" / "metrics.csv", single / "seed_1" / "metrics.csv")
    header = (whole / "seed_0" / "metrics.csv").read_text().splitlines()[0].split(",")
    assert {"train/actor_loss", "train/critic_loss", "train/klm_loss"} <= set(header)
    command = ["compare", "car_flag", "--algos", "vrm", "--seeds", "2", "--no-progress", *sets, "--out", str(cut)]
    stop_and_continue(command, "vrm", monkeypatch, capsys)
    for seed in (0, 1):
        assert_rows_close(whole / f"seed_{seed}" / "metrics.csv", cut / "vrm" / f"seed_{seed}" / "metrics.csv")
