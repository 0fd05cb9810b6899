"""End to end: what `cosil train --seeds 4` costs against `--seeds 1`, in each layout.

    python benchmarks/sweep_layouts.py [--config configs/car_flag/cosil.yaml] [--updates 80]
        [--rounds 2] [--without-one] [--out runs/sweep_layouts]

Each variant is a fresh `cosil train` process of the same short config (the config's own
settings, Car-Flag COSIL's reference ones by default: 1 env, 1 update per env step),
variants alternated over the rounds, best round kept:
- 1 seed (one process: the layout for one run);
- 4 seeds in one process (`--layout one`: one program, vmapped, on all cores);
- 4 seeds in one pinned process per core (`--layout processes`, the CPU default).
Two times per run: the whole command (start-up and compile included, what a user waits),
and the run itself: the wall time between its first and its last evaluation (two
evaluation periods of `--updates` updates, each with its evaluation), compile excluded.
The shared length bucket (cosil_jax/storage/bucketing.py: every update of a sweep runs the bucket
of the longest episode any seed sampled) is read from the metrics: the mean sequence rows
of the 4-seed runs over the 1-seed run's. Timings mean something only on a quiet machine.
"""
import argparse
import csv
import json
import subprocess
import sys
import time
from pathlib import Path

VARIANTS = {
    "1 seed": ["--seeds", "1"],
    "4 seeds, one process": ["--seeds", "4", "--layout", "one"],
    "4 seeds, one process per core": ["--seeds", "4", "--layout", "processes"],
}


def _rows(run_dir: Path) -> list:
    with open(run_dir / "seed_0" / "metrics.csv") as handle:
        return list(csv.DictReader(handle))


def run(config: str, updates: int, out: Path, args: list) -> dict:
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "cosil_jax.cli", "train", config, *args, "--out", str(out),
                    "--no-progress", "--set", f"train.total_env_steps={3 * updates}",
                    "--set", f"train.eval_every={updates}"], check=True, stdout=subprocess.DEVNULL)
    whole = time.perf_counter() - start
    rows = _rows(out)
    return {"whole_s": whole, "run_s": float(rows[-1]["wall_seconds"]) - float(rows[0]["wall_seconds"]),
            "sequence_rows": sum(float(r["train/sequence_rows"]) for r in rows) / len(rows)}


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", default="configs/car_flag/cosil.yaml")
    parser.add_argument("--updates", type=int, default=80, help="updates per evaluation period (1 per env step)")
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--without-one", action="store_true",
                        help="skip the one-process 4-seed layout (1 seed against the CPU default only)")
    parser.add_argument("--out", default="runs/sweep_layouts")
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    print(time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime()), flush=True)
    variants = {name: v for name, v in VARIANTS.items() if not (args.without_one and name == "4 seeds, one process")}
    times = {name: [] for name in variants}
    for r in range(args.rounds):
        order = list(variants) if r % 2 == 0 else list(reversed(variants))
        for name in order:
            slug = name.replace(" ", "_").replace(",", "")
            times[name].append(run(args.config, args.updates, out / f"{slug}_round{r}", variants[name]))
            print(f"round {r}, {name}: {times[name][-1]}", flush=True)
    best = {name: {"whole_s": min(t["whole_s"] for t in ts), "run_s": min(t["run_s"] for t in ts),
                   "sequence_rows": ts[0]["sequence_rows"]} for name, ts in times.items()}
    one = best["1 seed"]
    lines = ["| layout | whole command | x 1 seed | the run (2 periods) | x 1 seed | mean sequence rows |",
             "| --- | --- | --- | --- | --- | --- |"]
    for name, b in best.items():
        lines.append(f"| {name} | {b['whole_s']:.1f} s | {b['whole_s'] / one['whole_s']:.2f} | {b['run_s']:.1f} s | "
                     f"{b['run_s'] / one['run_s']:.2f} | {b['sequence_rows']:.1f} |")
    table = "\n".join(lines)
    print(table)
    (out / "layouts.md").write_text(table + "\n")
    (out / "layouts.json").write_text(json.dumps({"config": args.config, "updates": args.updates,
                                                  "rounds": times, "best": best}, indent=2))


if __name__ == "__main__":
    main()
