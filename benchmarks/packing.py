"""What packing the valid rows (train.pack_buckets, cosil_jax/nets/packing.py) saves on a
real buffer's length mix: the rows the per-step layers run on, and the update's time,
packed against unpacked, alternated in one run.

    python benchmarks/packing.py RUN_DIR/seed_0/resume [--pack-buckets 4] [--batches 8] [--rows-only]

RUN_DIR/seed_0/resume holds a run's saved training state (a run in progress keeps the
last two); its config is RUN_DIR/config.yaml. Batches are drawn from its buffer as
training draws them (B episodes, uniformly among finished ones).
"""
import argparse
import dataclasses
import time
from pathlib import Path

import jax
import numpy as np

import cosil_jax as cj
from cosil_jax.algorithms.registry import get_algorithm
from cosil_jax.storage import checkpoint
from cosil_jax.storage.bucketing import bucket_sizes, pack_sizes
from cosil_jax.storage.buffer import sample_episodes
from cosil_jax.training.learner import make_learner
from cosil_jax.training.train import networks_for, train_state_template


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("resume_dir", type=Path)
    parser.add_argument("--pack-buckets", type=int, default=4)
    parser.add_argument("--batches", type=int, default=8)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--rows-only", action="store_true", help="count rows; skip timing the updates")
    args = parser.parse_args()
    run_dir = args.resume_dir.parents[1]
    cfg = cj.load_config(run_dir / "config.yaml")
    state = checkpoint.restore(args.resume_dir, train_state_template(cfg))
    buf = jax.tree.map(np.asarray, state.collector.buffer)
    lengths = buf.length[buf.length > 0]
    env = cj.make_env(cfg.env.name, **cfg.env.kwargs)
    steps = env.max_episode_steps
    print(f"{run_dir}: {len(lengths)} finished episodes in the buffer at {int(state.collector.env_steps)} env steps; "
          f"lengths mean {lengths.mean():.1f}, median {np.median(lengths):.0f}, max {lengths.max()} of {steps}")

    batch_size = cfg.train.batch_size
    keys = jax.random.split(jax.random.key(0), args.batches)
    batches = [sample_episodes(jax.tree.map(jax.numpy.asarray, buf), k, batch_size) for k in keys]
    row_sizes = bucket_sizes(steps + 1, cfg.train.length_buckets)
    bucket_rows, packed_rows = [], []
    for b in batches:
        need = int(b.length.max()) + 1
        rows = next(r for r in row_sizes if r >= need)
        total = int(np.sum(np.asarray(b.length) + 1))
        bucket_rows.append(rows * batch_size)
        packed_rows.append(next(p for p in pack_sizes(rows, batch_size, args.pack_buckets) if p >= total))
    print(f"per-step layer rows per batch, mean over {args.batches} batches: {np.mean(bucket_rows):.0f} with length "
          f"buckets alone, {np.mean(packed_rows):.0f} packed ({np.mean(packed_rows) / np.mean(bucket_rows):.2f}x)")

    if args.rows_only:
        return
    networks = networks_for(cfg, env, get_algorithm(cfg.algo.name))
    learners = {packs: make_learner(networks, dataclasses.replace(cfg, train=dataclasses.replace(cfg.train, pack_buckets=packs)), get_algorithm(cfg.algo.name), steps)
                for packs in (1, args.pack_buckets)}
    updates = {packs: jax.jit(learner.update) for packs, learner in learners.items()}
    learner_state = state.learner
    for update in updates.values():  # compile every bucket these batches need
        for b in batches:
            jax.block_until_ready(update(learner_state, b, keys[0], 0.5))
    times = {packs: [] for packs in updates}
    for _ in range(args.repeats):
        for packs, update in updates.items():
            start = time.perf_counter()
            for b in batches:
                jax.block_until_ready(update(learner_state, b, keys[0], 0.5))
            times[packs].append((time.perf_counter() - start) / len(batches))
    full, packed = (1e3 * np.median(times[p]) for p in (1, args.pack_buckets))
    print(f"update: {full:.1f} ms unpacked, {packed:.1f} ms with {args.pack_buckets} pack buckets "
          f"({full / packed:.2f}x), median of {args.repeats} alternated passes over the batches")


if __name__ == "__main__":
    main()
