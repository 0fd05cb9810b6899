"""Markdown table of finished run directories: final evaluation per seed, mean and std.

    python benchmarks/summarize_runs.py runs/evidence/cosil runs/evidence/sac ...
"""
import csv
import json
import sys
from pathlib import Path

import numpy as np


def summarize(run_dir: Path) -> dict:
    run = json.loads((run_dir / "run.json").read_text())
    finals = []
    for seed in run["seeds"]:
        with open(run_dir / f"seed_{seed}" / "metrics.csv") as handle:
            rows = list(csv.DictReader(handle))
        finals.append(rows[-1])
    summary = json.loads((run_dir / "summary.json").read_text()) if (run_dir / "summary.json").exists() else {}
    success = np.array([float(r["eval/success"]) for r in finals])
    returns = np.array([float(r["eval/return"]) for r in finals])
    return {
        "run": run_dir.name, "seeds": len(finals), "env_steps": int(float(finals[0]["env_steps"])),
        "success": success, "return": returns, "wall": summary.get("wall_seconds"),
    }


def main(paths):
    print("| run | env steps | final eval success per seed | mean ± std | final return mean ± std | seeds >= 0.9 | wall |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for path in paths:
        s = summarize(Path(path))
        wall = f"{s['wall'] / 60:.0f} min" if s["wall"] else "-"
        print(f"| {s['run']} | {s['env_steps']} | {', '.join(f'{x:.2f}' for x in s['success'])} | "
              f"{s['success'].mean():.2f} ± {s['success'].std():.2f} | {s['return'].mean():.2f} ± {s['return'].std():.2f} | "
              f"{int((s['success'] >= 0.9).sum())}/{s['seeds']} | {wall} |")


if __name__ == "__main__":
    main(sys.argv[1:])
