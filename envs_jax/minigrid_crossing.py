"""Minigrid-Crossing (docs/method.md#minigrid-memory-and-minigrid-crossing): find the gaps in walls the agent cannot see past, and
reach the goal in the far corner.

The layouts are minigrid's CrossingEnv with walls (MiniGrid-SimpleCrossingS9N1..N3:
size 9 and num_crossings N, kwargs): N of the candidate walls (vertical at x = 2, 4, ..,
horizontal at y = 2, 4, .., each across the whole room) drawn without replacement; a
path from the top-left room to the goal's, one crossing per wall in a random order of
"cross the next vertical wall" and "cross the next horizontal wall"; and in each wall one
gap, at a random cell of the room the path crosses it from. The agent starts at (1, 1)
facing right; the goal is at (size - 2, size - 2).

Rewards (the seed's, not minigrid's 1 - 0.9 t/T): 1 on reaching the goal, 0 otherwise;
100 steps.
"""
import jax
import jax.numpy as jnp
import numpy as np

from envs_jax._minigrid import EMPTY, GOAL, WALL, GridEnv


class MinigridCrossing(GridEnv):
    def __init__(self, num_crossings: int = 1, size: int = 9):
        if size % 2 != 1 or size < 5:
            raise ValueError(f"minigrid_crossing: size must be odd and at least 5, got {size}")
        candidates = 2 * len(range(2, size - 2, 2))
        if not 1 <= num_crossings <= candidates:
            raise ValueError(f"minigrid_crossing: num_crossings must be in [1, {candidates}] for size {size}, "
                             f"got {num_crossings}")
        super().__init__(size)
        self.num_crossings = int(num_crossings)

    def layout(self, rng: jax.Array):
        size, n = self.size, self.num_crossings
        lines = np.arange(2, size - 2, 2)  # wall positions; candidate k < len(lines) is vertical at x = lines[k]
        k_walls, k_path, k_gaps = jax.random.split(rng, 3)
        chosen = jax.random.permutation(k_walls, 2 * len(lines))[:n]
        picked = jnp.zeros(2 * len(lines), bool).at[chosen].set(True)
        vertical, horizontal = picked[: len(lines)], picked[len(lines):]
        # Room limits along x and y: 0, the chosen walls in order, then size - 1 (padding).
        limits_x = jnp.concatenate([jnp.zeros(1, jnp.int32), jnp.sort(jnp.where(vertical, lines, size - 1))])
        limits_y = jnp.concatenate([jnp.zeros(1, jnp.int32), jnp.sort(jnp.where(horizontal, lines, size - 1))])
        # The path: one "cross a vertical wall" per vertical wall, in a uniformly random order.
        crosses_vertical = jax.random.permutation(k_path, jnp.arange(n) < jnp.sum(vertical))
        x, y = np.meshgrid(np.arange(size), np.arange(size), indexing="ij")
        walls = (x == 0) | (x == size - 1) | (y == 0) | (y == size - 1)
        walls = walls | jnp.any((x[..., None] == lines) & vertical, -1) | jnp.any((y[..., None] == lines) & horizontal, -1)
        grid = jnp.where(walls, WALL, EMPTY).at[size - 2, size - 2].set(GOAL)
        room_x = room_y = jnp.zeros((), jnp.int32)
        for step, key in enumerate(jax.random.split(k_gaps, n)):
            across = crosses_vertical[step]
            lo = jnp.where(across, limits_y[room_y], limits_x[room_x]) + 1
            hi = jnp.where(across, limits_y[room_y + 1], limits_x[room_x + 1])
            along = jax.random.randint(key, (), lo, hi)
            gap = jnp.where(across, jnp.stack([limits_x[room_x + 1], along]), jnp.stack([along, limits_y[room_y + 1]]))
            grid = grid.at[gap[0], gap[1]].set(EMPTY)
            room_x, room_y = room_x + across, room_y + ~across
        goal = jnp.asarray([size - 2, size - 2])
        return grid, jnp.asarray([1, 1]), jnp.asarray(0), goal, jnp.zeros(2, jnp.int32)  # the trap: a wall corner
