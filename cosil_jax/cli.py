"""The `cosil` command line: train a config over seeds, evaluate a finished run."""
import argparse
import json
import signal
import sys
import threading
import time
from pathlib import Path

import yaml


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


def _train(args) -> int:
    import jax
    import jax.numpy as jnp

    import cosil_jax as cj
    from cosil_jax.reporting import RunReporter, TrainingInterrupted
    from cosil_jax.train import run_shape

    overrides = dict(cj.config.parse_override(text) for text in args.set)
    cfg = cj.load_config(args.config, overrides)
    if args.seeds < 1:
        raise cj.ConfigError(f"--seeds must be >= 1, got {args.seeds}")
    out = Path(args.out or f"runs/{cfg.env.name}_{cfg.algo.name}_{time.strftime('%Y%m%d-%H%M%S')}")
    if out.exists() and any(out.iterdir()):
        raise cj.ConfigError(f"output directory {out} is not empty; choose another --out (nothing was overwritten)")
    out.mkdir(parents=True, exist_ok=True)
    seeds = [cfg.seed + i for i in range(args.seeds)]
    (out / "config.yaml").write_text(yaml.safe_dump(cfg.to_dict(), sort_keys=False))
    (out / "run.json").write_text(json.dumps({"seeds": seeds, "config_source": str(args.config)}, indent=2))

    env = cj.make_env(cfg.env.name, **cfg.env.kwargs)
    shape = run_shape(cfg, env.max_episode_steps)
    total_iterations = shape.num_evals * shape.iterations_per_eval
    total_steps = cfg.train.total_env_steps + shape.warmup_steps * cfg.train.num_envs
    keys = jnp.stack([jax.random.PRNGKey(s) for s in seeds])
    reporter = RunReporter(out, list(keys), seeds, total_steps, progress_every=max(1, total_iterations // 200),
                           show_progress=not args.no_progress)
    train = cj.make_train(cfg, reporter.reporter)
    run = jax.jit(jax.vmap(train)) if len(seeds) > 1 else jax.jit(train)

    def request_stop(signum, frame):
        if reporter.stop_requested:  # a second Ctrl-C: stop waiting for the next callback
            raise KeyboardInterrupt
        reporter.stop_requested = True

    previous = signal.signal(signal.SIGINT, request_stop)
    start = time.time()
    try:
        metrics = _run_interruptibly(lambda: jax.device_get(run(keys if len(seeds) > 1 else keys[0]).metrics))
    except BaseException as error:
        reporter.close()
        if reporter.error is not None:
            print(f"error: {reporter.error}", file=sys.stderr)
            return 1
        if reporter.stop_requested or isinstance(error, (TrainingInterrupted, KeyboardInterrupt)):
            steps = reporter.last_checkpoint
            print(f"\ninterrupted; last checkpoints (env steps per seed): {steps} in {out}", file=sys.stderr)
            return 130
        raise
    finally:
        signal.signal(signal.SIGINT, previous)
    reporter.close()
    wall = time.time() - start
    success = metrics["eval/success"].reshape(len(seeds), -1)[:, -1]
    returns = metrics["eval/return"].reshape(len(seeds), -1)[:, -1]
    summary = {"seeds": seeds, "wall_seconds": wall, "final_eval_success": success.tolist(),
               "final_eval_return": returns.tolist()}
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    print(f"done in {wall:.0f} s: final eval success {success.tolist()} return {[round(r, 3) for r in returns.tolist()]}")
    print(f"run directory: {out}")
    return 0


def _eval(args) -> int:
    import jax

    import cosil_jax as cj
    from cosil_jax import checkpoint
    from cosil_jax.learner import make_learner
    from cosil_jax.networks import networks_for_env
    from cosil_jax.train import final_params, make_evaluate

    run_dir = Path(args.run_dir)
    if not (run_dir / "config.yaml").is_file():
        raise cj.ConfigError(f"{run_dir} is not a run directory (no config.yaml)")
    cfg = cj.load_config(run_dir / "config.yaml")
    seeds = json.loads((run_dir / "run.json").read_text())["seeds"]
    env = cj.make_env(cfg.env.name, **cfg.env.kwargs)
    networks = networks_for_env(cfg.network, env)
    template = final_params(make_learner(networks, cfg, env.max_episode_steps).init(jax.random.PRNGKey(0)))
    evaluate = make_evaluate(cfg, args.episodes)  # one compile for all seeds
    for seed in seeds:
        directory = run_dir / f"seed_{seed}" / "checkpoints"
        step = checkpoint.latest_step(directory)
        if step is None:
            print(f"seed {seed}: no checkpoint")
            continue
        params = checkpoint.restore(directory, template)
        result = evaluate(params, jax.random.PRNGKey(args.eval_seed))
        print(f"seed {seed} (checkpoint at {step} env steps): success {result['success']:.3f} "
              f"return {result['return']:.3f} over {args.episodes} episodes")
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
    train.set_defaults(func=_train)
    ev = sub.add_parser("eval", help="evaluate the checkpoints of a run directory")
    ev.add_argument("run_dir")
    ev.add_argument("--episodes", type=int, default=100)
    ev.add_argument("--eval-seed", type=int, default=12345)
    ev.set_defaults(func=_eval)
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    from cosil_jax.config import ConfigError

    try:
        return args.func(args)
    except (ConfigError, ValueError, FileNotFoundError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
