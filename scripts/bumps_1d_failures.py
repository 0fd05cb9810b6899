"""How a Bumps-1D policy's episodes end, at each saved checkpoint of a run, over every start
the task has: paid, or which way it failed, per start gap.

    python scripts/bumps_1d_failures.py RUN_DIR [RUN_DIR ...] [--steps S ...] [--expert]

An episode ends at its first push or after 100 steps, so a failed one ended in one of four
ways: the right bump pushed right at step b2 - x0 exactly from a start between the bumps
(the straight run whose reward is withheld: the expert's way from there), the left bump
pushed (the wrong bump: the policy did not tell them apart), the right bump pushed left,
or the 100-step limit. Each of the 39 layouts x 13 start cells is run once with the
policy's mode (as in evaluation) and weighted by its reset probability (layout 1/39, gap
1/3, cell 1 / the gap's width), so the columns are exact rates under the reset
distribution, not estimates. --expert adds the state expert's row, whose success is the
task's 0.825 (every failure a withheld straight run).

Columns: success; the four failure rates (they sum with success to 1); success from each
start gap (left of, between, right of the bumps); `felt`, the share of the episodes from
between the bumps whose finger was deflected by a bump before the episode's end (what
"feels with the compliant finger before it pushes" leaves in the observations; the
expert's straight run from there feels nothing unless it starts next to the right bump),
and the training alpha and D that metrics.csv recorded at the same evaluation.
"""
import argparse
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from cosil_jax.algorithms.registry import get_algorithm
from cosil_jax.cli.run_dirs import run_config
from cosil_jax.envs import env_from_config
from cosil_jax.nets.exploration import policy_mode
from cosil_jax.training.rollout import initial_actor_state, policy_step
from cosil_jax.training.train import networks_for
from envs_mjx.bumps_1d import LAYOUTS, NEUTRAL, NUM_CELLS
from probe_runs import checkpoints, train_columns

OUTCOMES = ("paid", "withheld", "wrong bump", "right bump left", "timeout")
GAPS = ("left", "between", "right")


def every_start():
    """(x0, bumps, gap, weight) of every start, the weights summing to 1."""
    starts = []
    for b1, b2 in LAYOUTS:
        gaps = [range(0, b1), range(b1 + 1, b2), range(b2 + 1, NUM_CELLS)]
        for gap, cells in enumerate(gaps):
            starts += [(x, (b1, b2), gap, 1.0 / (len(LAYOUTS) * 3 * len(cells))) for x in cells]
    x, bumps, gap, weight = map(np.array, zip(*starts))
    return x, bumps, gap, weight


STARTS = every_start()  # the same 507 starts for the probe and for weighing its outcomes


def make_probe(cfg, expert: bool):
    """A jitted probe: actor params -> per-start outcome index [N] and felt flag [N]."""
    env = env_from_config(cfg.env)
    networks = networks_for(cfg, env, get_algorithm(cfg.algo.name))
    x0, bumps0, _, _ = STARTS
    num = len(x0)

    def probe(actor_params):
        state = jax.vmap(env.reset_to)(jnp.asarray(x0), jnp.asarray(bumps0))
        actor = initial_actor_state(networks, num)

        def step(carry, _):
            state, actor, alive = carry
            if expert:
                action = state.info["expert_action"]
            else:
                action, actor = policy_step(networks, actor_params, actor, state.obs,
                                            lambda out: policy_mode(networks, out))
            before = state.info["bumps"]
            state = jax.vmap(env.step)(state, action)
            after, info = state.info["bumps"], state.info
            outcome = jnp.select(
                [info["success"] > 0, after[:, 1] > before[:, 1], after[:, 0] != before[:, 0], after[:, 1] < before[:, 1]],
                [0, 1, 2, 3], 4)
            ends = alive & (state.done > 0)
            felt = alive & ~ends & (info["finger"] != NEUTRAL)  # before the last step
            return (state, actor, alive & ~ends), (ends, outcome, felt)

        init = (state, actor, jnp.ones(num, bool))
        _, (ends, outcome, felt) = jax.lax.scan(step, init, None, length=env.max_episode_steps)
        # Every episode ends by step 100 (a push or the limit), so exactly one `ends` per column.
        return jnp.sum(jnp.where(ends, outcome, 0), axis=0), jnp.any(felt, axis=0)

    return jax.jit(probe)


def row(outcome, felt):
    _, _, gap, weight = STARTS
    outcome, felt = np.asarray(outcome), np.asarray(felt)
    rates = [float(np.sum(weight * (outcome == k))) for k in range(len(OUTCOMES))]
    by_gap = [float(np.sum(weight * (outcome == 0) * (gap == g)) / np.sum(weight * (gap == g))) for g in range(3)]
    between = gap == 1
    felt_between = float(np.sum(weight * felt * between) / np.sum(weight * between))
    return " | ".join(f"{v:.3f}" for v in rates + by_gap + [felt_between])


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs="+")
    parser.add_argument("--steps", type=int, nargs="*", help="only these checkpoints (env steps)")
    parser.add_argument("--expert", action="store_true", help="add the state expert's row")
    args = parser.parse_args()
    header = ("| run | seed | env steps | " + " | ".join(OUTCOMES) + " | " + " | ".join(f"success from {g}" for g in GAPS)
              + " | felt (between) | train alpha | train D |")
    print(header)
    print("| --- " * (header.count("|") - 1) + "|")
    for number, run in enumerate(map(Path, args.runs)):
        cfg, _ = run_config(run)
        if args.expert and number == 0:
            print(f"| expert | - | - | {row(*make_probe(cfg, expert=True)(None))} | - | - |", flush=True)
        probe = make_probe(cfg, expert=False)
        for seed, step, params, metrics in checkpoints(run, args.steps):
            alpha, d = train_columns(metrics)
            print(f"| {cfg.algo.name} | {seed} | {step} | {row(*probe(params['actor']))} | {alpha} | {d} |", flush=True)


if __name__ == "__main__":
    main()
