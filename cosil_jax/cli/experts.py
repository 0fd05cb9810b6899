"""`cosil train-expert`: a Markovian policy trained on the privileged state, saved as a state expert."""
import json
import sys
from pathlib import Path

import jax

from cosil_jax.cli import run_dirs
from cosil_jax.cli.parser import overrides
from cosil_jax.cli.running import continue_or_start
from cosil_jax.cli.signals import INTERRUPTED
from cosil_jax.core.config import ConfigError
from cosil_jax.envs.state_expert import expert_digest, save_expert
from cosil_jax.storage import checkpoint
from cosil_jax.training.train import make_evaluate, params_template
from cosil_jax.training.validate import load_config


def train_expert(args) -> int:
    cfg = load_config(args.config, overrides(args))
    if not cfg.env.observe_state or cfg.network.rnn != "none":
        raise ConfigError("a state expert observes the full state without memory: set env.observe_state: true "
                          f"and network.rnn: none (got {cfg.env.observe_state} and {cfg.network.rnn!r})")
    out = Path(args.out)
    run_dir = out / "run"
    status = run_dirs.run_status(run_dir, cfg, 1)
    if status == "finished":
        raise ConfigError(f"{out} already holds a finished expert run; choose another --out (nothing was overwritten)")
    if status == "unfinished":  # the same command again continues an interrupted training
        print(f"continuing the unfinished expert training in {run_dir}")
    else:
        run_dirs.new_run_dir(out)  # out holds the expert beside the run: nothing else may be there
    code = continue_or_start(run_dir, status, cfg, 1, str(args.config), show_progress=not args.no_progress)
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
