"""Markdown table of finished run directories: final evaluation per seed, mean and std.

    python scripts/summarize_runs.py runs/evidence/cosil runs/evidence/sac ...
"""
import sys
from pathlib import Path

from cosil_jax.tools.compare import read_run


def main(paths):
    print("| run | env steps | final eval success per seed | mean ± std | final return mean ± std | seeds >= 0.9 | wall |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for path in paths:
        r = read_run(Path(path))
        success, returns = r.success[:, -1], r.returns[:, -1]
        wall = f"{r.wall_seconds / 60:.0f} min" if r.wall_seconds else "-"
        print(f"| {r.name} | {int(r.env_steps[-1])} | {', '.join(f'{x:.2f}' for x in success)} | "
              f"{success.mean():.2f} ± {success.std():.2f} | {returns.mean():.2f} ± {returns.std():.2f} | "
              f"{int((success >= 0.9).sum())}/{len(r.seeds)} | {wall} |")


if __name__ == "__main__":
    main(sys.argv[1:])
