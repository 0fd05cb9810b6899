"""How well a LunarLander state expert lands, next to gymnasium's heuristic lander.

Runs each controller on the full 8-dim state in gymnasium's continuous LunarLander for
the same episodes (reset seeds 1000, 1001, ...) under the task's 160-step limit and
gymnasium's usual 1000, and prints per limit: the mean return, how many episodes ended
in a landing (the +100 bonus for coming to rest) or a crash (-100), the median episode
length and the mean height y when the episode ended.

Besides the expert and gymnasium's heuristic it runs a descent controller: the
heuristic's attitude control with a target sink rate -clip(k y, vmin, vmax) instead of
its hover height. `--search` finds its parameters again: 600 random parameter sets,
each scored on 10 other episodes (reset seeds 2000-2009), the best one printed.

Usage: python scripts/lunarlander_landers.py [EXPERT_DIR] [--episodes N] [--search]
(EXPERT_DIR defaults to the expert that ships in cosil_jax/experts/lunarlander.)
"""
import argparse
from pathlib import Path

import jax
import numpy as np
from gymnasium.envs.box2d.lunar_lander import heuristic

from cosil_jax.envs.state_expert import load_expert, packaged_expert_dir
from envs_py.gym_factories import lunar_lander

# kx, kv, ka, kw: attitude gains; k, vmax, vmin, gain: sink rate; cut: engines off on contact.
DESCENT = (0.47937219699053885, 2.452183254241227, 0.42691836878281963, 0.5779549840596133,
           0.9447748966822314, 1.3403524318211348, 0.057649896678072174, 0.314280146305936, 0.0)
SEARCH_LOW = np.array([0.2, 0.5, 0.3, 0.5, 0.3, 0.3, 0.02, 0.3, 0])
SEARCH_HIGH = np.array([1.5, 3.0, 2.0, 3.0, 2.0, 1.5, 0.3, 3.0, 1])


def descent(s, params=DESCENT):
    kx, kv, ka, kw, k, vmax, vmin, gain, cut = params
    angle_todo = (np.clip(s[0] * kx + s[2] * kv, -0.4, 0.4) - s[4]) * ka - s[5] * kw
    hover_todo = (-np.clip(k * s[1], vmin, vmax) - s[3]) * gain
    if s[6] or s[7]:  # legs in contact
        angle_todo = 0 if cut else angle_todo
        hover_todo = -1.0 if cut else -s[3] * 0.5
    return np.clip([hover_todo * 20 - 1, -angle_todo * 20], -1, 1)


def search(sets: int = 600) -> None:
    rng = np.random.default_rng(0)
    scored = []
    for _ in range(sets):
        params = SEARCH_LOW + rng.random(9) * (SEARCH_HIGH - SEARCH_LOW)
        params[8] = round(params[8])
        r = run_episodes(lambda obs, env, p=params: descent(obs, p), 160, 10, first_seed=2000)
        scored.append((r["return"], params.tolist()))
    best_return, best = max(scored)
    print(f"best of {sets} on reset seeds 2000-2009: {best_return:.1f}; DESCENT = {tuple(best)}")


def run_episodes(policy, limit: int, episodes: int, first_seed: int = 1000) -> dict:
    returns, lengths, heights, landed, crashed = [], [], [], 0, 0
    env = lunar_lander(limit)
    for episode in range(episodes):
        obs, _ = env.reset(seed=first_seed + episode)  # reseeds: the episode does not depend on the ones before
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
    parser.add_argument("--search", action="store_true", help="search the descent controller's parameters")
    args = parser.parse_args()
    if args.search:
        return search()
    directory = Path(args.expert_dir) if args.expert_dir else packaged_expert_dir("lunarlander")
    mu = jax.jit(load_expert(directory, 8, 2))
    label = f"expert {args.expert_dir}" if args.expert_dir else "packaged expert"
    controllers = {label: lambda obs, env: np.asarray(mu(obs)),
                   "gymnasium heuristic": lambda obs, env: heuristic(env.unwrapped, obs),
                   "descent controller": lambda obs, env: descent(obs)}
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
