"""How often the Bumps-2D state expert itself is paid: its imitation gap.

    python scripts/bumps_2d_expert.py [--episodes 1000]

The expert walks along x, then y, to the bigger bump and Stays there, whatever it has
touched; it is paid only when the smaller bump lies on that path. The script counts that
exactly over the reset distribution (a layout drawn uniformly from
envs_mjx.bumps_2d.LAYOUTS, then a start cell uniformly among the cells free of bumps),
then checks the count against the expert's episodes in the MJX env, from reset key 0.
"""
import argparse
from fractions import Fraction

import jax
import jax.numpy as jnp

import cosil_jax as cj
from envs_mjx.bumps_2d import GRID, LAYOUTS


def expert_path(start, target) -> list:
    """The cells the expert enters on its way from start to target: x first, then y."""
    (x, y), path = start, []
    while x != target[0]:
        x += 1 if target[0] > x else -1
        path.append((x, y))
    while y != target[1]:
        y += 1 if target[1] > y else -1
        path.append((x, y))
    return path


def exact_success() -> Fraction:
    cells = [(x, y) for x in range(GRID) for y in range(GRID)]
    total = Fraction(0)
    for bigger, smaller in (tuple(map(tuple, layout)) for layout in LAYOUTS):
        starts = [c for c in cells if c not in (bigger, smaller)]
        total += Fraction(sum(smaller in expert_path(s, bigger) for s in starts), len(starts))
    return total / len(LAYOUTS)


def rollout_success(episodes: int) -> tuple[float, float]:
    """Success rate and mean length of the expert's episodes in the env."""
    env = cj.make_env("bumps_2d")

    def run(key):
        state = jax.vmap(env.reset)(jax.random.split(key, episodes))

        def step(carry, _):
            state, alive = carry
            state = jax.vmap(env.step)(state, state.info["expert_action"])
            return (state, alive * (1.0 - state.done)), (alive * state.info["success"], alive)

        _, (paid, alive) = jax.lax.scan(step, (state, jnp.ones(episodes)), None, length=env.max_episode_steps)
        return jnp.mean(jnp.sum(paid, axis=0) > 0), jnp.mean(jnp.sum(alive, axis=0))

    success, length = jax.jit(run)(jax.random.key(0))
    return float(success), float(length)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=1000)
    args = parser.parse_args()
    exact = exact_success()
    print(f"exact, over {len(LAYOUTS)} layouts and their free starts: {exact} = {float(exact):.4f}")
    success, length = rollout_success(args.episodes)
    stderr = (float(exact) * (1 - float(exact)) / args.episodes) ** 0.5
    print(f"in the env, {args.episodes} episodes: success {success:.3f} (exact +- 1 s.e. {float(exact):.3f} +- "
          f"{stderr:.3f}), mean length {length:.1f} steps")


if __name__ == "__main__":
    main()
