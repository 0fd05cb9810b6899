"""`cosil compare`: several algorithms on one domain, each a run of its own, then one table
and figure. Finished algorithms are reused and unfinished ones resumed, so a long
comparison carries over several sittings."""
import os
from pathlib import Path

import jax

from cosil_jax.cli import run_dirs
from cosil_jax.cli.parser import check_seeds, overrides
from cosil_jax.cli.running import continue_or_start, init_launch
from cosil_jax.core.config import ConfigError
from cosil_jax.tools import compare as compare_lib
from cosil_jax.tools import launch, local_processes, paper
from cosil_jax.training.validate import load_config


def compare(args) -> int:
    init_launch(args)
    check_seeds(args.seeds)
    config_dir = Path(args.configs) / args.domain
    available = sorted(p.stem for p in config_dir.glob("*.yaml"))
    if not available:
        domains = sorted(p.name for p in Path(args.configs).iterdir() if p.is_dir())
        raise ConfigError(f"no configs for domain {args.domain!r} in {config_dir}; domains with configs: "
                          f"{', '.join(domains)}")
    env_name = load_config(config_dir / f"{available[0]}.yaml").env.name
    if args.algos is None:
        algos = paper.paper_algorithms(env_name)
    else:
        algos = [a.strip() for a in args.algos.split(",") if a.strip()]
        if not algos:
            raise ConfigError("--algos must name at least one algorithm, e.g. --algos cosil,sac,bc")
    missing = [a for a in algos if a not in available]
    if missing:
        raise ConfigError(f"no config for {', '.join(missing)} in {config_dir}; available: {', '.join(available)}")
    sets = overrides(args)
    # The budget first, so that --set has the last word; all errors before any run.
    configs = {a: load_config(config_dir / f"{a}.yaml", {**paper.budget_overrides(env_name, a, args.budget), **sets})
               for a in algos}
    print(f"{args.domain}: {', '.join(algos)} at the {args.budget} budget, {args.seeds} seeds each")
    if jax.process_count() > 1 and not args.out and local_processes.STARTED_VARIABLE not in os.environ:
        raise ConfigError("a multi-host compare needs --out (the default name holds each host's own time)")
    out = Path(args.out or f"runs/compare_{args.domain}_{run_dirs.started()}")
    if launch.is_writer():
        out.mkdir(parents=True, exist_ok=True)
    for algo, cfg in configs.items():
        run_dir = out / algo
        status = run_dirs.run_status(run_dir, cfg, args.seeds)
        # Process 0 starts writing a new run at once, and the processes reach this point
        # seconds apart (reusing finished runs takes each its own time).
        launch.wait_for_every_process(f"status_of_{algo}")
        if status == "finished":
            print(f"{algo}: reusing the finished run in {run_dir}")
            continue
        print(f"{algo}: continuing the unfinished run in {run_dir}" if status == "unfinished"
              else f"{algo}: training {args.seeds} seeds into {run_dir}")
        code = continue_or_start(run_dir, status, cfg, args.seeds, str(config_dir / f"{algo}.yaml"),
                                 show_progress=not args.no_progress)
        if code != 0:
            return code
    if not launch.is_writer():
        return 0
    metric = compare_lib.metric_for(configs[algos[0]].env.name)
    records = [compare_lib.read_run(out / a) for a in algos]
    table_md, table_csv = compare_lib.write_table(records, out, metric)
    figure = compare_lib.plot_curves(records, out / "curves.png", metric, title=args.domain)
    print((out / "comparison.md").read_text())
    print(f"table: {table_md}, {table_csv}; figure: {figure}")
    return 0
