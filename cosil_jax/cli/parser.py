"""The `cosil` argument parser, and the helpers that read its common arguments."""
import argparse
import os

from cosil_jax.core.config import ConfigError, parse_override
from cosil_jax.tools import local_processes, paper

DESCRIPTION = """The `cosil` command line: train a config over seeds, resume an unfinished run, compare
algorithms on a domain, sweep a hyper-parameter grid, evaluate or render a finished run."""


def overrides(args) -> dict:
    return dict(parse_override(text) for text in args.set)


def check_seeds(seeds: int) -> None:
    if seeds < 1:
        raise ConfigError(f"--seeds must be >= 1, got {seeds}")


def _add_launch_args(parser) -> None:
    parser.add_argument("--layout", choices=local_processes.LAYOUTS,
                        default=os.environ.get(local_processes.DEFAULT_VARIABLE, "auto"),
                        help="auto (default; or $COSIL_LAYOUT): on a CPU with several cores, one pinned "
                             "process per core, each with its share of the runs vmapped (faster there), "
                             "else one process; one: one process; processes: one per core anyway")
    group = parser.add_argument_group("multi-host (every host runs the same command; process 0 writes)")
    group.add_argument("--coordinator", help="host:port of process 0 (or JAX_COORDINATOR_ADDRESS)")
    group.add_argument("--num-processes", type=int, help="number of processes (or JAX_NUM_PROCESSES)")
    group.add_argument("--process-id", type=int, help="this process's index, 0 first (or JAX_PROCESS_ID)")


def _set_arg(parser, help="override a config key") -> None:
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help=help)


def _no_progress_arg(parser, help="no progress bar") -> None:
    parser.add_argument("--no-progress", action="store_true", help=help)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="cosil", description=DESCRIPTION)
    sub = parser.add_subparsers(dest="command", required=True)
    train = sub.add_parser("train", help="train a config over one or more seeds")
    train.add_argument("config", help="YAML config, e.g. configs/car_flag/cosil.yaml")
    train.add_argument("--seeds", type=int, default=1, help="number of seeds, run as one vmapped sweep")
    _set_arg(train, "override a config key, e.g. --set train.total_env_steps=20000")
    train.add_argument("--out", help="run directory (default runs/<env>_<algo>_<time>)")
    _no_progress_arg(train)
    _add_launch_args(train)
    res = sub.add_parser("resume", help="continue an unfinished (interrupted or killed) run directory")
    res.add_argument("run_dir", help="a run directory of cosil train or of one algorithm of cosil compare")
    _no_progress_arg(res)
    _add_launch_args(res)
    te = sub.add_parser("train-expert", help="train a Markovian state expert and save it")
    te.add_argument("config", help="YAML config with env.observe_state: true and network.rnn: none")
    _set_arg(te)
    te.add_argument("--out", required=True, help="folder for the run and the expert (expert/, expert.json)")
    te.add_argument("--episodes", type=int, default=100, help="evaluation episodes of the final expert")
    te.add_argument("--eval-seed", type=int, default=12345)
    _no_progress_arg(te)
    cmp = sub.add_parser("compare", help="train several algorithms on one domain and compare them")
    cmp.add_argument("domain", help="a folder of configs/, e.g. car_flag")
    cmp.add_argument("--algos", help="comma-separated algorithms, each with configs/<domain>/<algo>.yaml "
                                     "(default: the paper's list, cosil,bc,dagger,sac,bc2sac,bc_sac,advisor, "
                                     "and td3 on continuous actions)")
    cmp.add_argument("--budget", choices=paper.BUDGETS, default="machine",
                     help="env steps, env count and update rate of the off-policy algorithms: the "
                          "reference's update rate either way (1 update per env step; 0.2 on LunarLander and "
                          "Block-Picking), with 'machine' a budget that fits a 2-core CPU (about 10k env steps, "
                          "40k on LunarLander: 1-3 h per algorithm for 4 seeds) and 'reference' the reference's "
                          "iterations times the step limit (50k-160k env steps; an upper bound where episodes end "
                          "early, as on Bumps-1D). On-policy algorithms keep their configs' budget; "
                          "--set overrides either")
    cmp.add_argument("--seeds", type=int, default=4, help="seeds per algorithm, run as one vmapped sweep each")
    _set_arg(cmp, "override a config key for every algorithm")
    cmp.add_argument("--configs", default="configs", help="the folder holding <domain>/<algo>.yaml")
    cmp.add_argument("--out", help="comparison directory (default runs/compare_<domain>_<time>); "
                                   "algorithms finished there are reused, unfinished ones resumed")
    _no_progress_arg(cmp, "no progress bars")
    _add_launch_args(cmp)
    sw = sub.add_parser("sweep", help="a hyper-parameter grid x seeds as one program (one compile)")
    sw.add_argument("config", help="YAML config, e.g. configs/car_flag/cosil.yaml")
    sw.add_argument("--grid", action="append", default=[], metavar="KEY=V1,V2,...",
                    help="values of a shape-free setting, e.g. --grid algo.Dbar=0,0.5,1.0 (repeat for a product)")
    sw.add_argument("--seeds", type=int, default=4, help="seeds per grid point")
    _set_arg(sw)
    sw.add_argument("--out", help="sweep directory (default runs/sweep_<env>_<algo>_<time>), a run directory per point")
    _no_progress_arg(sw)
    _add_launch_args(sw)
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
    ev = sub.add_parser("eval", help="evaluate the checkpoints of a run directory")
    ev.add_argument("run_dir")
    ev.add_argument("--episodes", type=int, default=100)
    ev.add_argument("--eval-seed", type=int, default=12345)
    return parser
