"""The `cosil` command line: train a config over seeds, resume an unfinished run, compare
algorithms on a domain, sweep a hyper-parameter grid, evaluate or render a finished run.

Layer: tools.
"""
import argparse
import json
import os
import signal
import sys
import threading
import time
from pathlib import Path

import yaml

# The exit codes of a run stopped by Ctrl-C (SIGINT) or SIGTERM, 128 + the signal's number.
INTERRUPTED = (128 + signal.SIGINT, 128 + signal.SIGTERM)


def _run_interruptibly(fn):
    """Runs fn in a worker thread and returns its result.

    A jitted computation with host callbacks is dispatched synchronously, so the main
    thread would sit in XLA until the run ends and never see Ctrl-C. Waiting here keeps
    the main thread in Python, where the SIGINT handler sets the flag that the next
    progress callback turns into an exception inside the computation.
    """
    box = {}

    def work():
        try:
            box["result"] = fn()
        except BaseException as error:  # handed to the main thread below
            box["error"] = error

    worker = threading.Thread(target=work, daemon=True)
    worker.start()
    while worker.is_alive():
        worker.join(0.2)
    if "error" in box:
        raise box["error"]
    return box["result"]


def _started() -> str:
    """The time in a default run directory's name; the processes of one local layout
    share their supervisor's (cosil_jax/local_processes.py)."""
    from cosil_jax import local_processes

    return os.environ.get(local_processes.STARTED_VARIABLE) or time.strftime("%Y%m%d-%H%M%S")


def _new_run_dir(out: Path) -> Path:
    import cosil_jax as cj
    from cosil_jax import launch

    if not launch.is_writer():  # process 0 creates and checks it (a multi-host run)
        return out
    if out.exists() and any(out.iterdir()):
        raise cj.ConfigError(f"output directory {out} is not empty; choose another --out (nothing was overwritten)")
    out.mkdir(parents=True, exist_ok=True)
    return out


def _start_run(cfg, num_seeds: int, out: Path, config_source: str, show_progress: bool):
    """Trains cfg over num_seeds seeds as one vmapped run recorded in `out` (empty).

    Returns (exit code, summary dict or None)."""
    from cosil_jax import launch, provenance
    from cosil_jax.resume import RULES, expert_digest_of_run

    seeds = [cfg.seed + i for i in range(num_seeds)]
    record = {"seeds": seeds, "config_source": config_source, "rules": RULES, **provenance.describe()}
    digest = expert_digest_of_run(cfg)
    if digest is not None:  # checked when the run is resumed (cosil_jax/resume.py)
        record["expert_sha256"] = digest
    with _locked(out):
        if launch.is_writer():
            (out / "config.yaml").write_text(yaml.safe_dump(cfg.to_dict(), sort_keys=False))
            (out / "run.json").write_text(json.dumps(record, indent=2))
        return _sweep(cfg, seeds, out, show_progress)


def _locked(run_dir: Path):
    """The run directory's lock (cosil_jax/run_lock.py), held by the process that writes it."""
    import contextlib

    from cosil_jax import launch, run_lock

    return run_lock.held(run_dir) if launch.is_writer() else contextlib.nullcontext()


def _resume_run(run_dir: Path, show_progress: bool):
    """Continues the unfinished run in run_dir from the last training state that every
    seed saved. Returns (exit code, summary dict or None)."""
    import cosil_jax as cj
    from cosil_jax import launch, resume
    from cosil_jax.train import run_shape

    if (run_dir / "run.json").is_file() and "grid_point" in json.loads((run_dir / "run.json").read_text()):
        raise cj.ConfigError(f"{run_dir} is one point of a sweep, whose points run as one program: "
                             f"resume the sweep, `cosil resume {run_dir.parent}`")
    resume.require_run_dir(run_dir)
    with _locked(run_dir):
        point, trim = resume.plan(run_dir)
        if launch.is_writer():  # the other processes of a multi-host run only read
            trim()
        shape = run_shape(point.cfg, cj.envs.env_spec(point.cfg.env.name).max_episode_steps)
        print(f"resuming {run_dir}: {point.start_eval} of {shape.num_evals} evaluations done "
              f"({point.env_steps} env steps per seed)")
        if point.start_eval == shape.num_evals:  # stopped after its last evaluation, before the summary
            return 0, _finish(run_dir, point.seeds, point.wall_offset) if launch.is_writer() else None
        return _sweep(point.cfg, point.seeds, run_dir, show_progress, start_eval=point.start_eval,
                      states=point.states, wall_offset=point.wall_offset, resumed_at_steps=point.env_steps)


def _sweep(cfg, seeds, out: Path, show_progress: bool, start_eval: int = 0, states=None,
           wall_offset: float = 0.0, resumed_at_steps: int = 0, hyper=None, run_dirs=None):
    """Trains cfg over `seeds` as one vmapped run recorded in `out`, from the start or,
    with start_eval > 0, from `states` (the TrainStates after evaluation start_eval - 1,
    stacked over seeds). A grid (cosil sweep) passes one seed per run, the runs' traced
    hyper values (name -> [N]) and each run's directory. The runs are laid out over every
    device (cosil_jax/launch.py). Returns (exit code, summary dict or None); a grid's
    summary holds only wall_seconds (each point's summary is written by the caller)."""
    import jax

    import cosil_jax as cj
    from cosil_jax import launch, programs
    from cosil_jax.reporting import RunReporter, TrainingDiverged, TrainingInterrupted
    from cosil_jax.train import Reporter, run_shape

    shape = run_shape(cfg, cj.envs.env_spec(cfg.env.name).max_episode_steps)
    total_iterations = shape.num_evals * shape.iterations_per_eval
    total_steps = cfg.train.total_env_steps + shape.warmup_steps * cfg.train.num_envs
    keys = launch.stack_keys(seeds)
    # A grid repeats seeds, so its callbacks name runs by index, not by key.
    run_ids = None if hyper is None else jax.numpy.arange(len(seeds), dtype=jax.numpy.int32)
    lay = launch.layout(len(seeds))
    if launch.note(lay):
        print(launch.note(lay))
    progress_every = max(1, total_iterations // 200)
    if launch.is_writer():
        for directory in set(run_dirs or [out]):
            _record_layout(directory, lay)
        reporter = RunReporter(out, list(keys) if run_ids is None else list(run_ids), seeds, total_steps,
                               progress_every=progress_every, show_progress=show_progress,
                               resumed_at_steps=resumed_at_steps, wall_offset=wall_offset, run_dirs=run_dirs)
        callbacks = reporter.reporter
    else:  # every callback runs on process 0 (launch.is_writer); the program must match its
        reporter = None
        callbacks = Reporter(progress=lambda *a: None, evaluation=lambda *a: None, progress_every=progress_every,
                             diverged=lambda *a: None)
    session = programs.train_program(cfg, callbacks, lay, start_eval)
    if reporter is None:
        with session as run:
            run(keys, states, hyper, run_ids)
        return 0, None

    # SIGTERM (kill, a batch system's time limit) stops the run as Ctrl-C does: the last
    # evaluation's states are saved and `cosil resume` continues it.
    stopped_by = []

    def request_stop(signum, frame):
        if reporter.stop_requested:  # a second Ctrl-C: stop waiting for the next callback
            raise KeyboardInterrupt
        stopped_by.append(signum)
        reporter.stop_requested = True

    previous = {signum: signal.signal(signum, request_stop) for signum in (signal.SIGINT, signal.SIGTERM)}
    try:
        with session as run:
            _run_interruptibly(lambda: jax.block_until_ready(run(keys, states, hyper, run_ids)))
    except BaseException as error:
        reporter.close()
        if reporter.error is not None:
            if isinstance(reporter.error, TrainingDiverged):  # so that it is not resumed into the same NaN
                (out / "diverged.txt").write_text(f"{reporter.error}\n")
            print(f"error: {reporter.error}", file=sys.stderr)
            return 1, None
        if reporter.stop_requested or isinstance(error, (TrainingInterrupted, KeyboardInterrupt)):
            steps = reporter.last_checkpoint
            cause = signal.Signals(stopped_by[0]).name if stopped_by else "SIGINT"
            print(f"\ninterrupted ({cause}); last checkpoints (env steps per seed): {steps} in {out}; "
                  f"`cosil resume {out}` continues the run", file=sys.stderr)
            return 128 + (stopped_by[0] if stopped_by else signal.SIGINT), None
        cause = _callback_error(error)
        if cause is not None:  # a host env (or another callback) raised: the checkpoints stand
            print(f"error: the run stopped: {cause}\nits last checkpoints (env steps per seed): "
                  f"{reporter.last_checkpoint} in {out}; `cosil resume {out}` continues it", file=sys.stderr)
            return 1, None
        raise
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
    reporter.close()
    if reporter.error is not None:  # the last checkpoints failed to save
        print(f"error: {reporter.error}", file=sys.stderr)
        return 1, None
    wall = time.time() - reporter.start_time
    return 0, ({"wall_seconds": wall} if hyper is not None else _finish(out, seeds, wall))


def _callback_error(error: BaseException):
    """The exception a host callback raised (a host env's worker that died, say), as its
    last line, from the runtime error XLA raises in its place; None for anything else."""
    import re

    import jax

    if not isinstance(error, jax.errors.JaxRuntimeError) or "CpuCallback error" not in str(error):
        return None
    lines = re.findall(r"^[A-Za-z_][\w.]*(?:Error|Exception): .*$", str(error), re.MULTILINE)
    return lines[-1] if lines else None


def _record_layout(run_dir: Path, lay) -> None:
    """run.json records the devices and mesh the run (or its last resumed part) ran on,
    and a resumed part that runs on other package versions or another machine than the
    run started on (_start_run) adds them to "resumed_on": they change the numbers."""
    from cosil_jax import provenance

    path = run_dir / "run.json"
    if path.is_file():
        record = json.loads(path.read_text())
        record["layout"] = lay.describe()
        now = provenance.describe()  # a run written before run.json kept them has none of its own
        if {k: record.get(k) for k in now} != now and now not in record.get("resumed_on", []):
            record.setdefault("resumed_on", []).append(now)
        path.write_text(json.dumps(record, indent=2))


def _finish(out: Path, seeds, wall: float) -> dict:
    """Writes summary.json of a completed run from its metrics.csv files, and drops the
    training states kept for resuming (the params checkpoints stay)."""
    import shutil

    from cosil_jax.compare import read_run

    record = read_run(out)
    summary = {"seeds": list(seeds), "wall_seconds": wall,
               "final_eval_success": record.success[:, -1].tolist(),
               "final_eval_return": record.returns[:, -1].tolist()}
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    for seed in seeds:
        shutil.rmtree(out / f"seed_{seed}" / "resume", ignore_errors=True)
    return summary


def _overrides(args) -> dict:
    import cosil_jax as cj

    return dict(cj.config.parse_override(text) for text in args.set)


def _check_seeds(seeds: int) -> None:
    import cosil_jax as cj

    if seeds < 1:
        raise cj.ConfigError(f"--seeds must be >= 1, got {seeds}")


def _train(args) -> int:
    import cosil_jax as cj

    _init_launch(args)
    cfg = cj.load_config(args.config, _overrides(args))
    _check_seeds(args.seeds)
    out = _new_run_dir(Path(args.out or f"runs/{cfg.env.name}_{cfg.algo.name}_{_started()}"))
    code, summary = _start_run(cfg, args.seeds, out, str(args.config), show_progress=not args.no_progress)
    return _report(code, summary, out)


def _report(code: int, summary, out: Path) -> int:
    """A finished run's summary: each seed's last evaluation, where the run is, and how
    to look at it."""
    if code == 0 and summary is None:
        import jax

        print(f"process {jax.process_index()}: done; process 0 wrote the run directory {out}")
    elif code == 0:
        print(f"\ndone in {summary['wall_seconds']:.0f} s; the last evaluation of each seed:")
        for seed, success, ret in zip(summary["seeds"], summary["final_eval_success"], summary["final_eval_return"]):
            print(f"  seed {seed}: success {success:.2f}, return {ret:.2f}")
        print(f"run directory: {out}  (metrics.csv and checkpoints per seed, summary.json)")
        print(f"curves: tensorboard --logdir {out}")
        print(f"watch it: cosil render {out} --out {out / 'episode.gif'}")
    return code


def _resume(args) -> int:
    _init_launch(args)
    run_dir = Path(args.run_dir)
    if (run_dir / "sweep.json").is_file():
        return _resume_sweep(run_dir, show_progress=not args.no_progress)
    code, summary = _resume_run(run_dir, show_progress=not args.no_progress)
    return _report(code, summary, run_dir)


def _train_expert(args) -> int:
    """Trains a Markovian policy on the privileged state and saves it as a state expert."""
    import jax

    import cosil_jax as cj
    from cosil_jax import checkpoint
    from cosil_jax.state_expert import expert_digest, save_expert
    from cosil_jax.train import make_evaluate, params_template

    cfg = cj.load_config(args.config, _overrides(args))
    if not cfg.env.observe_state or cfg.network.rnn != "none":
        raise cj.ConfigError("a state expert observes the full state without memory: set env.observe_state: true "
                             f"and network.rnn: none (got {cfg.env.observe_state} and {cfg.network.rnn!r})")
    out = Path(args.out)
    run_dir = out / "run"
    status = _run_status(run_dir, cfg, 1)
    if status == "finished":
        raise cj.ConfigError(f"{out} already holds a finished expert run; choose another --out (nothing was overwritten)")
    if status == "unfinished":  # the same command again continues an interrupted training
        print(f"continuing the unfinished expert training in {run_dir}")
    else:
        _new_run_dir(out)  # out holds the expert beside the run: nothing else may be there
    code = _continue_or_start(run_dir, status, cfg, 1, str(args.config), show_progress=not args.no_progress)
    directory = run_dir / f"seed_{cfg.seed}" / "checkpoints"
    step = checkpoint.latest_step(directory)
    interrupted = code in INTERRUPTED
    if code != 0 and (not interrupted or step is None):
        return code
    # Ctrl-C keeps what was learned: the last evaluation's checkpoint becomes the expert,
    # and the run keeps its resume states, so that the same command can continue it.
    if interrupted:
        print(f"the expert is the policy at {step} env steps; the same command continues the training",
              file=sys.stderr)
    params = checkpoint.restore(directory, params_template(cfg))
    expert_dir = save_expert(out / "expert", cfg, params["actor"], step)
    result = make_evaluate(cfg, args.episodes)(params, jax.random.PRNGKey(args.eval_seed))
    report = {"env_steps": step, "episodes": args.episodes, "mean_return": result["return"],
              "success": result["success"], "config_source": str(args.config), "interrupted": interrupted,
              "sha256": expert_digest(expert_dir)}  # what the runs that load it record in run.json
    (out / "expert.json").write_text(json.dumps(report, indent=2))
    print(f"expert saved in {expert_dir}: mean return {result['return']:.1f} over {args.episodes} episodes "
          f"on the full state")
    return 0


def _run_status(run_dir: Path, cfg, num_seeds: int) -> str:
    """'new' (empty or absent), 'finished' or 'unfinished' for a run of exactly this config,
    these seeds and the same saved expert; an error for a run directory that holds
    anything else, which is never overwritten."""
    import cosil_jax as cj
    from cosil_jax import resume

    if not run_dir.exists() or not any(run_dir.iterdir()):
        return "new"
    if not (run_dir / "config.yaml").is_file() or not (run_dir / "run.json").is_file():
        raise cj.ConfigError(f"{run_dir} is not empty and is not a run directory; choose another --out")
    # Read back through load_config, so that keys added to the config since keep their defaults.
    stored = cj.load_config(run_dir / "config.yaml").to_dict()
    seeds = json.loads((run_dir / "run.json").read_text())["seeds"]
    if stored != cfg.to_dict() or seeds != [cfg.seed + i for i in range(num_seeds)]:
        raise cj.ConfigError(f"{run_dir} holds a run of another config or other seeds than this command "
                             "asks for; choose another --out (nothing was overwritten)")
    resume.check_expert(run_dir, cfg)  # a finished run with another expert is not reused either
    resume.check_rules(run_dir, cfg)  # nor one trained under other task rules
    return "finished" if (run_dir / "summary.json").is_file() else "unfinished"


def _continue_or_start(run_dir: Path, status: str, cfg, num_seeds: int, config_source: str,
                       show_progress: bool) -> int:
    """Continues the unfinished run in run_dir (status 'unfinished') or starts cfg there
    (status 'new', from _run_status). Returns the exit code."""
    if status == "unfinished":
        return _resume_run(run_dir, show_progress)[0]
    return _start_run(cfg, num_seeds, _new_run_dir(run_dir), config_source, show_progress)[0]


def _compare(args) -> int:
    import cosil_jax as cj
    from cosil_jax import compare, launch, local_processes, paper

    _init_launch(args)
    _check_seeds(args.seeds)
    config_dir = Path(args.configs) / args.domain
    available = sorted(p.stem for p in config_dir.glob("*.yaml"))
    if not available:
        raise cj.ConfigError(f"no configs for domain {args.domain!r} in {config_dir}; "
                             f"domains with configs: {', '.join(sorted(p.name for p in Path(args.configs).iterdir() if p.is_dir()))}")
    env_name = cj.load_config(config_dir / f"{available[0]}.yaml").env.name
    if args.algos is None:
        algos = paper.paper_algorithms(env_name)
    else:
        algos = [a.strip() for a in args.algos.split(",") if a.strip()]
        if not algos:
            raise cj.ConfigError("--algos must name at least one algorithm, e.g. --algos cosil,sac,bc")
    missing = [a for a in algos if a not in available]
    if missing:
        raise cj.ConfigError(f"no config for {', '.join(missing)} in {config_dir}; available: {', '.join(available)}")
    overrides = _overrides(args)
    # The budget first, so that --set has the last word; all errors before any run.
    configs = {a: cj.load_config(config_dir / f"{a}.yaml",
                                 {**paper.budget_overrides(env_name, a, args.budget), **overrides}) for a in algos}
    print(f"{args.domain}: {', '.join(algos)} at the {args.budget} budget, {args.seeds} seeds each")
    import jax

    if jax.process_count() > 1 and not args.out and local_processes.STARTED_VARIABLE not in os.environ:
        raise cj.ConfigError("a multi-host compare needs --out (the default name holds each host's own time)")
    out = Path(args.out or f"runs/compare_{args.domain}_{_started()}")
    if launch.is_writer():
        out.mkdir(parents=True, exist_ok=True)
    for algo, cfg in configs.items():
        run_dir = out / algo
        status = _run_status(run_dir, cfg, args.seeds)
        if status == "finished":
            print(f"{algo}: reusing the finished run in {run_dir}")
            continue
        print(f"{algo}: continuing the unfinished run in {run_dir}" if status == "unfinished"
              else f"{algo}: training {args.seeds} seeds into {run_dir}")
        code = _continue_or_start(run_dir, status, cfg, args.seeds, str(config_dir / f"{algo}.yaml"),
                                  show_progress=not args.no_progress)
        if code != 0:
            return code
    if not launch.is_writer():
        return 0
    metric = compare.metric_for(configs[algos[0]].env.name)
    records = [compare.read_run(out / a) for a in algos]
    table_md, table_csv = compare.write_table(records, out, metric)
    figure = compare.plot_curves(records, out / "curves.png", metric, title=args.domain)
    print((out / "comparison.md").read_text())
    print(f"table: {table_md}, {table_csv}; figure: {figure}")
    return 0


def _grid_sweep(args) -> int:
    """cosil sweep: every grid point x seed as one vmapped, sharded program (one compile)."""
    import cosil_jax as cj
    from cosil_jax import grid as grid_lib

    _init_launch(args)
    _check_seeds(args.seeds)
    grid = grid_lib.parse_grid(args.grid)
    overrides = _overrides(args)
    clash = sorted(set(grid) & set(overrides))
    if clash:
        raise cj.ConfigError(f"{', '.join(clash)} is given by both --grid and --set; keep one")
    base = cj.load_config(args.config, overrides)
    points = grid_lib.points(grid)
    configs = [cj.load_config(args.config, {**overrides, **point}) for point in points]  # all errors first
    names = [grid_lib.point_name(point) for point in points]
    if len(set(names)) < len(names):
        raise cj.ConfigError(f"two grid points share a name (values closer than 10 digits): {names}")
    out = _new_run_dir(Path(args.out or f"runs/sweep_{base.env.name}_{base.algo.name}_{_started()}"))
    with _locked(out):
        return _start_grid(args, base, grid, points, configs, names, overrides, out)


def _start_grid(args, base, grid, points, configs, names, overrides, out: Path) -> int:
    """Writes the sweep's directories and runs it (_grid_sweep has checked every point)."""
    from cosil_jax import launch, provenance
    from cosil_jax.resume import RULES, expert_digest_of_run

    seeds = [base.seed + i for i in range(args.seeds)]
    for point, cfg, name in zip(points, configs, names):
        point_dir = out / name
        record = {"seeds": seeds, "config_source": str(args.config), "rules": RULES, "grid_point": point,
                  **provenance.describe()}
        digest = expert_digest_of_run(cfg)
        if digest is not None:
            record["expert_sha256"] = digest
        if launch.is_writer():
            point_dir.mkdir()
            (point_dir / "config.yaml").write_text(yaml.safe_dump(cfg.to_dict(), sort_keys=False))
            (point_dir / "run.json").write_text(json.dumps(record, indent=2))
    if launch.is_writer():
        (out / "sweep.json").write_text(json.dumps(
            {"config_source": str(args.config), "overrides": overrides, "grid": grid, "seeds": seeds,
             "points": names}, indent=2))
    run_dirs, run_seeds, hyper = _grid_runs(out, names, points, seeds)
    print(f"sweep: {len(points)} grid points x {len(seeds)} seeds = {len(run_seeds)} runs in one program, into {out}")
    code, summary = _sweep(base, run_seeds, out, show_progress=not args.no_progress, hyper=hyper, run_dirs=run_dirs)
    return _finish_sweep(out, code, summary)


def _grid_runs(out: Path, names, points, seeds):
    """The runs of a grid, point-major: their directories, seeds and traced values
    (setting name -> [runs] float32)."""
    import numpy as np

    run_dirs, run_seeds, values = [], [], {key.split(".", 1)[1]: [] for key in points[0]}
    for name, point in zip(names, points):
        for seed in seeds:
            run_dirs.append(out / name)
            run_seeds.append(seed)
            for key, value in point.items():
                values[key.split(".", 1)[1]].append(value)
    return run_dirs, run_seeds, {k: np.asarray(v, np.float32) for k, v in values.items()}


def _sweep_runs(out: Path):
    """(point names, seeds, and _grid_runs) of the sweep recorded in out."""
    record = json.loads((out / "sweep.json").read_text())
    names, seeds = record["points"], record["seeds"]
    points = [json.loads((out / name / "run.json").read_text())["grid_point"] for name in names]
    return (names, seeds) + _grid_runs(out, names, points, seeds)


def _resume_sweep(out: Path, show_progress: bool) -> int:
    """Continues an interrupted sweep from the last evaluation that every run saved."""
    with _locked(out):
        return _continue_sweep(out, show_progress)


def _continue_sweep(out: Path, show_progress: bool) -> int:
    import cosil_jax as cj
    import jax
    import numpy as np

    from cosil_jax import launch, resume

    from cosil_jax.train import run_shape

    if (out / "diverged.txt").is_file():
        raise cj.ConfigError(f"{out} stopped because training diverged ({(out / 'diverged.txt').read_text().strip()}); "
                             "resuming would repeat it: change the config and sweep anew")
    names, seeds, run_dirs, run_seeds, hyper = _sweep_runs(out)
    # Points finished before an interruption (while the summaries were written) stay as
    # they are; the others run on as one program.
    todo = [i for i, d in enumerate(run_dirs) if not (d / "summary.json").is_file()]
    unfinished = sorted({run_dirs[i] for i in todo}, key=run_dirs.index)
    if not unfinished:
        return _finish_sweep(out, 0, {"wall_seconds": None})
    saved = [resume.saved_evaluations(d) for d in unfinished]
    if not all(saved):
        raise cj.ConfigError(f"{out}: a grid point saved no training state yet; remove {out} to start the sweep anew")
    k = min(max(s) for s in saved)
    plans = [resume.plan(d, at=k) for d in unfinished]  # every point is checked before any is trimmed
    if launch.is_writer():
        for _, trim in plans:
            trim()
    points = [point for point, _ in plans]
    cfg, env_steps = points[0].cfg, points[0].env_steps
    wall = max(p.wall_offset for p in points)
    print(f"resuming the sweep {out}: {k + 1} evaluations done ({env_steps} env steps per run)")
    if k + 1 == run_shape(cfg, cj.envs.env_spec(cfg.env.name).max_episode_steps).num_evals:
        return _finish_sweep(out, 0, {"wall_seconds": wall})  # stopped after the last evaluation
    states = jax.tree.map(lambda *x: np.concatenate(x), *[p.states for p in points])
    code, summary = _sweep(cfg, [run_seeds[i] for i in todo], out, show_progress, start_eval=k + 1, states=states,
                           wall_offset=wall, resumed_at_steps=env_steps,
                           hyper={name: v[todo] for name, v in hyper.items()}, run_dirs=[run_dirs[i] for i in todo])
    return _finish_sweep(out, code, summary)


def _finish_sweep(out: Path, code: int, summary) -> int:
    """Each point's summary, then the sweep's table and figure."""
    from cosil_jax import compare

    if code != 0:
        return code
    if summary is None:  # another process than 0: its share of the runs is done
        return _report(code, summary, out)
    names, seeds = _sweep_runs(out)[:2]
    for name in names:
        if summary["wall_seconds"] is not None and not (out / name / "summary.json").is_file():
            _finish(out / name, seeds, summary["wall_seconds"])
    record = json.loads((out / "sweep.json").read_text())
    cfg_env = yaml.safe_load((out / names[0] / "config.yaml").read_text())
    metric = compare.metric_for(cfg_env["env"]["name"])
    records = [compare.read_run(out / name) for name in names]
    table_md, table_csv = compare.write_table(records, out, metric, label="grid point", stem="sweep")
    figure = compare.plot_curves(records, out / "curves.png", metric,
                                 title=f"{cfg_env['env']['name']}, {cfg_env['algo']['name']}: {', '.join(record['grid'])}")
    if summary["wall_seconds"] is not None:
        print(f"\ndone in {summary['wall_seconds']:.0f} s (one compile)\n")
    print(table_md.read_text())
    print(f"table: {table_md}, {table_csv}; figure: {figure}; each point: cosil eval {out / names[0]}")
    return 0


def _init_launch(args) -> None:
    from cosil_jax import launch

    launch.initialize_distributed(args.coordinator, args.num_processes, args.process_id)


def _add_launch_args(parser) -> None:
    from cosil_jax import local_processes

    parser.add_argument("--layout", choices=local_processes.LAYOUTS,
                        default=os.environ.get(local_processes.DEFAULT_VARIABLE, "auto"),
                        help="auto (default; or $COSIL_LAYOUT): on a CPU with several cores, one pinned "
                             "process per core, each with its share of the runs vmapped (faster there), "
                             "else one process; one: one process; processes: one per core anyway")
    group = parser.add_argument_group("multi-host (every host runs the same command; process 0 writes)")
    group.add_argument("--coordinator", help="host:port of process 0 (or JAX_COORDINATOR_ADDRESS)")
    group.add_argument("--num-processes", type=int, help="number of processes (or JAX_NUM_PROCESSES)")
    group.add_argument("--process-id", type=int, help="this process's index, 0 first (or JAX_PROCESS_ID)")


def _run_config(run_dir: Path):
    """(config, seeds) of a run directory, or a clear error for anything else."""
    import cosil_jax as cj

    if not (run_dir / "config.yaml").is_file() or not (run_dir / "run.json").is_file():
        hint = "; it is a sweep: name one of its grid points" if (run_dir / "sweep.json").is_file() else ""
        raise cj.ConfigError(f"{run_dir} is not a run directory (no config.yaml and run.json){hint}")
    return cj.load_config(run_dir / "config.yaml"), json.loads((run_dir / "run.json").read_text())["seeds"]


def _eval(args) -> int:
    import jax

    from cosil_jax import checkpoint
    from cosil_jax.train import make_evaluate, params_template

    run_dir = Path(args.run_dir)
    cfg, seeds = _run_config(run_dir)
    template = params_template(cfg)
    evaluate = make_evaluate(cfg, args.episodes)  # one compile for all seeds
    for seed in seeds:
        directory = run_dir / f"seed_{seed}" / "checkpoints"
        if checkpoint.latest_step(directory) is None:
            print(f"seed {seed}: no checkpoint")
            continue
        step, params, damaged = checkpoint.restore_latest_good(directory, template)
        for error in damaged:
            print(f"seed {seed}: {error}; evaluating the checkpoint before it", file=sys.stderr)
        result = evaluate(params, jax.random.PRNGKey(args.eval_seed))
        print(f"seed {seed} (checkpoint at {step} env steps): success {result['success']:.3f} "
              f"return {result['return']:.3f} over {args.episodes} episodes")
    return 0


def _render(args) -> int:
    import jax

    import cosil_jax as cj
    from cosil_jax import checkpoint, render
    from cosil_jax.train import params_template

    run_dir = Path(args.run_dir)
    cfg, seeds = _run_config(run_dir)
    seed = seeds[0] if args.seed is None else args.seed
    if seed not in seeds:
        raise cj.ConfigError(f"--seed {seed}: the run has seeds {seeds}")
    if args.expert:
        actor, label = None, "expert"
    else:
        directory = run_dir / f"seed_{seed}" / "checkpoints"
        steps = checkpoint.all_steps(directory)
        if not steps:
            raise cj.ConfigError(f"{directory} holds no checkpoint")
        step = steps[-1] if args.checkpoint is None else args.checkpoint
        if step not in steps:
            raise cj.ConfigError(f"--checkpoint {step}: seed {seed} has checkpoints at {steps} env steps")
        actor = checkpoint.restore(directory, params_template(cfg), step=step)["actor"]
        label = f"{cfg.algo.name} seed {seed} @{step}"
    frames = []
    renderer = render.EpisodeRenderer(cfg)
    try:
        for episode in range(args.episodes):
            key = jax.random.PRNGKey(args.render_seed + episode)
            played = renderer(actor, key, label)
            if args.beside_expert and actor is not None:
                played = render.side_by_side(played, renderer(None, key, "expert"))
            frames += played
    finally:
        renderer.close()
    path = render.save_animation(frames[:: args.every], Path(args.out), scale=args.scale)
    print(f"wrote {path}: {args.episodes} episode(s), {len(frames)} frames")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="cosil", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    train = sub.add_parser("train", help="train a config over one or more seeds")
    train.add_argument("config", help="YAML config, e.g. configs/car_flag/cosil.yaml")
    train.add_argument("--seeds", type=int, default=1, help="number of seeds, run as one vmapped sweep")
    train.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                       help="override a config key, e.g. --set train.total_env_steps=20000")
    train.add_argument("--out", help="run directory (default runs/<env>_<algo>_<time>)")
    train.add_argument("--no-progress", action="store_true", help="no progress bar")
    _add_launch_args(train)
    train.set_defaults(func=_train)
    res = sub.add_parser("resume", help="continue an unfinished (interrupted or killed) run directory")
    res.add_argument("run_dir", help="a run directory of cosil train or of one algorithm of cosil compare")
    res.add_argument("--no-progress", action="store_true", help="no progress bar")
    _add_launch_args(res)
    res.set_defaults(func=_resume)
    te = sub.add_parser("train-expert", help="train a Markovian state expert and save it")
    te.add_argument("config", help="YAML config with env.observe_state: true and network.rnn: none")
    te.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a config key")
    te.add_argument("--out", required=True, help="folder for the run and the expert (expert/, expert.json)")
    te.add_argument("--episodes", type=int, default=100, help="evaluation episodes of the final expert")
    te.add_argument("--eval-seed", type=int, default=12345)
    te.add_argument("--no-progress", action="store_true", help="no progress bar")
    te.set_defaults(func=_train_expert)
    cmp = sub.add_parser("compare", help="train several algorithms on one domain and compare them")
    cmp.add_argument("domain", help="a folder of configs/, e.g. car_flag")
    cmp.add_argument("--algos", help="comma-separated algorithms, each with configs/<domain>/<algo>.yaml "
                                     "(default: the paper's list, cosil,bc,dagger,sac,bc2sac,bc_sac,advisor, "
                                     "and td3 on continuous actions)")
    cmp.add_argument("--budget", choices=("machine", "reference"), default="machine",
                     help="env steps, env count and update rate of the off-policy algorithms: the "
                          "reference's update rate either way (1 update per env step; 0.2 on LunarLander and "
                          "Block-Picking), with 'machine' a budget that fits a 2-core CPU (about 10k env steps, "
                          "40k on LunarLander: 1-3 h per algorithm for 4 seeds) and 'reference' the reference's "
                          "whole runs (50k-160k env steps). On-policy algorithms keep their configs' budget; "
                          "--set overrides either")
    cmp.add_argument("--seeds", type=int, default=4, help="seeds per algorithm, run as one vmapped sweep each")
    cmp.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                     help="override a config key for every algorithm")
    cmp.add_argument("--configs", default="configs", help="the folder holding <domain>/<algo>.yaml")
    cmp.add_argument("--out", help="comparison directory (default runs/compare_<domain>_<time>); "
                                   "algorithms finished there are reused, unfinished ones resumed")
    cmp.add_argument("--no-progress", action="store_true", help="no progress bars")
    _add_launch_args(cmp)
    cmp.set_defaults(func=_compare)
    sw = sub.add_parser("sweep", help="a hyper-parameter grid x seeds as one program (one compile)")
    sw.add_argument("config", help="YAML config, e.g. configs/car_flag/cosil.yaml")
    sw.add_argument("--grid", action="append", default=[], metavar="KEY=V1,V2,...",
                    help="values of a shape-free setting, e.g. --grid algo.Dbar=0,0.5,1.0 (repeat for a product)")
    sw.add_argument("--seeds", type=int, default=4, help="seeds per grid point")
    sw.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a config key")
    sw.add_argument("--out", help="sweep directory (default runs/sweep_<env>_<algo>_<time>), a run directory per point")
    sw.add_argument("--no-progress", action="store_true", help="no progress bar")
    _add_launch_args(sw)
    sw.set_defaults(func=_grid_sweep)
    rd = sub.add_parser("render", help="animate deterministic episodes of a run's policy (or of the expert)")
    rd.add_argument("run_dir")
    rd.add_argument("--out", required=True, help="an animation file, .gif or .mp4")
    rd.add_argument("--seed", type=int, help="which of the run's seeds (default: its first)")
    rd.add_argument("--episodes", type=int, default=1)
    rd.add_argument("--checkpoint", type=int, help="env step of the checkpoint (default: the last)")
    rd.add_argument("--expert", action="store_true", help="play the state expert instead of the policy")
    rd.add_argument("--every", type=int, default=1, help="keep every k-th frame (smaller files)")
    rd.add_argument("--scale", type=float, default=1.0, help="resize the frames by this factor")
    rd.add_argument("--beside-expert", action="store_true",
                    help="show the expert's episode from the same reset beside the policy's")
    rd.add_argument("--render-seed", type=int, default=0, help="PRNG seed of the episodes' resets")
    rd.set_defaults(func=_render)
    ev = sub.add_parser("eval", help="evaluate the checkpoints of a run directory")
    ev.add_argument("run_dir")
    ev.add_argument("--episodes", type=int, default=100)
    ev.add_argument("--eval-seed", type=int, default=12345)
    ev.set_defaults(func=_eval)
    return parser


def _num_runs(args) -> int:
    """How many runs a train, compare, sweep or resume command has (1 where it cannot be
    read: the command itself then reports what is wrong)."""
    try:
        if args.command in ("train", "compare"):
            return args.seeds
        if args.command == "sweep":
            from cosil_jax import grid as grid_lib

            return len(grid_lib.points(grid_lib.parse_grid(args.grid))) * args.seeds
        record = Path(args.run_dir) / "sweep.json"
        if record.is_file():
            sweep = json.loads(record.read_text())
            return len(sweep["points"]) * len(sweep["seeds"])
        return len(json.loads((Path(args.run_dir) / "run.json").read_text())["seeds"])
    except Exception:  # noqa: BLE001: any unreadable input is the command's own error to report
        return 1


def _processes_for(args) -> int:
    """The layout (cosil_jax/local_processes.py) of a run command, said on the terminal:
    how many local processes run it; 1 in a process that is already one of several."""
    from cosil_jax import local_processes

    if getattr(args, "layout", None) is None or args.coordinator or os.environ.get("JAX_COORDINATOR_ADDRESS"):
        return 1
    import jax

    runs = _num_runs(args)
    processes, why = local_processes.choose(args.layout, runs, jax.default_backend())
    if runs > 1:
        print(local_processes.describe(processes, runs, why))
    return processes


def main(argv=None) -> int:
    from cosil_jax import local_processes

    local_processes.pin()  # before JAX starts its threads
    argv = sys.argv[1:] if argv is None else list(argv)
    args = build_parser().parse_args(argv)
    from cosil_jax.config import ConfigError

    try:
        processes = _processes_for(args)
        if processes > 1:
            return local_processes.supervise(argv, processes)
        code = args.func(args)
    except (ConfigError, ValueError, FileNotFoundError) as error:
        print(f"error: {error}", file=sys.stderr)
        code = 2
    except BaseException:
        if not _one_of_several_processes():
            raise
        import traceback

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


def _one_of_several_processes() -> bool:
    jax = sys.modules.get("jax")  # not imported: not a JAX run
    return jax is not None and jax.distributed.is_initialized() and jax.process_count() > 1


if __name__ == "__main__":
    sys.exit(main())
