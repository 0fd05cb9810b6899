"""What the sweep's shared length bucket costs: rows each update pays beyond each seed's own need.

    python benchmarks/shared_bucket.py [--config configs/bumps_1d/cosil.yaml] [--seeds 4]
        [--set KEY=VALUE ...] [--out runs/shared_bucket.json]

Under vmap one update runs one length bucket for all seeds: the shortest that holds the
longest episode any seed sampled (cosil_jax/storage/bucketing.py). A seed alone would run the
bucket of its own batch. This trains the config's seeds as one vmapped program (in this
process, the public make_train) with the learner's `rows_needed` instrumented: a debug
callback records every seed's need at every update, and from those the bucket each seed
alone would pick and the one the sweep ran (their maximum). It prints, per evaluation
period and in all, the mean rows the sweep ran, the mean of the seeds' own buckets, and the
share of the recurrence's rows that the shared bucket adds. The recurrence costs about its
rows (performance.md: 161 -> 81 rows 1.5x, -> 41 rows 2.8x less on Car-Flag), so that share
bounds what per-seed buckets could save.
"""
import argparse
import json
from collections import defaultdict
from pathlib import Path

import jax
import numpy as np
import yaml

import cosil_jax as cj
from cosil_jax.envs import env_spec
from cosil_jax.storage.bucketing import bucket_sizes
from cosil_jax.training import learner as learner_module


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", default="configs/bumps_1d/cosil.yaml")
    parser.add_argument("--seeds", type=int, default=4)
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--out", default="runs/shared_bucket.json")
    args = parser.parse_args()
    # The comparison settings of the Bumps-1D records (docs/results/bumps_1d.md) by default.
    overrides = {"train.num_envs": 4, "train.updates_per_step": 0.25, "train.eval_every": 2400,
                 "train.total_env_steps": 9600}
    overrides.update({k: yaml.safe_load(v) for k, v in (kv.split("=", 1) for kv in args.set)})
    cfg = cj.load_config(args.config, overrides)
    rows = bucket_sizes(env_spec(cfg.env.name).max_episode_steps + 1, cfg.train.length_buckets)

    needs = defaultdict(list)  # update count -> every seed's rows needed at that update

    def record(updates, needed):
        needs[int(updates)].append(int(needed))

    original = learner_module.length_bucketed

    def instrumented(fn, sizes, rows_needed):
        def needed(state, batch, *rest):
            need = rows_needed(state, batch, *rest)
            jax.debug.callback(record, state.updates, need[0])
            return need
        return original(fn, sizes, needed)

    learner_module.length_bucketed = instrumented  # read when make_train builds the learner
    try:
        train = cj.make_train(cfg)
    finally:
        learner_module.length_bucketed = original
    keys = jax.vmap(jax.random.PRNGKey)(np.arange(args.seeds))
    out = jax.block_until_ready(jax.jit(jax.vmap(train))(keys))

    bucket_of = lambda n: min(r for r in rows if r >= n)  # noqa: E731  (the shortest bucket that holds n rows)
    updates = sorted(needs)
    assert all(len(needs[u]) == args.seeds for u in updates), "a seed's callback is missing"
    shared = np.array([bucket_of(max(needs[u])) for u in updates], float)
    own = np.array([np.mean([bucket_of(n) for n in needs[u]]) for u in updates])
    metrics = jax.device_get(out.metrics)
    per_eval = len(updates) // len(metrics["env_steps"][0])
    print(f"{cfg.env.name} {cfg.algo.name}, {args.seeds} seeds vmapped, buckets {rows}, {len(updates)} updates")
    print(f"{'env steps':>10s} {'success':>8s} {'sweep rows':>11s} {'own rows':>9s} {'added':>7s}")
    periods = []
    for i, steps in enumerate(metrics["env_steps"][0]):
        part = slice(i * per_eval, (i + 1) * per_eval)
        s, o = shared[part].mean(), own[part].mean()
        # The instrument agrees with what the sweep recorded that it ran.
        np.testing.assert_allclose(metrics["train/sequence_rows"][0, i], s, rtol=1e-5)
        periods.append({"env_steps": float(steps), "success": float(np.mean(metrics["eval/success"][:, i])),
                        "sweep_rows": s, "own_rows": o})
        print(f"{steps:10.0f} {periods[-1]['success']:8.2f} {s:11.1f} {o:9.1f} {(s - o) / s:7.1%}")
    total = {"sweep_rows": shared.mean(), "own_rows": own.mean(), "added_share": float(1 - own.sum() / shared.sum())}
    print(f"{'all':>10s} {'':8s} {total['sweep_rows']:11.1f} {total['own_rows']:9.1f} {total['added_share']:7.1%}")
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps({"config": args.config, "overrides": overrides, "seeds": args.seeds,
                                          "buckets": rows, "periods": periods, "all": total}, indent=1))


if __name__ == "__main__":
    main()
