"""Run directories: their names, records and lock, and what a finished run leaves.

A run directory holds config.yaml, run.json (seeds, the config's source, the task rules,
package versions and machine, the saved expert's digest), per seed metrics.csv,
checkpoints/ and, until the run finishes, resume/. Nothing in a directory that holds
anything else is ever overwritten.
"""
import contextlib
import json
import os
import shutil
import time
from pathlib import Path

import yaml

from cosil_jax.core.config import Config, ConfigError
from cosil_jax.tools import launch, local_processes, provenance, resume, run_lock
from cosil_jax.tools.compare import read_run
from cosil_jax.training.validate import load_config


def started() -> str:
    """The time in a default run directory's name; the processes of one local layout
    share their supervisor's (cosil_jax/tools/local_processes.py)."""
    return os.environ.get(local_processes.STARTED_VARIABLE) or time.strftime("%Y%m%d-%H%M%S")


def new_run_dir(out: Path) -> Path:
    """out, created empty; an error if it holds anything (process 0 of several checks)."""
    if not launch.is_writer():
        return out
    if out.exists() and any(out.iterdir()):
        raise ConfigError(f"output directory {out} is not empty; choose another --out (nothing was overwritten)")
    out.mkdir(parents=True, exist_ok=True)
    return out


def write_run_record(run_dir: Path, cfg: Config, seeds, config_source: str, **extra) -> None:
    """config.yaml and run.json of a new run (process 0 only); a grid point adds its values."""
    record = {"seeds": list(seeds), "config_source": config_source, "rules": resume.RULES, **extra,
              **provenance.describe()}
    digest = resume.expert_digest_of_run(cfg)
    if digest is not None:  # checked when the run is resumed (cosil_jax/tools/resume.py)
        record["expert_sha256"] = digest
    if launch.is_writer():
        run_dir.mkdir(exist_ok=True)
        (run_dir / "config.yaml").write_text(yaml.safe_dump(cfg.to_dict(), sort_keys=False))
        (run_dir / "run.json").write_text(json.dumps(record, indent=2))


def locked(run_dir: Path):
    """The run directory's lock (cosil_jax/tools/run_lock.py), held by the process that writes it."""
    return run_lock.held(run_dir) if launch.is_writer() else contextlib.nullcontext()


def record_layout(run_dir: Path, lay: launch.Layout) -> None:
    """run.json records the devices and mesh the run (or its last resumed part) ran on,
    and a resumed part that runs on other package versions or another machine than the
    run started on adds them to "resumed_on": they change the numbers."""
    path = run_dir / "run.json"
    if path.is_file():
        record = json.loads(path.read_text())
        record["layout"] = lay.describe()
        now = provenance.describe()  # a run written before run.json kept them has none of its own
        if {k: record.get(k) for k in now} != now and now not in record.get("resumed_on", []):
            record.setdefault("resumed_on", []).append(now)
        path.write_text(json.dumps(record, indent=2))


def finish(out: Path, seeds, wall: float) -> dict:
    """Writes summary.json of a completed run from its metrics.csv files, and drops the
    training states kept for resuming (the params checkpoints stay)."""
    record = read_run(out)
    summary = {"seeds": list(seeds), "wall_seconds": wall,
               "final_eval_success": record.success[:, -1].tolist(),
               "final_eval_return": record.returns[:, -1].tolist()}
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    for seed in seeds:
        shutil.rmtree(out / f"seed_{seed}" / "resume", ignore_errors=True)
    return summary


def run_config(run_dir: Path):
    """(config, seeds) of a run directory, or a clear error for anything else."""
    if not (run_dir / "config.yaml").is_file() or not (run_dir / "run.json").is_file():
        hint = "; it is a sweep: name one of its grid points" if (run_dir / "sweep.json").is_file() else ""
        raise ConfigError(f"{run_dir} is not a run directory (no config.yaml and run.json){hint}")
    return load_config(run_dir / "config.yaml"), json.loads((run_dir / "run.json").read_text())["seeds"]


def run_status(run_dir: Path, cfg: Config, num_seeds: int) -> str:
    """'new' (empty or absent), 'finished' or 'unfinished' for a run of exactly this config,
    these seeds and the same saved expert; an error for a run directory that holds
    anything else, which is never overwritten."""
    if not run_dir.exists() or not any(run_dir.iterdir()):
        return "new"
    if not (run_dir / "config.yaml").is_file() or not (run_dir / "run.json").is_file():
        raise ConfigError(f"{run_dir} is not empty and is not a run directory; choose another --out")
    # Read back through load_config, so that keys added to the config since keep their defaults.
    stored = load_config(run_dir / "config.yaml").to_dict()
    seeds = json.loads((run_dir / "run.json").read_text())["seeds"]
    if stored != cfg.to_dict() or seeds != [cfg.seed + i for i in range(num_seeds)]:
        raise ConfigError(f"{run_dir} holds a run of another config or other seeds than this command "
                          "asks for; choose another --out (nothing was overwritten)")
    resume.check_expert(run_dir, cfg)  # a finished run with another expert is not reused either
    resume.check_rules(run_dir, cfg)  # nor one trained under other task rules
    return "finished" if (run_dir / "summary.json").is_file() else "unfinished"
