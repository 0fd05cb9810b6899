"""How well a LunarLander state expert lands, next to gymnasium's heuristic lander.

Runs each controller on the full 8-dim state in gymnasium's continuous LunarLander for
the same episodes (reset seeds 1000, 1001, ...) under SPEC's 160-step limit and
gymnasium's usual 1000, and prints per limit: the mean return, how many episodes ended
in a landing (the +100 bonus for coming to rest) or a crash (-100), the median episode
length and the mean height y when the episode ended.

Usage: python benchmarks/lunarlander_landers.py [EXPERT_DIR] [--episodes N]
(EXPERT_DIR defaults to the expert that ships in cosil_jax/experts/lunarlander.)
"""
import argparse
from pathlib import Path

import jax
import numpy as np
from gymnasium.envs.box2d.lunar_lander import heuristic

from cosil_jax.state_expert import load_expert, packaged_expert_dir
from envs_py.gym_factories import lunar_lander


def run_episodes(policy, limit: int, episodes: int) -> dict:
    returns, lengths, heights, landed, crashed = [], [], [], 0, 0
    env = lunar_lander(limit)
    for episode in range(episodes):
        obs, _ = env.reset(seed=1000 + episode)  # reseeds: the episode does not depend on the ones before
        total = 0.0
        for t in range(limit):
            obs, reward, terminated, truncated, _ = env.step(policy(obs, env))
            total += reward
            if terminated or truncated:
                break
        # A terminal step carries the +100 (at rest) or -100 (crash, out of bounds) on top
        # of a shaping term of a few units, so its sign tells the two apart.
        landed += bool(terminated and reward > 50)
        crashed += bool(terminated and reward < -50)
        returns.append(total)
        lengths.append(t + 1)
        heights.append(obs[1])
    env.close()
    return {"return": float(np.mean(returns)), "landed": landed, "crashed": crashed,
            "median_length": float(np.median(lengths)), "final_y": float(np.mean(heights))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("expert_dir", nargs="?", default=None)
    parser.add_argument("--episodes", type=int, default=50)
    args = parser.parse_args()
    directory = Path(args.expert_dir) if args.expert_dir else packaged_expert_dir("lunarlander")
    mu = jax.jit(load_expert(directory, 8, 2))
    label = f"expert {args.expert_dir}" if args.expert_dir else "packaged expert"
    controllers = {label: lambda obs, env: np.asarray(mu(obs)),
                   "gymnasium heuristic": lambda obs, env: heuristic(env.unwrapped, obs)}
    print(f"{args.episodes} episodes per row (reset seeds 1000-{999 + args.episodes})")
    print("| controller | step limit | mean return | landed | crashed | median length | final y |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for name, policy in controllers.items():
        for limit in (160, 1000):
            r = run_episodes(policy, limit, args.episodes)
            print(f"| {name} | {limit} | {r['return']:.1f} | {r['landed']} | {r['crashed']} | "
                  f"{r['median_length']:.0f} | {r['final_y']:.2f} |")


if __name__ == "__main__":
    main()
