"""Bumps-1D and Bumps-2D: MJX finger physics against the angle table derived from docs/method.md#bumps-1d,
pushes, experts over every (1D) or sampled (2D) layout, encodings and time limits.

The table (docs/method.md#bumps-1d): a soft finger that moves onto a bump is deflected against the move
(left when arriving from the left, right when arriving from the right); it is neutral on
free cells; a move blocked by the wall, or Stay, leaves it as it was. In Bumps-2D the
bigger bump deflects past 0.2 rad (classes 0/4), the smaller one less (classes 1/3).

Every env step runs 30 MJX substeps, so the tests batch their scenarios: each env's
vmapped step is compiled once for a fixed batch of N scenarios.
"""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import cosil_jax as cj
from envs_mjx import bumps_1d as b1d
from envs_mjx import bumps_2d as b2d

N = 32


class Batched:
    """One env with its vmapped reset_to and step, jitted once for batches of N."""

    def __init__(self, name):
        self.env = cj.make_env(name)
        self.reset_to = jax.jit(jax.vmap(self.env.reset_to))
        self.step = jax.jit(jax.vmap(self.env.step))

    def run(self, starts, bumps, actions):
        """Rolls out per-scenario action lists (padded by repeating the last action);
        returns the states after each step, as numpy pytrees."""
        starts, bumps = _pad(np.asarray(starts)), _pad(np.asarray(bumps))
        steps = max(len(a) for a in actions)
        table = _pad(np.array([list(a) + [a[-1]] * (steps - len(a)) for a in actions], np.int32))
        state = self.reset_to(jnp.asarray(starts, jnp.int32), jnp.asarray(bumps, jnp.int32))
        states = [jax.device_get(state)]
        for t in range(steps):
            state = self.step(state, jnp.asarray(table[:, t]))
            states.append(jax.device_get(state))
        return states


def _pad(x):
    assert len(x) <= N
    return np.concatenate([x, np.repeat(x[-1:], N - len(x), axis=0)])


@pytest.fixture(scope="module")
def bumps1():
    return Batched("bumps_1d")


@pytest.fixture(scope="module")
def bumps2():
    return Batched("bumps_2d")


def expected_1d(x, bumps, actions):
    """Finger classes after each soft move, from the table."""
    out, finger = [], b1d.NEUTRAL
    for a in actions:
        d = 1 if a >= b1d.RIGHT_SOFT else -1
        nx = min(max(x + d, 0), b1d.NUM_CELLS - 1)
        if nx != x:
            finger = (b1d.LEFT if d > 0 else b1d.RIGHT) if nx in bumps else b1d.NEUTRAL
        x = nx
        out.append(finger)
    return out


def test_1d_finger_angle_table_for_every_start_gap_and_direction(bumps1):
    rng = np.random.default_rng(0)
    layouts = [(2, 4), (5, 12), (3, 10), (6, 8)]
    starts, lays, actions = [], [], []
    for lay in layouts:
        for low, high in np.asarray(b1d.start_gap_bounds(jnp.asarray(lay))):
            for action in (b1d.RIGHT_SOFT, b1d.LEFT_SOFT):  # straight runs onto, over and past
                starts.append(int(rng.integers(low, high + 1)))
                lays.append(lay)
                actions.append([action] * 14)
    for _ in range(N - len(starts)):  # random soft walks, with reversals on bumps
        lay = layouts[int(rng.integers(len(layouts)))]
        starts.append(int(rng.choice([c for c in range(15) if c not in lay])))
        lays.append(lay)
        actions.append(list(rng.choice([b1d.LEFT_SOFT, b1d.RIGHT_SOFT], 14)))
    states = bumps1.run(starts, lays, actions)
    got = np.stack([s.info["finger"] for s in states[1:]], axis=1)
    for i in range(len(starts)):
        assert got[i].tolist() == expected_1d(starts[i], lays[i], actions[i]), (starts[i], lays[i], actions[i])
    assert not np.any(np.stack([s.done for s in states]))  # soft moves never push
    on_bump = got == b1d.LEFT
    hinge = np.stack([s.pipeline_state.qpos[:, 1] for s in states[1:]], axis=1)
    assert np.all(hinge[on_bump] < -0.2) and np.all(np.abs(hinge[got == b1d.NEUTRAL]) < 0.05)


def test_1d_pushes_move_exactly_one_bump_by_one_cell(bumps1):
    ls, lh, rs, rh = b1d.LEFT_SOFT, b1d.LEFT_HARD, b1d.RIGHT_SOFT, b1d.RIGHT_HARD
    bumps = (4, 9)
    cases = [  # (start, actions, expected bumps after the last action or None, reward)
        (2, [rs, rh], (5, 9), 0.0),  # neutral, bump1 ahead: pushed right (bump1 pays nothing)
        (2, [rs, rs, rh], (5, 9), 0.0),  # resting on bump1 leaning left: pushed right
        (6, [ls, lh], (3, 9), 0.0),  # hard left into bump1
        (11, [ls, ls, lh], (4, 8), 0.0),  # resting on bump2 leaning right: pushed left
        (11, [ls, ls, rh], None, 0.0),  # leaning right on bump2, hard right: moves off, no push
        (8, [rh], None, 0.0),  # the first action is always soft: rides onto bump2, no push
        (0, [rs] * 8 + [rh], (4, 10), 1.0),  # from the left gap: paid
        (6, [rs, rs, rh], (4, 10), 0.0),  # straight run from between: push at step 3 = b2 - x0, withheld
        (8, [rs, rh], (4, 10), 1.0),  # x0 = b2 - 1: soft onto bump2, then pushed at step 2 != 1: paid
        (6, [rs, rs, rs, rh], (4, 10), 1.0),  # onto bump2 and pushed from it at step 4 != 3: paid
        (6, [ls, rs, rs, rs, rh], (4, 10), 1.0),  # looked left first: paid
        (11, [ls, ls, ls, rh], (4, 10), 1.0),  # from the right gap, over bump2 and back
    ]
    states = bumps1.run([c[0] for c in cases], [bumps] * len(cases), [c[1] for c in cases])
    for i, (start, actions, expected, reward) in enumerate(cases):
        final = jax.tree.map(lambda x: x[i], states[len(actions)])
        before = jax.tree.map(lambda x: x[i], states[len(actions) - 1])
        if expected is None:
            assert final.info["bumps"].tolist() == list(bumps) and final.done == 0, i
            continue
        assert final.info["bumps"].tolist() == list(expected), i
        assert final.done == 1 and final.reward == reward and final.info["success"] == reward, i
        assert not before.done, i  # the push, not an earlier step, ended the episode
        moved = np.asarray(final.pipeline_state.mocap_pos[:, 0] - before.pipeline_state.mocap_pos[:, 0])
        np.testing.assert_allclose(np.sort(np.abs(moved)), [0.0, b1d.CELL], atol=1e-6)
    first = jax.tree.map(lambda x: x[5], states[1])
    assert first.info["last_action"] == rs and first.info["finger"] == b1d.LEFT


def test_1d_expert_pushes_the_right_bump_from_every_layout_and_start(bumps1):
    cases = [(x, (int(a), int(b))) for a, b in b1d.LAYOUTS for x in range(15) if x not in (a, b)]
    assert len(b1d.LAYOUTS) == 39 and len(cases) == 39 * 13
    for chunk in range(0, len(cases), N):
        part = cases[chunk:chunk + N]
        state = bumps1.reset_to(jnp.asarray(_pad(np.array([c[0] for c in part]))),
                                jnp.asarray(_pad(np.array([c[1] for c in part]))))
        done, end_bumps, end_reward = np.zeros(N, bool), np.zeros((N, 2), int), np.zeros(N)
        for _ in range(16):
            state = bumps1.step(state, state.info["expert_action"])
            ends = (np.asarray(state.done) > 0) & ~done  # the raw env keeps stepping after done
            end_bumps[ends], end_reward[ends] = np.asarray(state.info["bumps"])[ends], np.asarray(state.reward)[ends]
            done |= ends
            if done.all():
                break
        for i, (x, (a, b)) in enumerate(part):
            assert done[i] and end_bumps[i].tolist() == [a, b + 1], (x, a, b)
            # Only the push at step b - x from between the bumps goes unpaid; from x = b - 1
            # the expert's first move is soft, rides onto bump2, so its push comes later.
            assert end_reward[i] == (0.0 if a < x < b - 1 else 1.0), (x, a, b)


def test_1d_encodings_and_time_limit(bumps1):
    states = bumps1.run([0, 6], [(3, 8), (3, 8)], [[b1d.LEFT_SOFT] * 100, [b1d.LEFT_HARD] * 100])
    first = jax.tree.map(lambda x: x[1], states[0])
    np.testing.assert_allclose(first.obs, [6 / 14, 0.5, -1 / 3], atol=1e-6)
    np.testing.assert_allclose(first.info["privileged_state"], [6 / 14, 0.5, 3 / 14, 8 / 14], atol=1e-6)
    assert first.info["expert_action"] == b1d.RIGHT_SOFT and first.info["expert_action"].dtype == np.int32
    after = jax.tree.map(lambda x: x[1], states[1])  # moved soft-left to cell 5 (the first action is soft)
    np.testing.assert_allclose(after.obs, [5 / 14, 0.5, 0.0], atol=1e-6)
    # Env 0 sits against the left wall: never pushes, truncated at exactly 100 steps.
    done = np.array([s.done[0] for s in states])
    assert done[:100].sum() == 0 and done[100] == 1 and states[100].info["truncation"][0] == 1
    # Env 1 pushes bump1 left at its third action (left-soft, then left-hard twice).
    assert [s.done[1] for s in states[:4]] == [0, 0, 0, 1] and states[3].info["bumps"][1].tolist() == [2, 8]


def expected_2d(cell, bumps, actions):
    out, finger = [], b2d.NEUTRAL
    for a in actions:
        move = b2d.MOVES[a]
        new = tuple(int(c) for c in np.clip(np.asarray(cell) + move, 0, 3))
        if new != tuple(cell):
            positive = move.sum() > 0
            if new == tuple(bumps[0]):
                finger = 0 if positive else 4
            elif new == tuple(bumps[1]):
                finger = 1 if positive else 3
            else:
                finger = b2d.NEUTRAL
        cell = new
        out.append(finger)
    return out


def test_2d_finger_angle_table_and_the_bigger_bump(bumps2):
    rng = np.random.default_rng(1)
    starts, lays, actions = [], [], []
    for _ in range(N):
        lay = b2d.LAYOUTS[int(rng.integers(len(b2d.LAYOUTS)))]
        free = [c for c in b2d._CELLS if c not in {tuple(lay[0]), tuple(lay[1])}]
        starts.append(free[int(rng.integers(len(free)))])
        lays.append(lay)
        actions.append(list(rng.choice(4, 12)) if len(starts) % 4 else [0, 0, 0, 2, 2, 2, 1, 3, 1, 3, 1, 3])
    states = bumps2.run(starts, lays, actions)
    got = np.stack([s.info["finger"] for s in states[1:]], axis=1)
    seen = set()
    for i in range(N):
        expected = expected_2d(starts[i], [tuple(b) for b in lays[i]], actions[i])
        assert got[i].tolist() == expected, (starts[i], lays[i].tolist(), actions[i])
        seen |= set(expected)
    assert seen == {0, 1, 2, 3, 4}


def test_2d_expert_reaches_the_bigger_bump_and_stays(bumps2):
    resets = jax.jit(jax.vmap(bumps2.env.reset))(jax.random.split(jax.random.PRNGKey(5), N))
    state, paid, alive = resets, np.zeros(N), np.ones(N)
    for _ in range(8):  # at most 6 moves on a 4x4 grid, then Stay
        state = bumps2.step(state, state.info["expert_action"])
        paid += alive * np.asarray(state.reward)
        alive *= 1 - np.asarray(state.done)
    start, bumps = np.asarray(resets.info["cell"]), np.asarray(resets.info["bumps"])
    for i in range(N):
        # The path: along x to the big bump's column, then along y.
        path = [(x, start[i][1]) for x in _span(start[i][0], bumps[i][0][0])]
        path += [(bumps[i][0][0], y) for y in _span(start[i][1], bumps[i][0][1])]
        touches_small = tuple(bumps[i][1]) in path
        assert np.asarray(state.info["cell"][i]).tolist() == bumps[i][0].tolist()
        assert paid[i] == (1.0 if touches_small else 0.0), (start[i], bumps[i])
    first = jax.device_get(jax.tree.map(lambda x: x[0], resets))
    c, b = first.info["cell"], first.info["bumps"]
    np.testing.assert_allclose(first.obs, [c[0] / 3, c[1] / 3, 0.5, -0.25], atol=1e-6)
    np.testing.assert_allclose(first.info["privileged_state"], [c[0] / 3, c[1] / 3, 0.5, *(b.reshape(-1) / 3)],
                               atol=1e-6)


def _span(a, b):
    step = 1 if b >= a else -1
    return list(range(a, b + step, step))


def test_2d_time_limit(bumps2):
    states = bumps2.run([(0, 0)], [((3, 3), (1, 2))], [[b2d.STAY] * 100])
    done = np.array([s.done[0] for s in states])
    assert done[:100].sum() == 0 and done[100] == 1 and states[100].info["truncation"][0] == 1
