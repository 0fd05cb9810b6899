"""Minigrid-Memory (docs/method.md#minigrid-memory-and-minigrid-crossing): look at the object in the start room, remember it, and walk
to its match at the end of the corridor.

The layouts are minigrid's MemoryEnv (MiniGrid-MemoryS{size}; S13 by default, as
MiniGrid-MemoryS13-v0): a 4-cell-wide start room on the left holding a key or a ball
(green) at (1, size//2 - 1); a corridor along row size//2 to column hallway_end (size - 3,
or drawn from [4, size - 3] with random_length, as the "Random" variants); a vertical
passage behind it with a key and a ball (in random order) above and below. The agent
starts facing right on the corridor's row at x drawn from [1, hallway_end]. The target is
the cell in front of the matching object, the trap the one in front of the other.

Rewards (the seed's, not minigrid's 1 - 0.9 t/T): -0.05 per step, +5 on reaching the
target, -5 on reaching the trap (those two steps pay +-5 alone); 100 steps.
"""
import jax
import jax.numpy as jnp
import numpy as np

from envs_jax._minigrid import BALL, EMPTY, KEY, WALL, GridEnv


class MinigridMemory(GridEnv):
    STEP_REWARD = -0.05
    TARGET_REWARD = 5.0
    TRAP_REWARD = -5.0

    def __init__(self, size: int = 13, random_length: bool = False):
        if size % 2 != 1 or size < 7:
            raise ValueError(f"minigrid_memory: size must be odd and at least 7 (as MiniGrid-MemoryS7..), got {size}")
        super().__init__(size)
        self.random_length = bool(random_length)

    def layout(self, rng: jax.Array):
        size, mid = self.size, self.size // 2
        k_end, k_x, k_obj, k_order = jax.random.split(rng, 4)
        end = jax.random.randint(k_end, (), 4, size - 2) if self.random_length else jnp.asarray(size - 3)
        x, y = np.meshgrid(np.arange(size), np.arange(size), indexing="ij")
        upper, lower = mid - 2, mid + 2
        walls = (
            (x == 0) | (x == size - 1) | (y == 0) | (y == size - 1)
            | (((y == upper) | (y == lower)) & (x >= 1) & (x <= 4))  # the start room's walls
            | (((y == upper + 1) | (y == lower - 1)) & (x >= 4) & (x < end))  # the corridor's
            | ((x == end) & (y != mid))
            | (x == end + 2)
        )
        grid = jnp.where(walls, WALL, EMPTY)
        seen = jnp.where(jax.random.bernoulli(k_obj), BALL, KEY)  # minigrid's _rand_elem([Key, Ball])
        top = jnp.where(jax.random.bernoulli(k_order), KEY, BALL)  # _rand_elem([[Ball, Key], [Key, Ball]])
        bottom = KEY + BALL - top
        grid = grid.at[1, mid - 1].set(seen).at[end + 1, mid - 2].set(top).at[end + 1, mid + 2].set(bottom)
        above, below = jnp.stack([end + 1, mid - 1]), jnp.stack([end + 1, mid + 1])
        match_top = seen == top
        target, trap = jnp.where(match_top, above, below), jnp.where(match_top, below, above)
        pos = jnp.stack([jax.random.randint(k_x, (), 1, end + 1), jnp.asarray(mid)])
        return grid, pos, jnp.asarray(0), target, trap
