"""`cosil eval` and `cosil render`: a finished (or stopped) run's checkpoints, evaluated or
animated."""
import sys
from pathlib import Path

import jax

from cosil_jax.cli.run_dirs import run_config
from cosil_jax.core.config import ConfigError
from cosil_jax.storage import checkpoint
from cosil_jax.tools import render
from cosil_jax.training.train import make_evaluate, params_template


def eval_run(args) -> int:
    run_dir = Path(args.run_dir)
    cfg, seeds = run_config(run_dir)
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


def render_run(args) -> int:
    run_dir = Path(args.run_dir)
    cfg, seeds = run_config(run_dir)
    seed = seeds[0] if args.seed is None else args.seed
    if seed not in seeds:
        raise ConfigError(f"--seed {seed}: the run has seeds {seeds}")
    if args.expert:
        actor, label = None, "expert"
    else:
        directory = run_dir / f"seed_{seed}" / "checkpoints"
        steps = checkpoint.all_steps(directory)
        if not steps:
            raise ConfigError(f"{directory} holds no checkpoint")
        step = steps[-1] if args.checkpoint is None else args.checkpoint
        if step not in steps:
            raise ConfigError(f"--checkpoint {step}: seed {seed} has checkpoints at {steps} env steps")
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
