"""Copies what a run directory records, without its checkpoints and resume states, into
docs/data, in the run directory's own layout:

    python scripts/keep_metrics.py RUN_DIR [RUN_DIR ...] --to docs/data/NAME

keeps config.yaml, run.json, summary.json (once finished) and seed_<s>/metrics.csv of
each run as docs/data/NAME/<run name>/. A kept finished run copied back into a
comparison's output folder is reused by `cosil compare` as if it had just run there
(it checks the config, the seeds and summary.json, not the checkpoints).
"""
import argparse
import shutil
from pathlib import Path

RECORDS = ("config.yaml", "run.json", "summary.json")


def keep(run_dir: Path, dest: Path) -> list[Path]:
    if not (run_dir / "config.yaml").is_file():
        raise SystemExit(f"{run_dir} is not a run directory (no config.yaml)")
    kept = []
    for name in RECORDS:
        if (run_dir / name).is_file():
            kept.append(Path(shutil.copy2(run_dir / name, dest / name)))
    for metrics in sorted(run_dir.glob("seed_*/metrics.csv")):
        (dest / metrics.parent.name).mkdir(parents=True, exist_ok=True)
        kept.append(Path(shutil.copy2(metrics, dest / metrics.parent.name / "metrics.csv")))
    return kept


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--to", required=True, type=Path, help="e.g. docs/data/car_flag_2026-12-16")
    args = parser.parse_args()
    for run in args.runs:
        # One run named like --to's last folder would land at DIR/<name>/<name>: the
        # easy misreading of the one-run form, so it is refused rather than nested.
        if args.to.name == run.name:
            raise SystemExit(f"--to {args.to} ends in the run's own name {run.name!r}: "
                             f"give the folder above it, --to {args.to.parent}, to keep it at {args.to}")
        dest = args.to / run.name
        dest.mkdir(parents=True, exist_ok=True)
        print(f"{run} -> {dest}: {len(keep(run, dest))} files")


if __name__ == "__main__":
    main()
