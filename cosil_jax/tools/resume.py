"""Where an unfinished run directory can continue from.

After each evaluation every seed saves its whole TrainState (seed_<i>/resume, the last
two evaluations). A killed run may have stopped with some seeds one evaluation ahead,
and with params checkpoints or metrics rows written after the last state every seed
saved. Resuming continues from that common evaluation k, and first removes what was
written after it (metrics rows, params checkpoints and states of later evaluations):
the resumed run writes them again, identically for envs inside XLA (cosil_jax/training/train.py).
A run stopped before its first evaluation (during its compile, say) saved nothing, so it
continues from the beginning: evaluation 0, no states.
"""
import csv
import json
import os
import sys
from pathlib import Path
from typing import Any, NamedTuple, Optional

import jax
import numpy as np

from cosil_jax.algorithms.registry import get_algorithm
from cosil_jax.core.config import Config, ConfigError
from cosil_jax.envs import env_spec, saved_expert_digest
from cosil_jax.storage import checkpoint
from cosil_jax.training.train import train_state_template
from cosil_jax.training.validate import load_config


class ResumePoint(NamedTuple):
    cfg: Config
    seeds: list
    start_eval: int  # the first evaluation period still to run (k + 1; 0 for a run that saved nothing)
    states: Any  # the TrainStates after evaluation k, stacked over seeds (a leading axis, even for one); None at 0
    env_steps: int  # env steps per seed at that point
    wall_offset: float  # the run's elapsed seconds at that point


def _read_rows(path: Path) -> tuple[list, list]:
    with open(path, newline="") as handle:
        reader = csv.DictReader(handle)
        return list(reader.fieldnames or []), list(reader)


def _keep_rows(path: Path, fieldnames: list, rows: list) -> None:
    """Rewrites metrics.csv with `rows` only; the rename keeps the old file whole until then."""
    tmp = path.with_suffix(".csv.tmp")
    with open(tmp, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=fieldnames)
        writer.writeheader()
        writer.writerows(rows)
    os.replace(tmp, path)


def expert_digest_of_run(cfg: Config) -> Optional[str]:
    """The digest of the saved state expert that a run of cfg learns from, which run.json
    records: None where the env's expert is code or absent, or where the algorithm never
    reads mu(s) (SAC, TD3), whose results no expert changes."""
    return saved_expert_digest(cfg.env) if get_algorithm(cfg.algo.name).uses_expert else None


def check_expert(run_dir: Path, cfg: Config) -> None:
    """Refuses a run whose run.json records another saved state expert than the one cfg's
    env loads now: continuing it would train one run with two experts."""
    recorded = json.loads((Path(run_dir) / "run.json").read_text()).get("expert_sha256")
    # No saved expert read, a run written before the digest was kept, or an algorithm
    # that never reads mu(s): its results no expert changes, whatever run.json says.
    if recorded is None or not get_algorithm(cfg.algo.name).uses_expert:
        return
    current = saved_expert_digest(cfg.env)
    if current != recorded:
        raise ConfigError(f"{run_dir} was trained with another state expert (sha256 {recorded[:12]} in run.json; "
                          f"env {cfg.env.name!r} now loads {current[:12] if current else 'none'}); continuing it would mix "
                          "two experts: choose another --out, or restore that expert (nothing was changed)")


def _changes_of_2026_12_16(cfg: Config) -> list:
    """What the corrections of 2026-12-16 (docs/method.md, COSIL and Domains) changed for a run of cfg."""
    changed = []
    if cfg.env.name == "car_flag":
        changed.append("Car-Flag's zone rule and flag rewards")
    if cfg.env.name == "bumps_1d":
        changed.append("Bumps-1D's withheld-reward rule")
    if get_algorithm(cfg.algo.name).uses_expert and not env_spec(cfg.env.name).discrete:
        changed.append("the continuous D, now on the pre-tanh mean")
    return changed


# Changes of task rules or defaults that a saved run's config.yaml does not show, by the
# date run.json records as "rules"; a run recorded before a change that touches it is
# neither resumed nor reused. Add a (date, what-it-changed) pair with each such change.
RULE_CHANGES = [("2026-12-16", _changes_of_2026_12_16)]
RULES = RULE_CHANGES[-1][0]  # what new runs record


def check_rules(run_dir: Path, cfg: Config) -> None:
    """Refuses a run recorded under older task rules or defaults that differ for it."""
    recorded = json.loads((Path(run_dir) / "run.json").read_text()).get("rules", "")
    changed = [what for date, changes in RULE_CHANGES if date > recorded for what in changes(cfg)]
    if changed:
        since = f"rules of {recorded}" if recorded else f"rules before {RULE_CHANGES[0][0]}"
        raise ConfigError(f"{run_dir} was trained under the {since}, and {'; '.join(changed)} changed since; "
                          "continuing or reusing it would mix two versions of the task: choose another --out "
                          "(nothing was changed)")


def saved_evaluations(run_dir: Path) -> set:
    """The evaluations after which every seed of run_dir saved its training state."""
    seeds = json.loads((Path(run_dir) / "run.json").read_text())["seeds"]
    return set.intersection(*[set(checkpoint.all_steps(Path(run_dir) / f"seed_{s}" / "resume")) for s in seeds])


def _no_rows_or_params(seed_dir: Path) -> bool:
    """Whether a seed wrote no params checkpoint and no metrics row."""
    metrics = seed_dir / "metrics.csv"
    return not checkpoint.all_steps(seed_dir / "checkpoints") and not (metrics.is_file() and _read_rows(metrics)[1])


def _remove_unfinished(seed_dir: Path) -> None:
    for kind in ("checkpoints", "resume"):  # saves a killed process left unfinished
        checkpoint.remove_unfinished(seed_dir / kind)


def _read_point(seed_dirs, template, k: int):
    """Every seed's TrainState after evaluation k and its metrics rows up to k."""
    states, tables = [], []
    for seed_dir in seed_dirs:
        fieldnames, rows = _read_rows(seed_dir / "metrics.csv")
        if len(rows) <= k:
            raise ConfigError(f"{seed_dir / 'metrics.csv'} has {len(rows)} rows, but its training state was "
                              f"saved after evaluation {k + 1}; the run directory is damaged")
        states.append(checkpoint.restore(seed_dir / "resume", template, step=k))
        tables.append((fieldnames, rows[: k + 1]))
    return states, tables


def require_run_dir(run_dir: Path) -> None:
    if not (Path(run_dir) / "config.yaml").is_file() or not (Path(run_dir) / "run.json").is_file():
        raise ConfigError(f"{run_dir} is not a run directory (it lacks config.yaml or run.json)")


def plan(run_dir: Path, at: Optional[int] = None):
    """(ResumePoint, trim): the point to continue run_dir from, after evaluation `at`
    (default: the last one every seed saved), and the function that removes what was
    written past it. Nothing is changed until trim() is called, so that a grid of run
    directories (cosil sweep) is checked whole before any of it is trimmed."""
    run_dir = Path(run_dir)
    require_run_dir(run_dir)
    if (run_dir / "summary.json").is_file():
        raise ConfigError(f"{run_dir} holds a finished run; there is nothing to resume")
    if (run_dir / "diverged.txt").is_file():
        raise ConfigError(f"{run_dir} stopped because training diverged ({(run_dir / 'diverged.txt').read_text().strip()}); "
                          "resuming would repeat it: change the config and train anew")
    cfg = load_config(run_dir / "config.yaml")
    check_expert(run_dir, cfg)
    check_rules(run_dir, cfg)
    seeds = json.loads((run_dir / "run.json").read_text())["seeds"]
    seed_dirs = [run_dir / f"seed_{seed}" for seed in seeds]
    saved = [set(checkpoint.all_steps(d / "resume")) for d in seed_dirs]
    common = set.intersection(*saved)
    if at is None and not any(saved) and all(_no_rows_or_params(d) for d in seed_dirs):
        # Stopped before its first evaluation: a fresh start loses nothing.
        def clear():
            for seed_dir in seed_dirs:
                _remove_unfinished(seed_dir)
        return ResumePoint(cfg, seeds, 0, None, 0, 0.0), clear
    if not common:
        raise ConfigError(f"{run_dir} has no training state that all seeds saved (one is saved after each "
                          f"evaluation; saved evaluations per seed: {[sorted(s) for s in saved]}); remove "
                          f"{run_dir} to train it anew")
    if at is not None and at not in common:
        raise ConfigError(f"{run_dir}: no training state of evaluation {at + 1} for every seed "
                          f"(saved by all: {sorted(e + 1 for e in common)})")
    template = train_state_template(cfg)
    # Everything is read and checked before anything is trimmed: a failed resume changes
    # nothing. A damaged state (cosil_jax/storage/checkpoint.py) is passed over for the one before.
    candidates = [at] if at is not None else sorted(common, reverse=True)
    for k in candidates:
        try:
            states, tables = _read_point(seed_dirs, template, k)
            break
        except checkpoint.CorruptCheckpoint as error:
            if k == candidates[-1]:
                raise ConfigError(f"{run_dir} cannot be resumed: {error}, and no earlier training state that "
                                  "every seed saved is whole") from None
            print(f"warning: {error}; resuming from the evaluation before it", file=sys.stderr)

    def trim():
        for seed_dir, (fieldnames, rows) in zip(seed_dirs, tables):
            _keep_rows(seed_dir / "metrics.csv", fieldnames, rows)
            _remove_unfinished(seed_dir)
            checkpoint.delete_after(seed_dir / "checkpoints", int(float(rows[k]["env_steps"])))
            checkpoint.delete_after(seed_dir / "resume", k)

    stacked = jax.tree.map(lambda *x: np.stack(x), *states)
    env_steps = int(float(tables[0][1][k]["env_steps"]))
    wall = max(float(rows[k].get("wall_seconds") or 0.0) for _, rows in tables)
    return ResumePoint(cfg, seeds, k + 1, stacked, env_steps, wall), trim
