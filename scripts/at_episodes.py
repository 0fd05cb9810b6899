"""Runs read at an episode count instead of at their last evaluation: the comparison at a
budget counted in episodes, such as the reference's 500 iterations of one episode each.

    python scripts/at_episodes.py RUN_DIR [RUN_DIR ...] --episodes 525 [--metric success]

Each seed is read at its first evaluation with at least --episodes episodes collected in
all (metrics.csv's `episodes`, which counts the random warm-up's episodes too); a seed
that never got there is listed as short, with the episodes it had, and left out of the
mean. The env steps that the count took show how soon each algorithm's episodes end.
"""
import argparse
from pathlib import Path

import numpy as np

from cosil_jax.tools.compare import at_episodes, read_run


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", help="run directories (cosil train or one algorithm of cosil compare)")
    parser.add_argument("--episodes", type=int, required=True, help="the episode count to read each seed at")
    parser.add_argument("--metric", choices=("success", "return"), default="success")
    args = parser.parse_args(argv)
    print(f"| run | per seed: {args.metric} (k env steps, episodes) | mean ± std of the seeds that got there | short |")
    print("| --- | --- | --- | --- |")
    for path in args.runs:
        record = read_run(Path(path))
        points = at_episodes(record, args.episodes, args.metric)
        reached = [p for p in points if p is not None]
        last = record.episodes[:, -1]
        cells = [f"{p[2]:.2f} ({p[0] / 1e3:.1f}k, {p[1]})" if p else f"short ({int(e)} at {record.env_steps[-1] / 1e3:.1f}k)"
                 for p, e in zip(points, last)]
        scores = np.array([p[2] for p in reached])
        mean = f"{scores.mean():.2f} ± {scores.std():.2f}" if reached else "-"
        print(f"| {record.name} | {'; '.join(cells)} | {mean} | {len(points) - len(reached)} |")


if __name__ == "__main__":
    main()
