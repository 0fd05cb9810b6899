"""`cosil train` and `cosil resume`."""
from pathlib import Path

from cosil_jax.cli import run_dirs, sweeps
from cosil_jax.cli.parser import check_seeds, overrides
from cosil_jax.cli.running import init_launch, report, resume_run, start_run
from cosil_jax.training.validate import load_config


def train(args) -> int:
    init_launch(args)
    cfg = load_config(args.config, overrides(args))
    check_seeds(args.seeds)
    out = run_dirs.new_run_dir(Path(args.out or f"runs/{cfg.env.name}_{cfg.algo.name}_{run_dirs.started()}"))
    code, summary = start_run(cfg, args.seeds, out, str(args.config), show_progress=not args.no_progress)
    return report(code, summary, out)


def resume(args) -> int:
    init_launch(args)
    run_dir = Path(args.run_dir)
    if (run_dir / "sweep.json").is_file():
        return sweeps.resume_sweep(run_dir, show_progress=not args.no_progress)
    code, summary = resume_run(run_dir, show_progress=not args.no_progress)
    return report(code, summary, run_dir)
