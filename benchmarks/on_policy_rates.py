"""Env steps per second of DPFRL beside recurrent PPO: the whole jitted run, one seed,
calls alternated in one process (best and median of --repeats, after a compiling call).

    python benchmarks/on_policy_rates.py [--domains car_flag bumps_1d minigrid_memory] [--steps 10240]

Each domain's configs/<domain>/{ppo,dpfrl}.yaml at --steps env steps (two evaluations of
4 episodes, so that evaluation weighs little). PPO's iteration is a rollout of the episode
limit in 16 envs and 16 minibatch updates; DPFRL's a 5-step rollout in 16 envs and one
A2C step, with 30 particles per env.
"""
import argparse
import math
import sys
from pathlib import Path

import jax

import cosil_jax as cj

sys.path.insert(0, str(Path(__file__).resolve().parent))
from throughput import timed_interleaved  # noqa: E402  (benchmarks/throughput.py)


def run_steps(domain: str, steps: int) -> int:
    """At least `steps`, two evaluations of whole iterations of both algorithms."""
    per = math.lcm(*(cj.load_config(f"configs/{domain}/{algo}.yaml").env_steps_per_iteration()
                     for algo in ("ppo", "dpfrl")))
    return math.ceil(steps / (2 * per)) * 2 * per


def run_of(domain: str, algo: str, steps: int):
    cfg = cj.load_config(f"configs/{domain}/{algo}.yaml", {
        "train.total_env_steps": steps, "train.eval_every": steps // 2, "train.num_eval_episodes": 4})
    train = jax.jit(cj.make_train(cfg))
    key = jax.random.PRNGKey(0)
    return lambda: train(key).metrics["env_steps"]


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--domains", nargs="+", default=["car_flag"])
    parser.add_argument("--steps", type=int, default=10240)
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args()
    print(f"{'domain':18s} {'algorithm':10s} {'best s':>8s} {'median s':>9s} {'env steps/s':>12s}")
    for domain in args.domains:
        steps = run_steps(domain, args.steps)
        times = timed_interleaved({algo: run_of(domain, algo, steps) for algo in ("ppo", "dpfrl")}, args.repeats)
        for algo, (best, median) in times.items():
            print(f"{domain:18s} {algo:10s} {best:8.1f} {median:9.1f} {steps / median:12.0f}")
        print(f"{domain:18s} dpfrl / ppo wall: {times['dpfrl'][1] / times['ppo'][1]:.1f}x")


if __name__ == "__main__":
    main()
