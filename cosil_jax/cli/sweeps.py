"""`cosil sweep`: every grid point x seed as one vmapped, sharded program (one compile), a
run directory per point under the sweep's directory, and its resume."""
import json
from pathlib import Path

import jax
import numpy as np
import yaml

from cosil_jax import envs
from cosil_jax.cli import run_dirs
from cosil_jax.cli.parser import check_seeds, overrides
from cosil_jax.cli.running import init_launch, report, run_seeds
from cosil_jax.core.config import ConfigError
from cosil_jax.tools import compare, launch, resume
from cosil_jax.tools import grid as grid_lib
from cosil_jax.training.train import run_shape
from cosil_jax.training.validate import load_config


def grid_sweep(args) -> int:
    init_launch(args)
    check_seeds(args.seeds)
    grid = grid_lib.parse_grid(args.grid)
    sets = overrides(args)
    clash = sorted(set(grid) & set(sets))
    if clash:
        raise ConfigError(f"{', '.join(clash)} is given by both --grid and --set; keep one")
    base = load_config(args.config, sets)
    points = grid_lib.points(grid)
    configs = [load_config(args.config, {**sets, **point}) for point in points]  # all errors first
    names = [grid_lib.point_name(point) for point in points]
    if len(set(names)) < len(names):
        raise ConfigError(f"two grid points share a name (values closer than 10 digits): {names}")
    out = run_dirs.new_run_dir(Path(args.out or f"runs/sweep_{base.env.name}_{base.algo.name}_{run_dirs.started()}"))
    with run_dirs.locked(out):
        return _start_grid(args, base, grid, points, configs, names, sets, out)


def _start_grid(args, base, grid, points, configs, names, sets, out: Path) -> int:
    """Writes the sweep's directories and runs it (grid_sweep has checked every point)."""
    seeds = [base.seed + i for i in range(args.seeds)]
    for point, cfg, name in zip(points, configs, names):
        run_dirs.write_run_record(out / name, cfg, seeds, str(args.config), grid_point=point)
    if launch.is_writer():
        (out / "sweep.json").write_text(json.dumps(
            {"config_source": str(args.config), "overrides": sets, "grid": grid, "seeds": seeds,
             "points": names}, indent=2))
    dirs, run_seed_list, hyper = _grid_runs(out, names, points, seeds)
    print(f"sweep: {len(points)} grid points x {len(seeds)} seeds = {len(run_seed_list)} runs in one program, "
          f"into {out}")
    code, summary = run_seeds(base, run_seed_list, out, show_progress=not args.no_progress, hyper=hyper,
                              run_dirs_of_runs=dirs)
    return _finish_sweep(out, code, summary)


def _grid_runs(out: Path, names, points, seeds):
    """The runs of a grid, point-major: their directories, seeds and traced values
    (setting name -> [runs] float32)."""
    dirs, run_seed_list, values = [], [], {key.split(".", 1)[1]: [] for key in points[0]}
    for name, point in zip(names, points):
        for seed in seeds:
            dirs.append(out / name)
            run_seed_list.append(seed)
            for key, value in point.items():
                values[key.split(".", 1)[1]].append(value)
    return dirs, run_seed_list, {k: np.asarray(v, np.float32) for k, v in values.items()}


def _sweep_runs(out: Path):
    """(point names, seeds, and _grid_runs) of the sweep recorded in out."""
    record = json.loads((out / "sweep.json").read_text())
    names, seeds = record["points"], record["seeds"]
    points = [json.loads((out / name / "run.json").read_text())["grid_point"] for name in names]
    return (names, seeds) + _grid_runs(out, names, points, seeds)


def resume_sweep(out: Path, show_progress: bool) -> int:
    """Continues an interrupted sweep from the last evaluation that every run saved."""
    with run_dirs.locked(out):
        return _continue_sweep(out, show_progress)


def _continue_sweep(out: Path, show_progress: bool) -> int:
    if (out / "diverged.txt").is_file():
        raise ConfigError(f"{out} stopped because training diverged ({(out / 'diverged.txt').read_text().strip()}); "
                          "resuming would repeat it: change the config and sweep anew")
    names, seeds, dirs, run_seed_list, hyper = _sweep_runs(out)
    # Points finished before an interruption (while the summaries were written) stay as
    # they are; the others run on as one program.
    todo = [i for i, d in enumerate(dirs) if not (d / "summary.json").is_file()]
    unfinished = sorted({dirs[i] for i in todo}, key=dirs.index)
    if not unfinished:
        return _finish_sweep(out, 0, {"wall_seconds": None})
    saved = [resume.saved_evaluations(d) for d in unfinished]
    if any(saved) and not all(saved):
        raise ConfigError(f"{out}: a grid point saved no training state yet; remove {out} to start the sweep anew")
    # Where no point has saved anything (stopped before the first evaluation), each plan
    # is evaluation 0 and the sweep starts from the beginning.
    k = min(max(s) for s in saved) if all(saved) else None
    plans = [resume.plan(d, at=k) for d in unfinished]  # every point is checked before any is trimmed
    if launch.is_writer():
        for _, trim in plans:
            trim()
    points = [point for point, _ in plans]
    cfg, env_steps, start = points[0].cfg, points[0].env_steps, points[0].start_eval
    wall = max(p.wall_offset for p in points)
    print(f"resuming the sweep {out}: {start} evaluations done ({env_steps} env steps per run)")
    if start == run_shape(cfg, envs.env_spec(cfg.env.name).max_episode_steps).num_evals:
        return _finish_sweep(out, 0, {"wall_seconds": wall})  # stopped after the last evaluation
    states = None if start == 0 else jax.tree.map(lambda *x: np.concatenate(x), *[p.states for p in points])
    code, summary = run_seeds(cfg, [run_seed_list[i] for i in todo], out, show_progress, start_eval=start,
                              states=states, wall_offset=wall, resumed_at_steps=env_steps,
                              hyper={name: v[todo] for name, v in hyper.items()},
                              run_dirs_of_runs=[dirs[i] for i in todo])
    return _finish_sweep(out, code, summary)


def _finish_sweep(out: Path, code: int, summary) -> int:
    """Each point's summary, then the sweep's table and figure."""
    if code != 0:
        return code
    if summary is None:  # another process than 0: its share of the runs is done
        return report(code, summary, out)
    names, seeds = _sweep_runs(out)[:2]
    for name in names:
        if summary["wall_seconds"] is not None and not (out / name / "summary.json").is_file():
            run_dirs.finish(out / name, seeds, summary["wall_seconds"])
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
