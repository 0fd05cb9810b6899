"""Running a config over seeds: start, resume, and the one program both run.

Every command that trains (train, resume, compare, sweep, train-expert) ends in
run_seeds: the runs laid out over the devices (cosil_jax/tools/launch.py), the compiled
program kept for the process (cosil_jax/tools/programs.py), the reporter writing each
evaluation, and the exit code a stop or a failure gives.
"""
import json
import signal
import sys
import time
from pathlib import Path

import jax

from cosil_jax import envs
from cosil_jax.cli import run_dirs
from cosil_jax.cli.signals import callback_error, run_interruptibly, stop_requests
from cosil_jax.core.config import Config, ConfigError
from cosil_jax.tools import launch, programs, resume
from cosil_jax.tools.reporting import RunReporter, TrainingDiverged, TrainingInterrupted
from cosil_jax.training.train import Reporter, run_shape


def init_launch(args) -> None:
    launch.initialize_distributed(args.coordinator, args.num_processes, args.process_id)


def start_run(cfg: Config, num_seeds: int, out: Path, config_source: str, show_progress: bool):
    """Trains cfg over num_seeds seeds as one vmapped run recorded in `out` (empty).
    Returns (exit code, summary dict or None)."""
    seeds = [cfg.seed + i for i in range(num_seeds)]
    with run_dirs.locked(out):
        run_dirs.write_run_record(out, cfg, seeds, config_source)
        return run_seeds(cfg, seeds, out, show_progress)


def resume_run(run_dir: Path, show_progress: bool):
    """Continues the unfinished run in run_dir from the last training state that every
    seed saved. Returns (exit code, summary dict or None)."""
    if (run_dir / "run.json").is_file() and "grid_point" in json.loads((run_dir / "run.json").read_text()):
        raise ConfigError(f"{run_dir} is one point of a sweep, whose points run as one program: "
                          f"resume the sweep, `cosil resume {run_dir.parent}`")
    resume.require_run_dir(run_dir)
    with run_dirs.locked(run_dir):
        point, trim = resume.plan(run_dir)
        if launch.is_writer():  # the other processes of a multi-host run only read
            trim()
        shape = run_shape(point.cfg, envs.env_spec(point.cfg.env.name).max_episode_steps)
        if point.start_eval == 0:
            print(f"resuming {run_dir}: it stopped before its first evaluation and saved nothing, so it "
                  "starts from the beginning")
        else:
            print(f"resuming {run_dir}: {point.start_eval} of {shape.num_evals} evaluations done "
                  f"({point.env_steps} env steps per seed)")
        if point.start_eval == shape.num_evals:  # stopped after its last evaluation, before the summary
            return 0, run_dirs.finish(run_dir, point.seeds, point.wall_offset) if launch.is_writer() else None
        return run_seeds(point.cfg, point.seeds, run_dir, show_progress, start_eval=point.start_eval,
                         states=point.states, wall_offset=point.wall_offset, resumed_at_steps=point.env_steps)


def continue_or_start(run_dir: Path, status: str, cfg: Config, num_seeds: int, config_source: str,
                      show_progress: bool) -> int:
    """Continues the unfinished run in run_dir (status 'unfinished') or starts cfg there
    (status 'new', from run_dirs.run_status). Returns the exit code."""
    if status == "unfinished":
        return resume_run(run_dir, show_progress)[0]
    return start_run(cfg, num_seeds, run_dirs.new_run_dir(run_dir), config_source, show_progress)[0]


def run_seeds(cfg: Config, seeds, out: Path, show_progress: bool, start_eval: int = 0, states=None,
              wall_offset: float = 0.0, resumed_at_steps: int = 0, hyper=None, run_dirs_of_runs=None):
    """Trains cfg over `seeds` as one vmapped run recorded in `out`, from the start or,
    with start_eval > 0, from `states` (the TrainStates after evaluation start_eval - 1,
    stacked over seeds). A grid (cosil sweep) passes one seed per run, the runs' traced
    hyper values (name -> [N]) and each run's directory. Returns (exit code, summary dict
    or None); a grid's summary holds only wall_seconds (each point's summary is written
    by the caller)."""
    shape = run_shape(cfg, envs.env_spec(cfg.env.name).max_episode_steps)
    total_iterations = shape.num_evals * shape.iterations_per_eval
    total_steps = cfg.train.total_env_steps + shape.warmup_steps * cfg.train.num_envs
    keys = launch.stack_keys(seeds)
    # A grid repeats seeds, so its callbacks name runs by index, not by key.
    run_ids = None if hyper is None else jax.numpy.arange(len(seeds), dtype=jax.numpy.int32)
    lay = launch.layout(len(seeds))
    if launch.note(lay):
        print(launch.note(lay))
    progress_every = max(1, total_iterations // 200)
    if not launch.is_writer():  # every callback runs on process 0; the program must match its
        callbacks = Reporter.silent(progress_every)
        with programs.train_program(cfg, callbacks, lay, start_eval) as run:
            run(keys, states, hyper, run_ids)
        return 0, None
    for directory in set(run_dirs_of_runs or [out]):
        run_dirs.record_layout(directory, lay)
    reporter = RunReporter(out, list(keys) if run_ids is None else list(run_ids), seeds, total_steps,
                           progress_every=progress_every, show_progress=show_progress,
                           resumed_at_steps=resumed_at_steps, wall_offset=wall_offset, run_dirs=run_dirs_of_runs)
    session = programs.train_program(cfg, reporter.reporter, lay, start_eval)
    with stop_requests(reporter) as stopped_by:
        try:
            with session as run:
                run_interruptibly(lambda: jax.block_until_ready(run(keys, states, hyper, run_ids)))
        except BaseException as error:
            reporter.close()
            return _stopped(error, reporter, stopped_by, out), None
    reporter.close()
    if reporter.error is not None:  # the last checkpoints failed to save
        print(f"error: {reporter.error}", file=sys.stderr)
        return 1, None
    wall = time.time() - reporter.start_time
    return 0, ({"wall_seconds": wall} if hyper is not None else run_dirs.finish(out, seeds, wall))


def _stopped(error: BaseException, reporter: RunReporter, stopped_by, out: Path) -> int:
    """The exit code of a run that raised `error`, said on stderr; re-raises what is not
    a stop, a reporter's error or a host callback's failure."""
    if reporter.error is not None:
        if isinstance(reporter.error, TrainingDiverged):  # so that it is not resumed into the same NaN
            (out / "diverged.txt").write_text(f"{reporter.error}\n")
        print(f"error: {reporter.error}", file=sys.stderr)
        return 1
    if reporter.stop_requested or isinstance(error, (TrainingInterrupted, KeyboardInterrupt)):
        cause = signal.Signals(stopped_by[0]).name if stopped_by else "SIGINT"
        if all(step is None for step in reporter.last_checkpoint):
            print(f"\ninterrupted ({cause}) before the first evaluation, so nothing was saved in {out}; "
                  f"`cosil resume {out}` starts the run from the beginning", file=sys.stderr)
        else:
            print(f"\ninterrupted ({cause}); last checkpoints (env steps per seed): {reporter.last_checkpoint} "
                  f"in {out}; `cosil resume {out}` continues the run", file=sys.stderr)
        return 128 + (stopped_by[0] if stopped_by else signal.SIGINT)
    cause = callback_error(error)
    if cause is not None:  # a host env (or another callback) raised: the checkpoints stand
        print(f"error: the run stopped: {cause}\nits last checkpoints (env steps per seed): "
              f"{reporter.last_checkpoint} in {out}; `cosil resume {out}` continues it", file=sys.stderr)
        return 1
    raise error


def report(code: int, summary, out: Path) -> int:
    """A finished run's summary: each seed's last evaluation, where the run is, and how
    to look at it."""
    if code == 0 and summary is None:
        print(f"process {jax.process_index()}: done; process 0 wrote the run directory {out}")
    elif code == 0:
        print(f"\ndone in {summary['wall_seconds']:.0f} s; the last evaluation of each seed:")
        for seed, success, ret in zip(summary["seeds"], summary["final_eval_success"], summary["final_eval_return"]):
            print(f"  seed {seed}: success {success:.2f}, return {ret:.2f}")
        print(f"run directory: {out}  (metrics.csv and checkpoints per seed, summary.json)")
        print(f"curves: tensorboard --logdir {out}")
        print(f"watch it: cosil render {out} --out {out / 'episode.gif'}")
    return code
