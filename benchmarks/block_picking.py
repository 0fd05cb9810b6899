"""Block-Picking on the host: the waypoint expert's success rate, env steps/s in this
process and with worker processes (through the bridge, as training steps them), and one
jitted COSIL update at B=32 episodes of 51 rows with float32 and bfloat16 matmuls.

    python benchmarks/block_picking.py [--episodes 200] [--envs 8] [--workers 2]
"""
import argparse
import time

import jax
import jax.numpy as jnp
import numpy as np
from throughput import timed_interleaved  # benchmarks/throughput.py (this script's folder)

import cosil_jax as cj
from envs_py import block_picking as bp
from envs_py.block_picking_sim import BlockPickingSim


def expert_success(episodes: int, movable: str = "random") -> tuple[float, float]:
    """Success rate and mean length of the expert's episodes, seeds 0..episodes-1."""
    sim, mu = BlockPickingSim(movable), jax.jit(bp.expert_action)
    wins, lengths = 0, []
    for seed in range(episodes):
        obs, _ = sim.reset(seed=seed)
        for t in range(1, 51):
            obs, reward, terminated, truncated, _ = sim.step(np.asarray(mu(obs[-12:])))
            if terminated or truncated:
                break
        wins += reward > 0
        lengths.append(t)
    sim.close()
    return wins / episodes, float(np.mean(lengths))


def env_steps_per_second(num_envs: int, num_workers: int, steps: int = 50) -> float:
    """Env steps/s of random actions through the bridge, finished episodes reset in place."""
    env = cj.make_env("block_picking", num_workers=num_workers)

    def run(key):
        state = jax.vmap(env.reset)(jax.random.split(key, num_envs))

        def step(s, k):
            a = jax.random.uniform(k, (num_envs, 4), minval=-1, maxval=1)
            s = jax.vmap(env.step)(s, a)
            s = jax.vmap(lambda d, st, kk: cj.envs.adapters.reset_if(env, d, st, kk))(s.done > 0, s, jax.random.split(k, num_envs))
            return s, s.reward

        return jax.lax.scan(step, state, jax.random.split(key, steps))[1]

    go = jax.jit(run)
    jax.block_until_ready(go(jax.random.key(0)))
    start = time.perf_counter()
    jax.block_until_ready(go(jax.random.key(1)))
    seconds = time.perf_counter() - start
    env.base.close()
    return num_envs * steps / seconds


def update_ms(repeats: int = 10) -> dict:
    """Median ms of one COSIL update (the config's networks: Nature CNN, GRU(128)) on a
    batch of 32 full-length episodes, float32 against bfloat16 operands, calls alternated."""
    from cosil_jax.algorithms.registry import get_algorithm
    from cosil_jax.core.batch import Batch
    from cosil_jax.nets.networks import networks_for_env
    from cosil_jax.training.learner import make_learner

    env = cj.make_env("block_picking")
    fns = {}
    for dtype in ("float32", "bfloat16"):
        cfg = cj.load_config("configs/block_picking/cosil.yaml", {"network.matmul_dtype": dtype, "train.length_buckets": 1})
        learner = make_learner(networks_for_env(cfg.network, env), cfg, get_algorithm(cfg.algo.name),
                               env.max_episode_steps)
        key, rows = jax.random.key(0), env.max_episode_steps + 1
        batch = Batch(obs=jax.random.randint(key, (32, rows, env.observation_size), 0, 255).astype(jnp.uint8),
                      state=jnp.zeros((32, rows, env.state_size)), action=jnp.zeros((32, rows, 4)),
                      reward=jnp.zeros((32, rows)), terminal=jnp.zeros((32, rows)),
                      expert_action=jnp.zeros((32, rows, 4)), length=jnp.full((32,), env.max_episode_steps, jnp.int32))
        update, state = jax.jit(learner.update), learner.init(key)
        fns[dtype] = lambda update=update, state=state, batch=batch, key=key: update(state, batch, key, jnp.float32(0.5))
    env.base.close()
    return {name: 1e3 * median for name, (_, median) in timed_interleaved(fns, repeats).items()}


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--envs", type=int, default=8)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    rate, length = expert_success(args.episodes)
    print(f"expert: {rate:.3f} success over {args.episodes} episodes (seeds 0-{args.episodes - 1}), "
          f"mean length {length:.1f} steps")
    for workers in (0, args.workers):
        print(f"{args.envs} envs, {workers} workers: {env_steps_per_second(args.envs, workers):8.1f} env steps/s")
    for dtype, ms in update_ms().items():
        print(f"COSIL update, B=32, T=51, {dtype:8s} matmuls: {ms:7.1f} ms (median of 10 alternated calls)")


if __name__ == "__main__":
    main()
