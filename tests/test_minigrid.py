"""Minigrid-Memory and -Crossing against the `minigrid` package, step by step.

A layout is copied from minigrid into our state: minigrid generates it (reset with a
seed), and we read its grid's object types (Grid.encode()[..., 0]), the agent's pose,
and the end cells (MemoryEnv.success_pos / failure_pos; CrossingEnv's goal) into
GridEnv.reset_to. Both then take the same actions; after an episode ends both restart
the same layout (minigrid: reset with the same seed). Half the layouts get uniformly
random actions; the other half the expert's, with a random action instead 30% of the
time, so that episodes also end at the objects and the goal, not only at the time limit.
"""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from envs_jax import _minigrid
from envs_jax.minigrid_crossing import MinigridCrossing
from envs_jax.minigrid_memory import MinigridMemory

minigrid_envs = pytest.importorskip("minigrid.envs")
from minigrid.core.world_object import Wall  # noqa: E402

LAYOUTS, STEPS = 20, 500


def reference(task: str, num_crossings: int = 1):
    if task == "memory":
        return minigrid_envs.MemoryEnv(size=13, max_steps=100)
    if task == "memory_random":
        return minigrid_envs.MemoryEnv(size=13, random_length=True, max_steps=100)
    return minigrid_envs.CrossingEnv(size=9, num_crossings=num_crossings, obstacle_type=Wall, max_steps=100)


def copy_layout(ref) -> tuple:
    """Our reset_to arguments for the layout minigrid's env holds now."""
    u = ref.unwrapped
    grid = u.grid.encode()[..., 0]
    if hasattr(u, "success_pos"):
        target, trap = u.success_pos, u.failure_pos
    else:
        target, trap = u.goal_position, (0, 0)
    return grid, np.asarray(u.agent_pos), u.agent_dir, np.asarray(target), np.asarray(trap)


def reward_map(task: str, ref, reward: float, terminated: bool) -> float:
    """The seed's rewards from minigrid's events (its own reward is 1 - 0.9 t/T)."""
    if task == "crossing":
        return 1.0 if terminated else 0.0
    if not terminated:
        return -0.05
    return 5.0 if tuple(ref.unwrapped.agent_pos) == ref.unwrapped.success_pos else -5.0


def reference_run(task: str, env_kwargs: dict, seed: int, actions):
    ref = reference(task, **env_kwargs)
    ref.reset(seed=seed)
    layout = copy_layout(ref)
    views, poses, rewards, dones, truncs = [], [], [], [], []
    for a in actions:
        obs, reward, terminated, truncated, _ = ref.step(int(a))
        views.append(obs["image"])
        poses.append((*ref.unwrapped.agent_pos, ref.unwrapped.agent_dir))
        rewards.append(reward_map(task, ref, reward, terminated))
        dones.append(terminated or truncated)
        truncs.append(truncated and not terminated)
        if terminated or truncated:
            ref.reset(seed=seed)
    return layout, np.stack(views), np.array(poses), np.array(rewards), np.array(dones), np.array(truncs)


def ours_run(env, layout, actions):
    first = env.reset_to(*layout)

    def step(state, action):
        nxt = env.step(state, action)
        out = (nxt.obs, jnp.concatenate([nxt.pipeline_state.pos, nxt.pipeline_state.dir[None]]), nxt.reward,
               nxt.done, nxt.info["truncation"])
        return jax.tree.map(lambda a, b: jnp.where(nxt.done > 0, a, b), first, nxt), out

    return jax.lax.scan(step, first, actions)[1]


def mixed_actions(env, layout, key, steps):
    """Our expert's actions with a uniformly random one 30% of the time, on the layout."""
    first = env.reset_to(*layout)

    def step(state, k):
        k_pick, k_random = jax.random.split(k)
        action = jnp.where(jax.random.uniform(k_pick) < 0.3, jax.random.randint(k_random, (), 0, 3),
                           state.info["expert_action"])
        nxt = env.step(state, action)
        return jax.tree.map(lambda a, b: jnp.where(nxt.done > 0, a, b), first, nxt), action

    return jax.lax.scan(step, first, jax.random.split(key, steps))[1]


CASES = [("memory", {}, MinigridMemory()),
         ("crossing", {"num_crossings": 1}, MinigridCrossing(1)),
         ("crossing", {"num_crossings": 2}, MinigridCrossing(2)),
         ("crossing", {"num_crossings": 3}, MinigridCrossing(3))]


@pytest.mark.parametrize("task,kwargs,env", CASES, ids=["memory_s13", "crossing_n1", "crossing_n2", "crossing_n3"])
def test_same_views_poses_rewards_and_ends_as_minigrid(task, kwargs, env):
    actions = np.random.default_rng(0).integers(0, 3, (LAYOUTS, STEPS))
    for seed in range(1, LAYOUTS, 2):
        ref = reference(task, **kwargs)
        ref.reset(seed=seed)
        actions[seed] = np.asarray(jax.jit(mixed_actions, static_argnums=(0, 3))(
            env, jax.tree.map(jnp.asarray, copy_layout(ref)), jax.random.key(seed), STEPS))
    refs = [reference_run(task, kwargs, seed, actions[seed]) for seed in range(LAYOUTS)]
    layouts = jax.tree.map(lambda *xs: jnp.stack([jnp.asarray(x) for x in xs]), *[r[0] for r in refs])
    obs, pose, reward, done, trunc = jax.jit(jax.vmap(lambda lay, acts: ours_run(env, lay, acts)))(
        layouts, jnp.asarray(actions))
    for seed, (_, views, poses, rewards, dones, truncs) in enumerate(refs):
        np.testing.assert_array_equal(np.asarray(obs[seed]).reshape(views.shape), views, err_msg=f"layout {seed}")
        np.testing.assert_array_equal(np.asarray(pose[seed]), poses, err_msg=f"layout {seed}")
        np.testing.assert_allclose(np.asarray(reward[seed]), rewards, atol=1e-6, err_msg=f"layout {seed}")
        np.testing.assert_array_equal(np.asarray(done[seed]) > 0, dones, err_msg=f"layout {seed}")
        np.testing.assert_array_equal(np.asarray(trunc[seed]) > 0, truncs, err_msg=f"layout {seed}")
    # Episodes that ended at an object or the goal (done, not truncated): enough that the
    # ends' rewards and flags were compared, and the restarts after them.
    terminations = sum(int((r[4] & ~r[5]).sum()) for r in refs)
    assert terminations >= 5 * LAYOUTS


def test_first_view_equals_minigrid_reset():
    for task, kwargs, env in CASES:
        for seed in range(5):
            ref = reference(task, **kwargs)
            obs, _ = ref.reset(seed=seed)
            ours = env.reset_to(*copy_layout(ref))
            np.testing.assert_array_equal(np.asarray(ours.obs).reshape(7, 7, 3), obs["image"])


def _support(task, kwargs, env, samples):
    """Per-cell frequencies of each object type, and of the agent's start cell, over
    minigrid's layouts and over ours."""
    def features(grid, pos, target):
        size = grid.shape[0]
        start = np.zeros((size, size))
        start[pos[0], pos[1]] = 1
        aim = np.zeros((size, size))
        aim[target[0], target[1]] = 1
        return np.stack([grid == t for t in (_minigrid.WALL, _minigrid.KEY, _minigrid.BALL)] + [start, aim])

    ref = reference(task, **kwargs)
    theirs = []
    for seed in range(samples):
        ref.reset(seed=10_000 + seed)
        grid, pos, _, target, _ = copy_layout(ref)
        theirs.append(features(grid, pos, target))
    grid, pos, _, target, _ = jax.jit(jax.vmap(env.layout))(jax.random.split(jax.random.key(1), samples))
    ours = [features(*map(np.asarray, (g, p, t))) for g, p, t in zip(grid, pos, target)]
    return np.mean(theirs, 0), np.mean(ours, 0)


@pytest.mark.parametrize("task,kwargs,env", CASES + [("memory_random", {}, MinigridMemory(random_length=True))],
                         ids=["memory_s13", "crossing_n1", "crossing_n2", "crossing_n3", "memory_s13_random"])
def test_layout_distribution_matches_minigrid(task, kwargs, env):
    """Over 1500 layouts each, every cell holds a wall, key or ball, the start, and the
    target, as often in ours as in minigrid's (sampling error about 0.013 per cell)."""
    theirs, ours = _support(task, kwargs, env, 1500)
    assert np.max(np.abs(theirs - ours)) < 0.07


@pytest.mark.parametrize("env", [MinigridMemory(), MinigridMemory(random_length=True), MinigridCrossing(1),
                                 MinigridCrossing(2), MinigridCrossing(3)],
                         ids=["memory_s13", "memory_s13_random", "crossing_n1", "crossing_n2", "crossing_n3"])
def test_expert_succeeds_in_every_layout(env):
    """The BFS expert, acting on mu(s) alone, succeeds in 200 of 200 random layouts."""
    def episode(key):
        def step(carry, _):
            state, success = carry
            state = env.step(state, state.info["expert_action"])
            return (state, jnp.maximum(success, state.info["success"])), state.done

        (_, success), dones = jax.lax.scan(step, (env.reset(key), jnp.zeros(())), None, length=env.max_episode_steps)
        return success, jnp.argmax(dones)

    success, length = jax.jit(jax.vmap(episode))(jax.random.split(jax.random.key(0), 200))
    assert np.all(np.asarray(success) == 1.0)
    assert np.max(np.asarray(length)) < 40  # shortest paths: at most about two corridor lengths plus turns


def test_memory_target_is_in_front_of_the_object_that_matches_the_start_room():
    env = MinigridMemory()
    grid, pos, direction, target, trap = jax.vmap(env.layout)(jax.random.split(jax.random.key(5), 200))
    mid = env.size // 2
    for g, t, p in zip(np.asarray(grid), np.asarray(target), np.asarray(trap)):
        seen = g[1, mid - 1]
        beside = lambda cell: g[cell[0], cell[1] - 1] if cell[1] < mid else g[cell[0], cell[1] + 1]  # noqa: E731
        assert seen in (_minigrid.KEY, _minigrid.BALL)
        assert beside(t) == seen and beside(p) == _minigrid.KEY + _minigrid.BALL - seen


def test_memory_rewards_by_hand():
    """S13, agent at the corridor's end facing right: right turn, forward reaches the cell
    below (the target when the bottom object matches)."""
    env = MinigridMemory()
    grid, pos, direction, target, trap = env.layout(jax.random.key(3))
    state = env.reset_to(grid, jnp.array([11, 6]), 0, target, trap)  # in the passage, facing right (a wall)
    below = bool(np.all(np.asarray(target) == [11, 7]))
    state = env.step(state, _minigrid.RIGHT)  # now facing down
    assert float(state.reward) == pytest.approx(-0.05) and float(state.done) == 0.0
    state = env.step(state, _minigrid.FORWARD)
    assert float(state.reward) == (5.0 if below else -5.0)
    assert float(state.info["success"]) == float(below) and float(state.done) == 1.0
    assert float(state.info["truncation"]) == 0.0


def test_bad_sizes_are_refused():
    with pytest.raises(ValueError, match="odd"):
        MinigridMemory(size=12)
    with pytest.raises(ValueError, match=r"num_crossings must be in \[1, 6\]"):
        MinigridCrossing(7)
