"""The saved checkpoints of a run, one at a time, with the training metrics logged at the
same evaluation: the loop the probe scripts beside this file share
(car_flag_diagnostics.py, bumps_1d_failures.py, bumps_2d_behaviour.py)."""
import csv
from pathlib import Path

from cosil_jax.cli.run_dirs import run_config
from cosil_jax.storage import checkpoint
from cosil_jax.training.train import params_template


def checkpoints(run: Path, steps=None):
    """Yield (seed, env steps, params, metrics.csv row of that step or {}) for every saved
    checkpoint of every seed of `run`, or only those at `steps`."""
    cfg, seeds = run_config(run)
    template = params_template(cfg)
    for seed in seeds:
        with open(run / f"seed_{seed}" / "metrics.csv") as f:
            rows = {float(r["env_steps"]): r for r in csv.DictReader(f)}
        directory = run / f"seed_{seed}" / "checkpoints"
        for step in checkpoint.all_steps(directory):
            if steps and step not in steps:
                continue
            yield seed, step, checkpoint.restore(directory, template, step=step), rows.get(float(step), {})


def train_columns(row: dict) -> list:
    """The training alpha and D of a metrics row, formatted, '-' where not logged."""
    return [f"{float(row[k]):.3f}" if row.get(k) else "-" for k in ("train/alpha", "train/divergence")]
