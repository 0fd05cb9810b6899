"""Bring-your-own envs (gymnax through the adapter), LunarLander-P/-V, state experts."""
import gymnax
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import cosil_jax as cj
from cosil_jax.envs.state_expert import load_expert, save_expert
from cosil_jax.nets.networks import make_networks
from cosil_jax.tools.reporting import RunReporter
from envs_py.lunar_lander import POSITION_FIELDS, VELOCITY_FIELDS
from tests.conftest import TINY


def _balance(s):
    """A hand-written CartPole expert on the full state (x, x_dot, theta, theta_dot)."""
    return (s[2] + 0.5 * s[3] > 0).astype(jnp.int32)


def _cartpole_p():
    env, params = gymnax.make("CartPole-v1")
    return cj.from_gymnax(env, params, observe=lambda s: s[jnp.array([0, 2])], expert=_balance,
                          max_episode_steps=200)


def test_gymnax_adapter_matches_gymnax_and_adds_the_expert():
    env = _cartpole_p()
    assert (env.observation_size, env.state_size, env.action_size, env.discrete) == (2, 4, 2, True)
    genv, params = gymnax.make("CartPole-v1")
    key = jax.random.PRNGKey(0)
    state = env.reset(key)
    key_reset, key_steps = jax.random.split(key)
    obs, gstate = genv.reset_env(key_reset, params)
    for t in range(30):
        action = state.info["expert_action"]
        assert int(action) == int(_balance(obs))
        state = env.step(state, action)
        key_steps, k = jax.random.split(key_steps)
        obs, gstate, reward, done, _ = genv.step_env(k, gstate, action, params)
        np.testing.assert_array_equal(state.info["privileged_state"], obs)
        np.testing.assert_array_equal(state.obs, obs[jnp.array([0, 2])])
        assert float(state.reward) == float(reward) and float(state.done) == float(done)


def test_gymnax_adapter_truncates_at_the_step_limit_and_trains():
    cj.register_env("cartpole_p", _cartpole_p)
    env = cj.make_env("cartpole_p")

    def run(key):
        def step(s, _):
            s = env.step(s, s.info["expert_action"])
            return s, (s.done, s.info["truncation"], s.reward)

        return jax.lax.scan(step, env.reset(key), None, length=200)[1]

    done, truncation, reward = jax.device_get(jax.jit(run)(jax.random.PRNGKey(1)))
    # The expert balances the pole for the whole episode: no failure, cut at step 200.
    assert reward.sum() == 200 and done[:-1].sum() == 0 and done[-1] == 1 and truncation[-1] == 1
    cfg = cj.load_config("configs/bumps_1d/cosil.yaml", dict(TINY, **{"env.name": "cartpole_p",
                         "train.total_env_steps": 400, "train.eval_every": 200}))
    out = jax.device_get(jax.jit(cj.make_train(cfg))(jax.random.PRNGKey(0)))
    assert np.isfinite(out.metrics["train/critic_loss"]).all()
    assert (out.metrics["eval/return"] >= 1).all()  # every CartPole step pays 1


def _upright(s):
    """A hand-written expert for Brax's inverted pendulum on its full state
    (cart x, pole angle, their velocities): push the cart toward where the pole leans."""
    return jnp.clip(jnp.array([3.0 * s[1] + 0.5 * s[3] + 0.3 * s[0] + 0.3 * s[2]]), -1.0, 1.0)


@pytest.mark.slow
def test_brax_adapter_matches_brax_and_adds_the_expert():
    from brax import envs as brax_envs

    base = brax_envs.get_environment("inverted_pendulum", backend="mjx")
    env = cj.from_brax(base, observe=lambda s: s[:2], expert=_upright, max_episode_steps=50)
    assert (env.observation_size, env.state_size, env.action_size, env.discrete) == (2, 4, 1, False)

    def run(key, act):  # the adapter and the bare Brax env, side by side on the same actions
        def step(carry, _):
            s, b = carry
            a = act(s)
            s, b = env.step(s, a), base.step(b, a)
            return (s, b), (s.obs, s.info["privileged_state"], s.info["expert_action"], s.reward, s.done,
                            s.info["truncation"], b.obs, b.reward, b.done)

        return jax.lax.scan(step, (env.reset(key), base.reset(key)), None, length=50)[1]

    run = jax.jit(run, static_argnums=1)
    # The expert balances the pole until the step limit cuts the episode; with no push
    # the pole falls (Brax's own termination, at step 21) first.
    for act, balanced in ((lambda s: s.info["expert_action"], True), (lambda s: jnp.zeros(1), False)):
        obs, state, expert, reward, done, truncation, b_obs, b_reward, b_done = jax.device_get(
            run(jax.random.PRNGKey(0), act))
        np.testing.assert_array_equal(state, b_obs)
        np.testing.assert_array_equal(obs, b_obs[:, :2])
        np.testing.assert_allclose(expert, jax.vmap(_upright)(b_obs), rtol=1e-5, atol=1e-7)  # fused in the scan
        np.testing.assert_array_equal(reward, b_reward)
        end = int(np.argmax(done))  # the adapter's episode ends at its first done
        assert done.max() == 1 and b_done[:end].max(initial=0) == 0
        if balanced:
            assert end == 49 and truncation[end] == 1 and b_done[end] == 0
        else:
            assert end < 49 and truncation[end] == 0 and b_done[end] == 1


def test_unknown_env_lists_registered_ones_with_user_envs():
    cj.register_env("cartpole_p", _cartpole_p)
    with pytest.raises(cj.ConfigError, match="registered: .*cartpole_p.*lunarlander_p"):
        cj.load_config(None, {"env.name": "cartpole"})


@pytest.fixture(scope="module")
def random_expert(tmp_path_factory):
    """A Markovian actor with random weights saved as an expert directory."""
    cfg = cj.load_config("configs/lunarlander_expert.yaml", {"network.head_sizes": [16], "network.rnn_size": 16})
    networks = make_networks(cfg.network, 8, 2)
    actor = networks.init(jax.random.PRNGKey(3))["actor"]
    directory = save_expert(tmp_path_factory.mktemp("expert"), cfg, actor, 7)
    return directory, networks, actor


@pytest.mark.parametrize("name,fields", [("lunarlander_p", POSITION_FIELDS), ("lunarlander_v", VELOCITY_FIELDS)])
def test_lunarlander_observes_its_fields_and_the_expert_reads_the_full_state(name, fields, random_expert):
    directory, networks, actor = random_expert
    env = cj.make_env(name, expert=str(directory))
    assert (env.observation_size, env.state_size, env.action_size, env.reports_success) == (5, 8, 2, False)

    def run(key):
        def step(s, k):
            s = env.step(s, jax.random.uniform(k, (2,), minval=-1, maxval=1))
            return s, (s.obs, s.info["privileged_state"], s.info["expert_action"])

        return jax.lax.scan(step, env.reset(key), jax.random.split(key, 20))[1]

    obs, state, expert = jax.device_get(jax.jit(run)(jax.random.PRNGKey(2)))
    np.testing.assert_array_equal(obs, state[:, list(fields)])
    assert np.abs(state[:, 2:4]).sum() > 0  # the lander moves: velocities are not all zero
    # mu(s) = tanh(mean(s)) of the saved actor, computed here without the loader.
    (mean, _), _ = networks.actor(actor, jnp.zeros((20, 1, 2)), jnp.asarray(state)[:, None], networks.initial_carry((20,)))
    np.testing.assert_allclose(expert, np.tanh(np.asarray(mean[:, 0])), rtol=1e-5, atol=1e-6)
    env.base.close()


def test_time_limit_terminal_reports_the_limit_as_terminal():
    # A balanced CartPole runs to the 200-step limit. Plain, the last step is a
    # truncation (the critic bootstraps through it); with time_limit_terminal it is
    # terminal, and nothing else about the episode changes.
    from cosil_jax.envs.adapters import TimeLimitTerminal

    def run(env, key):
        def step(s, _):
            s = env.step(s, s.info["expert_action"])
            return s, (s.done, s.info["truncation"], s.reward, s.obs)

        return jax.lax.scan(step, env.reset(key), None, length=200)[1]

    key = jax.random.PRNGKey(3)
    plain = jax.device_get(jax.jit(lambda k: run(_cartpole_p(), k))(key))
    ended = jax.device_get(jax.jit(lambda k: run(TimeLimitTerminal(_cartpole_p()), k))(key))
    assert plain[0][:-1].max() == 0 and plain[0][-1] == plain[1][-1] == 1
    assert ended[0][-1] == 1 and ended[1].max() == 0
    for a, b in zip(plain[2:], ended[2:]):
        np.testing.assert_array_equal(a, b)
    env = cj.envs.env_from_config(cj.core.config.EnvConfig("lunarlander_p", {"expert": "none"}, True, True))
    assert type(env).__name__ == "TimeLimitTerminal" and env.observation_size == 8
    env.env.env.base.close()


def _hover(s):
    """Gymnasium's heuristic lander with its height target at 1.0: it hovers upright."""
    angle_todo = (jnp.clip(s[0] * 0.5 + s[2], -0.4, 0.4) - s[4]) * 0.5 - s[5]
    hover_todo = (1.0 - s[1]) * 0.5 - s[3] * 0.5
    return jnp.clip(jnp.array([hover_todo * 20 - 1, -angle_todo * 20]), -1, 1)


@pytest.mark.parametrize("name,limit,observed", [("lunarlander", 1000, 8), ("lunarlander_p", 160, 5)])
def test_lunarlander_episodes_end_at_their_step_limit(name, limit, observed):
    # "lunarlander" is gymnasium's own task (the full state, 1000 steps, no expert), where
    # a state expert can be trained on landings that end after -P/-V's 160 steps.
    env = cj.make_env(name)
    assert (env.observation_size, env.max_episode_steps, env.has_expert) == (observed, limit, name != "lunarlander")
    assert (cj.envs.saved_expert_digest(cj.core.config.EnvConfig(name)) is None) == (name == "lunarlander")

    def run(key):
        def step(s, _):
            s = env.step(s, _hover(s.info["privileged_state"]))
            return s, (s.done, s.info["truncation"], s.obs, s.info["privileged_state"])

        return jax.lax.scan(step, env.reset(key), None, length=limit + 1)[1]

    done, truncation, obs, state = jax.device_get(jax.jit(run)(jax.random.PRNGKey(0)))
    assert done[: limit - 1].max() == 0 and done[limit - 1] == truncation[limit - 1] == 1
    assert abs(state[limit - 1, 1] - 1.0) < 0.2  # hovering, not landed or lost
    if name == "lunarlander":
        np.testing.assert_array_equal(obs, state)
    env.base.close()


def test_expert_loader_rejects_a_recurrent_policy(tmp_path):
    cfg = cj.load_config("configs/car_flag/cosil.yaml")
    networks = make_networks(cfg.network, 3, 1)
    save_expert(tmp_path, cfg, networks.init(jax.random.PRNGKey(0))["actor"], 1)
    with pytest.raises(ValueError, match="must be Markovian"):
        load_expert(tmp_path, 3, 1)


def test_an_imitating_algorithm_needs_an_expert():
    cfg = cj.load_config("configs/lunarlander_expert.yaml", {"algo.name": "cosil"})
    with pytest.raises(cj.ConfigError, match="without one"):
        cj.make_train(cfg)


@pytest.mark.slow
def test_train_expert_saves_a_loadable_markovian_expert(tmp_path, capsys, monkeypatch):
    import json

    from cosil_jax import cli

    sets = [f"--set={k}={v}" for k, v in TINY.items() if k.startswith("train.")]
    assert cli.main(["train-expert", "configs/lunarlander_p/sac.yaml", "--out", str(tmp_path / "bad"), *sets]) == 2
    assert "network.rnn: none" in capsys.readouterr().err
    out = tmp_path / "expert_run"
    command = ["train-expert", "configs/lunarlander_expert.yaml", "--out", str(out), "--episodes", "4",
               "--no-progress", *sets]
    # Ctrl-C at the first of two evaluations (480 env steps: 320 of warm-up, then 160):
    # that policy is saved as the expert, and the run stays resumable.
    original = RunReporter._evaluation

    def ctrl_c_at_first_evaluation(self, key, eval_index, record, state):
        self.stop_requested = True
        original(self, key, eval_index, record, state)

    monkeypatch.setattr(RunReporter, "_evaluation", ctrl_c_at_first_evaluation)
    assert cli.main(command) == 0
    monkeypatch.undo()
    assert "the same command continues" in capsys.readouterr().err
    report = json.loads((out / "expert.json").read_text())
    assert report["env_steps"] == 480 and report["interrupted"]
    # The same command finishes the training and rewrites the expert from its end.
    assert cli.main(command) == 0
    assert "continuing the unfinished expert training" in capsys.readouterr().out
    report = json.loads((out / "expert.json").read_text())
    assert report["env_steps"] == 640 and not report["interrupted"]
    assert report["episodes"] == 4 and np.isfinite(report["mean_return"])
    assert not (out / "run" / "seed_0" / "resume").exists()
    assert cli.main(command) == 2
    assert "already holds a finished expert run" in capsys.readouterr().err
    # Runs of an env that loads this expert record the digest the report names.
    loading = cj.load_config("configs/lunarlander_p/cosil.yaml", {"env.kwargs": {"expert": str(out / "expert")}})
    assert cj.envs.saved_expert_digest(loading.env) == report["sha256"]
    assert report["sha256"] != cj.envs.saved_expert_digest(cj.load_config("configs/lunarlander_p/cosil.yaml").env)
    mu = load_expert(out / "expert", 8, 2)
    action = np.asarray(jax.jit(mu)(jnp.zeros(8)))
    assert action.shape == (2,) and (np.abs(action) <= 1).all()


def test_the_packaged_lunarlander_expert_beats_chance_and_the_first_expert():
    # The shipped expert (docs/results/lunarlander.md: mean return 122.3 over 100 episodes) acting on
    # the full state through the bridge, against uniformly random actions (about -270).
    env = cj.make_env("lunarlander_p")

    def episode_returns(key, use_expert):
        state = jax.vmap(env.reset)(jax.random.split(key, 8))

        def step(carry, k):
            s, alive, ret = carry
            random = jax.random.uniform(k, (8, 2), minval=-1, maxval=1)
            s = jax.vmap(env.step)(s, s.info["expert_action"] if use_expert else random)
            return (s, alive * (1 - s.done), ret + alive * s.reward), None

        init = (state, jnp.ones(8), jnp.zeros(8))
        return jax.lax.scan(step, init, jax.random.split(key, 160))[0][2]

    expert = float(jnp.mean(jax.jit(lambda k: episode_returns(k, True))(jax.random.PRNGKey(0))))
    random = float(jnp.mean(jax.jit(lambda k: episode_returns(k, False))(jax.random.PRNGKey(0))))
    # 117 here; the first expert (84.9 over 100 episodes), which hovered, scores 88.6 here.
    assert expert > 100 and random < -150, (expert, random)
    env.base.close()
