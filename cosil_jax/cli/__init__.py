"""The `cosil` command line: parse, choose the layout (one process, or one pinned process
per CPU core under a supervisor), dispatch to the command's module, and turn errors into
exit codes (2 for bad input, 1 for a failed run, 128 + the signal for a stopped one).

One module per job: parser (arguments), run_dirs (run directories and their records),
signals (Ctrl-C and SIGTERM reaching a jitted run), running (start, resume, the program of
seeds), and a module per command family: runs (train, resume), experts (train-expert),
comparisons (compare), sweeps (sweep), inspection (eval, render).
"""
import json
import os
import sys
import traceback
from pathlib import Path

import jax

from cosil_jax.cli import comparisons, experts, inspection, runs, sweeps
from cosil_jax.cli.parser import build_parser
from cosil_jax.core.config import ConfigError
from cosil_jax.tools import grid as grid_lib
from cosil_jax.tools import local_processes

COMMANDS = {
    "train": runs.train, "resume": runs.resume, "train-expert": experts.train_expert,
    "compare": comparisons.compare, "sweep": sweeps.grid_sweep,
    "eval": inspection.eval_run, "render": inspection.render_run,
}


def main(argv=None) -> int:
    local_processes.pin()  # before JAX starts its threads
    argv = sys.argv[1:] if argv is None else list(argv)
    args = build_parser().parse_args(argv)
    try:
        processes = _processes_for(args)
        if processes > 1:
            return local_processes.supervise(argv, processes)
        code = COMMANDS[args.command](args)
    except (ConfigError, ValueError, FileNotFoundError) as error:
        print(f"error: {error}", file=sys.stderr)
        code = 2
    except BaseException:
        if not _one_of_several_processes():
            raise
        traceback.print_exc()
        code = 1
    if code != 0 and _one_of_several_processes():
        # A stopped or failed process of a multi-process run leaves at once: JAX's exit
        # would wait at a shutdown barrier for the others, which wait in the collective
        # that this one left (a local layout's supervisor ends them; on several hosts,
        # stop every process). What it saved is complete: saves are atomic.
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    return code


def _num_runs(args) -> int:
    """How many runs a train, compare, sweep or resume command has (1 where it cannot be
    read: the command itself then reports what is wrong)."""
    try:
        if args.command in ("train", "compare"):
            return args.seeds
        if args.command == "sweep":
            return len(grid_lib.points(grid_lib.parse_grid(args.grid))) * args.seeds
        record = Path(args.run_dir) / "sweep.json"
        if record.is_file():
            sweep = json.loads(record.read_text())
            return len(sweep["points"]) * len(sweep["seeds"])
        return len(json.loads((Path(args.run_dir) / "run.json").read_text())["seeds"])
    except Exception:  # noqa: BLE001: any unreadable input is the command's own error to report
        return 1


def _processes_for(args) -> int:
    """The layout (cosil_jax/tools/local_processes.py) of a run command, said on the terminal:
    how many local processes run it; 1 in a process that is already one of several."""
    if getattr(args, "layout", None) is None or args.coordinator or os.environ.get("JAX_COORDINATOR_ADDRESS"):
        return 1
    runs = _num_runs(args)
    processes, why = local_processes.choose(args.layout, runs, jax.default_backend())
    if runs > 1:
        print(local_processes.describe(processes, runs, why))
    return processes


def _one_of_several_processes() -> bool:
    return jax.distributed.is_initialized() and jax.process_count() > 1
