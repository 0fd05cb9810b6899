"""Diagnostic, not part of the package: Stable-Baselines3's SAC with its default
settings, the reference's tool for its LunarLander expert (docs/method.md#lunarlander-p-and-lunarlander-v: SAC on the full
state, 500k steps), on continuous LunarLander under -P/-V's 160-step limit. It asks
whether the reference's recipe reaches the expert aim (>= 200 within 160 steps) that
`cosil train-expert` falls short of (the results pages (docs/results/)).

Evaluated like `cosil train-expert`: 16 deterministic episodes every 10k env steps
(reset seeds 10000 + env steps, ...), 100 episodes (reset seeds 0-99) at the end.
Writes OUT/metrics.csv and the model OUT/sac_lunarlander_160.zip.

Needs its own environment (PyTorch is not a cosil-jax dependency):
    python -m venv sb3venv && . sb3venv/bin/activate
    pip install torch==2.13.0 stable-baselines3 "gymnasium[box2d]==1.3.0"
    python scripts/sb3_lunarlander_expert.py 500000 runs/sb3
"""
import csv
import sys
import time

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import SAC
from stable_baselines3.common.callbacks import BaseCallback

STEPS_LIMIT = 160  # docs/method.md#lunarlander-p-and-lunarlander-v


def make_env():
    return gym.make("LunarLander-v3", continuous=True, max_episode_steps=STEPS_LIMIT)


def mean_return(model, episodes: int, first_seed: int) -> float:
    env, returns = make_env(), []
    for i in range(episodes):
        s, _ = env.reset(seed=first_seed + i)
        done, total = False, 0.0
        while not done:
            action, _ = model.predict(s, deterministic=True)
            s, reward, terminated, truncated, _ = env.step(action)
            total += reward
            done = terminated or truncated
        returns.append(total)
    return float(np.mean(returns))


class EvaluateEvery(BaseCallback):
    """Appends (env steps, mean return, wall seconds) to metrics.csv every `every` steps."""

    def __init__(self, out: str, every: int = 10_000):
        super().__init__()
        self.every, self.start = every, time.time()
        self.file = open(f"{out}/metrics.csv", "w", newline="")
        self.writer = csv.writer(self.file)
        self.writer.writerow(["env_steps", "eval/return", "wall_seconds"])

    def _on_step(self) -> bool:
        if self.num_timesteps % self.every == 0:
            score = mean_return(self.model, 16, 10_000 + self.num_timesteps)
            self.writer.writerow([self.num_timesteps, score, round(time.time() - self.start, 1)])
            self.file.flush()
        return True


def main(steps: int, out: str) -> None:
    torch.set_num_threads(1)  # leaves the other core to whatever else runs
    model = SAC("MlpPolicy", make_env(), seed=0, verbose=0)
    model.learn(steps, callback=EvaluateEvery(out))
    model.save(f"{out}/sac_lunarlander_160")
    print("final 100-episode mean return:", mean_return(model, 100, 0), flush=True)


if __name__ == "__main__":
    main(int(sys.argv[1]), sys.argv[2])
