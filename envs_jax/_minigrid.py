"""MiniGrid's mechanics in jnp: the grid, the agent's moves, its 7x7 egocentric view,
and the state expert's shortest path; shared by Minigrid-Memory and -Crossing.

Everything follows the `minigrid` package (3.x), which tests/test_minigrid.py checks step
by step against these functions:
- The grid is indexed [x, y] (x to the right, y down), as minigrid's Grid, and holds an
  object type per cell (minigrid's OBJECT_TO_IDX). Every object of these two tasks has a
  fixed colour (walls grey, the rest green) and state 0, so the type is the whole cell.
- Directions: 0 right, 1 down, 2 left, 3 up. Actions: 0 turn left, 1 turn right, 2 forward.
  Forward moves only onto an empty cell or the goal (keys and balls block, as walls do).
- The view is minigrid's gen_obs: the 7x7 cells ahead of the agent, rotated so that the
  agent faces up from the middle of the bottom row, cells off the grid read as walls;
  then minigrid's occlusion (Grid.process_vis: visibility spreads from the agent row by
  row, sideways and forward, and stops at walls), unseen cells encode as (0, 0, 0), and
  the agent's own cell as empty. The array is minigrid's image, [x, y, (type, colour, state)].
"""
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from brax.envs.base import Env, State
from jax import lax

# minigrid.core.constants
UNSEEN, EMPTY, WALL, KEY, BALL, GOAL = 0, 1, 2, 5, 6, 8
NUM_TYPES, NUM_COLOURS, NUM_STATES = 11, 6, 3  # OBJECT_TO_IDX, COLOR_TO_IDX, door states
GREEN, GREY = 1, 5
COLOUR_OF = np.zeros(NUM_TYPES, np.uint8)
COLOUR_OF[[WALL, KEY, BALL, GOAL]] = [GREY, GREEN, GREEN, GREEN]
DIR_VEC = np.array([[1, 0], [0, 1], [-1, 0], [0, -1]], np.int32)  # minigrid's DIR_TO_VEC
LEFT, RIGHT, FORWARD = 0, 1, 2
VIEW = 7  # minigrid's agent_view_size
VIEW_SHAPE = (VIEW, VIEW, 3)
UNREACHABLE = 10_000  # distance of cells from which the target cannot be reached


class GridState(NamedTuple):
    """One episode's world: the layout, the agent's pose, and the cells that end it."""

    grid: jax.Array  # [W, H] uint8 object types
    pos: jax.Array  # [2] int32 (x, y)
    dir: jax.Array  # [] int32
    target: jax.Array  # [2] int32: the cell that succeeds (Memory: before the match; Crossing: the goal)
    trap: jax.Array  # [2] int32: the cell that fails (Memory: before the other object); Crossing: (0, 0), a wall
    distance: jax.Array  # [W, H] int32 moves from each cell to the target (for the expert)


def cell(grid: jax.Array, xy: jax.Array) -> jax.Array:
    """The object type at xy; WALL off the grid."""
    width, height = grid.shape
    inside = (xy[..., 0] >= 0) & (xy[..., 0] < width) & (xy[..., 1] >= 0) & (xy[..., 1] < height)
    value = grid[jnp.clip(xy[..., 0], 0, width - 1), jnp.clip(xy[..., 1], 0, height - 1)]
    return jnp.where(inside, value, WALL).astype(jnp.uint8)


def can_enter(kind: jax.Array) -> jax.Array:
    """minigrid: forward moves onto an empty cell or one whose object can_overlap (the goal)."""
    return (kind == EMPTY) | (kind == GOAL)


def move(grid: jax.Array, pos: jax.Array, direction: jax.Array, action: jax.Array):
    """The pose after one action (minigrid's step for left, right, forward)."""
    ahead = pos + jnp.asarray(DIR_VEC)[direction]
    forward = (action == FORWARD) & can_enter(cell(grid, ahead))
    pos = jnp.where(forward, ahead, pos)
    direction = jnp.where(action == LEFT, (direction + 3) % 4, jnp.where(action == RIGHT, (direction + 1) % 4, direction))
    return pos, direction


def _visible(opaque: jax.Array) -> jax.Array:
    """minigrid's Grid.process_vis on a view of opacities [x, y], agent at (3, 6): the
    same passes in the same order (bottom row first; left to right, then right to left),
    unrolled, so that each step reads what the step before it marked."""
    rows = [jnp.zeros(VIEW, bool) for _ in range(VIEW)]
    rows[VIEW - 1] = rows[VIEW - 1].at[VIEW // 2].set(True)
    for j in reversed(range(VIEW)):
        row, above = [rows[j][i] for i in range(VIEW)], [rows[j - 1][i] for i in range(VIEW)] if j else None
        for order, step in ((range(0, VIEW - 1), 1), (reversed(range(1, VIEW)), -1)):
            for i in order:
                spreads = row[i] & ~opaque[i, j]
                row[i + step] = row[i + step] | spreads
                if above is not None:
                    above[i + step] = above[i + step] | spreads
                    above[i] = above[i] | spreads
        rows[j] = jnp.stack(row)
        if above is not None:
            rows[j - 1] = jnp.stack(above)
    return jnp.stack(rows, axis=1)  # [x, y]


def view(grid: jax.Array, pos: jax.Array, direction: jax.Array) -> jax.Array:
    """The agent's 7x7x3 uint8 view, exactly minigrid's obs["image"]."""
    i, j = np.meshgrid(np.arange(VIEW), np.arange(VIEW), indexing="ij")  # view cell [x, y]
    ahead, right = jnp.asarray(DIR_VEC)[direction], jnp.asarray(DIR_VEC)[(direction + 1) % 4]
    world = pos + (VIEW - 1 - j)[..., None] * ahead + (i - VIEW // 2)[..., None] * right
    kinds = cell(grid, world)
    seen = _visible(kinds == WALL)
    kinds = jnp.where(seen, kinds, UNSEEN).at[VIEW // 2, VIEW - 1].set(EMPTY)
    colours = jnp.asarray(COLOUR_OF)[kinds]
    return jnp.stack([kinds, colours, jnp.zeros_like(kinds)], axis=-1)


def distances(grid: jax.Array, target: jax.Array, blocked: jax.Array) -> jax.Array:
    """Breadth-first distances (in moves) from every cell to `target` over the cells the
    agent can enter, `blocked` [2] excluded (the trap; off-grid coordinates block nothing).
    Relaxed one ring per iteration until nothing changes."""
    width, height = grid.shape
    x, y = np.meshgrid(np.arange(width), np.arange(height), indexing="ij")
    open_ = can_enter(grid) & ~((x == blocked[0]) & (y == blocked[1]))
    start = jnp.where((x == target[0]) & (y == target[1]), 0, UNREACHABLE)

    def relax(d):
        padded = jnp.pad(d, 1, constant_values=UNREACHABLE)
        best = jnp.minimum(jnp.minimum(padded[:-2, 1:-1], padded[2:, 1:-1]), jnp.minimum(padded[1:-1, :-2], padded[1:-1, 2:]))
        return jnp.where(open_, jnp.minimum(d, best + 1), d)

    def changed(carry):
        return carry[1]

    def body(carry):
        d = carry[0]
        new = relax(d)
        return new, jnp.any(new != d)

    return lax.while_loop(changed, body, (start, jnp.array(True)))[0]


def expert_action(world: GridState) -> jax.Array:
    """mu(s): forward when the cell ahead is one move closer to the target, else a turn
    toward a neighbour that is (right first; a neighbour behind takes two turns)."""
    here = world.distance[world.pos[0], world.pos[1]]
    neighbours = world.pos + jnp.asarray(DIR_VEC)[(world.dir + jnp.arange(4)) % 4]  # ahead, right, behind, left
    width, height = world.grid.shape
    inside = jnp.all((neighbours >= 0) & (neighbours < jnp.array([width, height])), axis=-1)
    d = world.distance[jnp.clip(neighbours[:, 0], 0, width - 1), jnp.clip(neighbours[:, 1], 0, height - 1)]
    closer = inside & (d < here)
    return jnp.select([closer[0], closer[1], closer[3]], [FORWARD, RIGHT, LEFT], RIGHT).astype(jnp.int32)


class GridEnv(Env):
    """A MiniGrid task in the Brax protocol (reset/step on a brax State), 100 steps.

    Subclasses give the layout distribution (`layout`) and the rewards: STEP_REWARD on
    every step that reaches neither cell, TARGET_REWARD on reaching the target (success),
    TRAP_REWARD on reaching the trap; either ends the episode.

    The observation is the view flattened in minigrid's [x, y, channel] order, uint8
    (the buffer stores it so). The privileged state is the whole grid's object types
    (flattened [x, y]), the pose (x, y, dir), the target and the trap, uint8.
    """

    discrete = True
    action_size = 3
    observation_size = VIEW * VIEW * 3
    observation_dtype = jnp.uint8
    state_dtype = jnp.uint8
    max_episode_steps = 100
    backend = "jax"
    STEP_REWARD = 0.0
    TARGET_REWARD = 1.0
    TRAP_REWARD = 0.0

    def __init__(self, size: int):
        self.size = int(size)
        self.state_size = self.size * self.size + 7

    def layout(self, rng: jax.Array) -> tuple:
        """(grid [W, H], pos [2], dir [], target [2], trap [2]) of a random episode."""
        raise NotImplementedError

    def reset(self, rng: jax.Array):
        return self.reset_to(*self.layout(rng))

    def reset_to(self, grid, pos, direction, target, trap):
        """The first state of an episode on a given layout (tests copy minigrid's here)."""
        grid = jnp.asarray(grid, jnp.uint8)
        target, trap = jnp.asarray(target, jnp.int32), jnp.asarray(trap, jnp.int32)
        world = GridState(grid, jnp.asarray(pos, jnp.int32), jnp.asarray(direction, jnp.int32), target, trap,
                          distances(grid, target, trap))
        info = {"steps": jnp.zeros((), jnp.int32), "truncation": jnp.zeros(()), "success": jnp.zeros(())}
        return self._observe(world, info, reward=jnp.zeros(()), done=jnp.zeros(()))

    def step(self, state, action):
        world = state.pipeline_state
        action = jnp.clip(jnp.reshape(action, ()).astype(jnp.int32), 0, 2)
        pos, direction = move(world.grid, world.pos, world.dir, action)
        world = world._replace(pos=pos, dir=direction)
        success, trapped = jnp.all(pos == world.target), jnp.all(pos == world.trap)
        steps = state.info["steps"] + 1
        ended = success | trapped
        truncated = (steps >= self.max_episode_steps) & ~ended
        reward = jnp.where(success, self.TARGET_REWARD, jnp.where(trapped, self.TRAP_REWARD, self.STEP_REWARD))
        info = {"steps": steps, "truncation": truncated.astype(jnp.float32), "success": success.astype(jnp.float32)}
        return self._observe(world, info, reward=reward.astype(jnp.float32), done=(ended | truncated).astype(jnp.float32))

    def _observe(self, world: GridState, info: dict, reward, done):
        privileged = jnp.concatenate([world.grid.reshape(-1), world.pos.astype(jnp.uint8), world.dir.astype(jnp.uint8)[None],
                                      world.target.astype(jnp.uint8), world.trap.astype(jnp.uint8)])
        info = dict(info, privileged_state=privileged, expert_action=expert_action(world))
        obs = view(world.grid, world.pos, world.dir).reshape(-1)
        return State(pipeline_state=world, obs=obs, reward=reward, done=done, info=info)
