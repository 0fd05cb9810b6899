"""Car-Flag against the closed-form rule of docs/method.md#car-flag, step by step."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import cosil_jax as cj


def closed_form(x, v, actions):
    """docs/method.md#car-flag: v <- clip(v + 0.0015 a), x <- clip(x + v), v <- 0 at the left wall moving left."""
    xs, vs = [], []
    for a in actions:
        a = min(max(float(a), -1.0), 1.0)
        v = min(max(v + 0.0015 * a, -0.07), 0.07)
        x = min(max(x + v, -1.1), 1.1)
        if x == -1.1 and v < 0:
            v = 0.0
        xs.append(x)
        vs.append(v)
    return np.array(xs), np.array(vs)


def rollout(env, key, actions):
    state = env.reset(key)

    def step(s, a):
        s = env.step(s, a[None])
        return s, (s.pipeline_state.qpos[0], s.pipeline_state.qvel[0], s.obs, s.reward, s.done, s.info["success"])

    return state, jax.lax.scan(step, state, actions)[1]


@pytest.fixture(scope="module")
def run(car_flag):
    return jax.jit(lambda key, actions: rollout(car_flag, key, actions))


@pytest.mark.parametrize("seed,bias", [(0, 0.0), (1, -0.8), (2, 0.8), (3, -1.5), (4, 1.5)])
def test_dynamics_match_closed_form(run, seed, bias):
    # |bias| = 1.5 swings to one end and then hard to the other: the run-up reaches the
    # speed limit before the far wall. |a| > 1 checks the action clip.
    rng = np.random.default_rng(seed)
    means = np.full(160, bias)
    if abs(bias) >= 1.5:
        means[:50] = -bias
    actions = np.clip(rng.normal(means, 0.7), -2, 2).astype(np.float32)
    s0, (x, v, *_rest) = run(jax.random.PRNGKey(seed), jnp.asarray(actions))
    x_ref, v_ref = closed_form(float(s0.obs[0]), 0.0, actions)
    np.testing.assert_allclose(np.asarray(x), x_ref, atol=1e-5)
    np.testing.assert_allclose(np.asarray(v), v_ref, atol=1e-5)
    if abs(bias) >= 1.5:  # these runs hit the speed limit and a wall
        assert np.abs(v_ref).max() == pytest.approx(0.07)
        assert np.abs(x_ref).max() == pytest.approx(1.1)


def test_reset_distribution(car_flag):
    states = jax.vmap(car_flag.reset)(jax.random.split(jax.random.PRNGKey(0), 2000))
    x, side = np.asarray(states.obs[:, 0]), np.asarray(states.info["side"])
    assert x.min() >= -0.2 and x.max() <= 0.2 and x.std() > 0.1
    assert set(np.unique(side)) == {-1.0, 1.0} and abs(side.mean()) < 0.1
    np.testing.assert_array_equal(states.obs[:, 1], 0.0)
    np.testing.assert_array_equal(states.obs[:, 2], 0.0)  # the start is outside the zone


def _placed(env, key, x, v, side):
    s = env.reset(key)
    info = dict(s.info, side=jnp.asarray(side, jnp.float32))
    data = s.pipeline_state.replace(qpos=jnp.array([x], jnp.float32), qvel=jnp.array([v], jnp.float32))
    return s.replace(pipeline_state=data, info=info)


def _visit_zone_then_place(env, step, key, x, v, side):
    """One step inside the blue zone, then the car moved to (x, v): a later arrival counts the visit."""
    s = step(_placed(env, key, 0.5, 0.0, side), jnp.array([0.0]))
    assert bool(s.info["visited_zone"]) and float(s.done) == 0.0
    return s.replace(pipeline_state=s.pipeline_state.replace(qpos=jnp.array([x]), qvel=jnp.array([v])))


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_rewards_termination_and_expert(car_flag, side):
    # The default rule (the authors'): green pays only after a visit to the blue zone.
    key = jax.random.PRNGKey(0)
    step = jax.jit(car_flag.step)
    green, red = side, -side  # the flag positions, +1 or -1
    # An ordinary step: -0.01, not done.
    s = step(_placed(car_flag, key, 0.0, 0.0, side), jnp.array([1.0]))
    assert float(s.reward) == pytest.approx(-0.01) and float(s.done) == 0.0
    # Green without a visit: the episode ends with the step reward only, no success.
    s = step(_placed(car_flag, key, 0.99 * green, 0.07 * green, side), jnp.array([green]))
    assert float(s.done) == 1.0 and float(s.info["truncation"]) == 0.0
    assert float(s.reward) == pytest.approx(-0.01) and float(s.info["success"]) == 0.0
    # Green after a visit: 1 - 0.01 = 0.99 and success.
    s = step(_visit_zone_then_place(car_flag, step, key, 0.99 * green, 0.07 * green, side), jnp.array([green]))
    assert float(s.done) == 1.0 and float(s.info["truncation"]) == 0.0
    assert float(s.reward) == pytest.approx(0.99) and float(s.info["success"]) == 1.0
    # Red, visited or not: -1 - 0.01 = -1.01, no success, the end.
    for placed in (_placed(car_flag, key, 0.99 * red, 0.07 * red, side),
                   _visit_zone_then_place(car_flag, step, key, 0.99 * red, 0.07 * red, side)):
        s = step(placed, jnp.array([red]))
        assert float(s.reward) == pytest.approx(-1.01) and float(s.done) == 1.0 and float(s.info["success"]) == 0.0
    # State, observation and expert.
    s = _placed(car_flag, key, 0.45, 0.01, side)
    s = step(s, jnp.array([0.0]))
    np.testing.assert_allclose(s.info["privileged_state"], [0.46, 0.01, side], atol=1e-6)
    np.testing.assert_allclose(s.obs, [0.46, 0.01, side], atol=1e-6)  # inside the blue zone
    np.testing.assert_array_equal(s.info["expert_action"], [side])


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_any_arrival_pays_without_the_zone_rule(side):
    env = cj.make_env("car_flag", reward_requires_zone=False)
    step = jax.jit(env.step)
    key = jax.random.PRNGKey(0)
    s = step(_placed(env, key, 0.99 * side, 0.07 * side, side), jnp.array([side]))  # green, never visited
    assert float(s.done) == 1.0 and float(s.reward) == pytest.approx(0.99) and float(s.info["success"]) == 1.0
    s = step(_placed(env, key, -0.99 * side, -0.07 * side, side), jnp.array([-side]))  # red
    assert float(s.done) == 1.0 and float(s.reward) == pytest.approx(-1.01) and float(s.info["success"]) == 0.0


def _expert_episodes(env, num):
    """success, side and return of `num` expert episodes (160 steps, nothing after the end counts)."""
    def episode(key):
        def step(carry, _):
            s, alive, ret = carry
            s = env.step(s, s.info["expert_action"])
            ret = ret + alive * s.reward
            return (s, alive * (1.0 - s.done), ret), alive * s.info["success"]

        s0 = env.reset(key)
        (_, _, ret), success = jax.lax.scan(step, (s0, 1.0, 0.0), None, length=env.max_episode_steps)
        return success.sum(), s0.info["side"], ret

    return jax.jit(jax.vmap(episode))(jax.random.split(jax.random.PRNGKey(11), num))


def test_expert_succeeds_in_half_the_episodes(car_flag):
    # The expert drives straight to green: it passes the blue zone (0.3-0.7) only on its
    # way to green at +1, so it succeeds exactly when green is on the right.
    success, side, ret = map(np.asarray, _expert_episodes(car_flag, 1000))
    assert abs(success.mean() - 0.5) <= 0.04
    np.testing.assert_array_equal(success, side > 0)
    # Without the rule every expert episode succeeds.
    success_all, _, _ = _expert_episodes(cj.make_env("car_flag", reward_requires_zone=False), 200)
    np.testing.assert_array_equal(np.asarray(success_all), 1.0)


@pytest.mark.parametrize("x,seen", [(0.29, False), (0.31, True), (0.69, True), (0.71, False), (-0.5, False)])
def test_side_is_observed_only_in_the_blue_zone(car_flag, x, seen):
    s = jax.jit(car_flag.step)(_placed(car_flag, jax.random.PRNGKey(0), x, 0.0, -1.0), jnp.array([0.0]))
    assert float(s.obs[2]) == (-1.0 if seen else 0.0)


def test_time_limit_is_a_truncation(run):
    # Tiny alternating pushes keep the car near the start for the whole episode.
    actions = jnp.asarray(np.tile([0.3, -0.3], 80), jnp.float32)
    _, (x, v, obs, reward, done, success) = run(jax.random.PRNGKey(5), actions)
    done = np.asarray(done)
    assert done[:159].sum() == 0 and done[159] == 1.0
    np.testing.assert_allclose(np.asarray(reward), -0.01, atol=1e-7)


def test_env_properties_and_registry(car_flag):
    assert (car_flag.observation_size, car_flag.state_size, car_flag.action_size) == (3, 3, 1)
    assert car_flag.discrete is False and car_flag.max_episode_steps == 160
    with pytest.raises(ValueError, match="registered: block_picking, bumps_1d, bumps_2d, car_flag"):
        cj.make_env("car_flagg")
