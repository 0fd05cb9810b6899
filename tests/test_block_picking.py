"""Block-Picking: the pybullet scene's mechanics, the waypoint expert, and the bridge."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

pytest.importorskip("pybullet")

import cosil_jax as cj  # noqa: E402
from envs_py import block_picking as bp  # noqa: E402
from envs_py import block_picking_sim as sim  # noqa: E402


@pytest.fixture(scope="module")
def scene():
    s = sim.BlockPickingSim()
    yield s
    s.close()


def state(obs):
    return obs[-sim.STATE_SIZE:]


def act(g, dx=0.0, dy=0.0, dz=0.0):
    """The env's action for openness g and moves in metres."""
    return np.array([2 * g - 1, dx / 0.05, dy / 0.05, dz / 0.05])


def test_action_moves_the_fingertips_by_five_centimetres_and_clips_to_the_workspace(scene):
    obs, _ = scene.reset(seed=3)
    start = state(obs)[:3]
    obs, *_ = scene.step(act(1.0, dx=0.05))
    moved = state(obs)[:3] - start
    np.testing.assert_allclose(moved, [0.05, 0.0, 0.0], atol=2e-3)
    for _ in range(12):
        obs, *_ = scene.step(act(1.0, dx=0.05, dz=0.05))
    tip = state(obs)[:3]
    assert tip[0] == pytest.approx(0.7, abs=2e-3) and tip[2] == pytest.approx(0.25, abs=2e-3)
    assert state(obs)[3] == 1.0  # g = (a0 + 1) / 2 with a0 = 1


def test_same_seed_same_episode_and_the_movable_block_from_the_seed():
    a, b = sim.BlockPickingSim(), sim.BlockPickingSim()
    first = [a.reset(seed=s)[0] for s in (5, 6, 5)]
    np.testing.assert_array_equal(first[0], first[2])
    assert not np.array_equal(first[0], first[1])
    actions = np.random.default_rng(0).uniform(-1, 1, (10, 4))
    a.reset(seed=9), b.reset(seed=9)
    for action in actions:
        np.testing.assert_array_equal(a.step(action)[0], b.step(action)[0])
    movable = {int(state(a.reset(seed=s)[0])[-1]) for s in range(20)}
    assert movable == {0, 1}
    alternate = sim.BlockPickingSim(movable="alternate")
    assert [int(state(alternate.reset(seed=1)[0])[-1]) for _ in range(4)] == [0, 1, 0, 1]
    for s in (a, b, alternate):
        s.close()


def _pixel(scene, point):
    """(row, column) of a world point in the camera image, from the scene's own view and
    projection matrices (pybullet's are column-major)."""
    view = np.asarray(scene._view).reshape(4, 4).T
    projection = np.asarray(scene._projection).reshape(4, 4).T
    clip = projection @ view @ np.append(point, 1.0)
    x, y = clip[:2] / clip[3]
    return int((1 - y) / 2 * sim.IMAGE), int((x + 1) / 2 * sim.IMAGE)


def test_height_map_shows_both_blocks_where_they_are(scene):
    for seed in (0, 1, 2):
        obs, _ = scene.reset(seed=seed)
        heights = obs[: sim.IMAGE * sim.IMAGE].reshape(sim.IMAGE, sim.IMAGE)
        s = state(obs)
        assert 0.0 <= heights.min() and heights.max() <= sim.MAX_HEIGHT
        for block in (s[5:8], s[8:11]):  # a block's top, 4 cm up, sits where the camera projects it
            row, col = _pixel(scene, block + [0, 0, sim.BLOCK_HALF])
            assert heights[row, col] == pytest.approx(2 * sim.BLOCK_HALF, abs=2e-3)
        # The two 4 cm blocks cover about 7x7 pixels each (0.46 m across 84 pixels); the
        # table, most of the image, reads 0; the gripper, higher, is nearer the camera.
        assert 2 * 25 <= np.sum(np.abs(heights - 2 * sim.BLOCK_HALF) < 0.005) <= 2 * 80
        assert np.mean(heights < 1e-3) > 0.8


def test_a_closed_gripper_pressing_on_a_block_holds_nothing(scene):
    obs, _ = scene.reset(seed=11)
    block = state(obs)[5:8]
    for _ in range(8):
        tip = state(obs)[:3]
        obs, *_ = scene.step(act(0.0, *np.clip(block[:2] - tip[:2], -0.05, 0.05), np.clip(0.1 - tip[2], -0.05, 0.05)))
    for _ in range(3):  # down onto the block's top, fingers closed
        obs, *_ = scene.step(act(0.0, dz=-0.05))
    assert state(obs)[2] > 2 * sim.BLOCK_HALF - 0.005  # stopped on the block, not beside it
    assert state(obs)[4] == 0.0 and obs[sim.IMAGE * sim.IMAGE] == 0.0
    obs, *_ = scene.step(act(0.0, dz=0.05))  # the move counts from where the tip is, not from the command
    assert state(obs)[2] > 2 * sim.BLOCK_HALF + 0.04


def _grasp_and_lift(scene, which: str):
    """Scripted: centre over a block, descend, close, lift for 4 steps. Returns the
    holding flags and rewards of the lift steps and the block's final height."""
    obs, _ = scene.reset(seed=11)
    s = state(obs)
    movable = int(s[-1])
    index = movable if which == "movable" else 1 - movable
    block = s[5 + 3 * index: 8 + 3 * index]
    for _ in range(8):
        tip = state(obs)[:3]
        obs, *_ = scene.step(act(1.0, *np.clip(block[:2] - tip[:2], -0.05, 0.05), np.clip(0.12 - tip[2], -0.05, 0.05)))
    for _ in range(4):
        tip = state(obs)[:3]
        obs, *_ = scene.step(act(1.0, 0, 0, np.clip(bp.GRASP_Z - tip[2], -0.05, 0.05)))
    obs, *_ = scene.step(act(0.0))
    grasped = state(obs)[4]
    holding, rewards = [], []
    for _ in range(4):
        obs, reward, terminated, *_ = scene.step(act(0.0, dz=0.05))
        holding.append(state(obs)[4])
        rewards.append(reward)
        if terminated:
            break
    return grasped, holding, rewards, state(obs)[5 + 3 * index + 2]


def test_only_the_movable_block_lifts_and_the_fixed_one_slips_out(scene):
    grasped, holding, rewards, z = _grasp_and_lift(scene, "movable")
    assert grasped == 1.0 and rewards[-1] == 1.0 and z > sim.LIFT_HEIGHT
    grasped, holding, rewards, z = _grasp_and_lift(scene, "fixed")
    assert grasped == 1.0  # closing on either block feels like a grasp...
    assert holding[-1] == 0.0 and sum(rewards) == 0.0  # ...but lifting tells them apart
    assert z == pytest.approx(sim.BLOCK_HALF, abs=1e-3)


def test_expert_picks_the_movable_block():
    """The waypoint expert from the privileged state alone; the 200-episode rate is in
    benchmarks/block_picking.py (docs/results/block_picking.md)."""
    scene = sim.BlockPickingSim()
    mu = jax.jit(bp.expert_action)
    wins = 0
    for seed in range(20):
        obs, _ = scene.reset(seed=1000 + seed)
        for _ in range(sim.MAX_EPISODE_STEPS):
            obs, reward, terminated, truncated, _ = scene.step(np.asarray(mu(state(obs))))
            if terminated or truncated:
                break
        wins += reward > 0
    scene.close()
    assert wins == 20


def _bridge_run(num_workers: int):
    env = cj.make_env("block_picking", num_workers=num_workers)
    n = 3

    def go(key):
        s = jax.vmap(env.reset)(jax.random.split(key, n))

        def step(s, k):
            use_expert = jax.random.uniform(k) < 0.5
            a = jnp.where(use_expert, s.info["expert_action"], jax.random.uniform(k, (n, 4), minval=-1, maxval=1))
            s = jax.vmap(env.step)(s, a)
            out = (s.obs, s.reward, s.done, s.info["success"], s.info["privileged_state"])
            s = jax.vmap(lambda d, st, kk: cj.envs.adapters.reset_if(env, d, st, kk))(s.done > 0, s, jax.random.split(k, n))
            return s, out

        return jax.lax.scan(step, s, jax.random.split(key, 40))[1]

    out = jax.device_get(jax.jit(go)(jax.random.key(0)))
    env.base.close()
    return env, out


def test_two_worker_processes_equal_stepping_in_process_bit_for_bit():
    env, here = _bridge_run(0)
    _, workers = _bridge_run(2)
    for a, b in zip(here, workers):
        np.testing.assert_array_equal(a, b)
    obs, reward, done, success, privileged = here
    assert obs.dtype == np.uint8 and obs.shape == (40, 3, sim.IMAGE * sim.IMAGE + 2)
    assert privileged.shape == (40, 3, sim.STATE_SIZE) and env.state_size == sim.STATE_SIZE
    assert np.sum(done) >= 1
    # Success exactly when the movable block is above the lift height (from the state).
    movable_z = np.where(privileged[..., 11] > 0.5, privileged[..., 10], privileged[..., 7])
    np.testing.assert_array_equal(success > 0, movable_z > sim.LIFT_HEIGHT)
    assert np.sum(success) >= 1
    # The agent's flags are the state's holding flag and the reward of the same step.
    np.testing.assert_array_equal(obs[..., -2], privileged[..., 4].astype(np.uint8))
    np.testing.assert_array_equal(obs[..., -1], reward.astype(np.uint8))


def test_bad_option_is_refused_before_any_worker_starts():
    with pytest.raises(ValueError, match="movable must be 'random' or 'alternate', got 'left'"):
        cj.make_env("block_picking", movable="left")
