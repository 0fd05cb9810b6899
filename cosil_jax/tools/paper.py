"""The paper's comparison: which algorithms it runs on each domain, and at what budget.

`cosil compare DOMAIN` with no --algos trains `paper_algorithms(domain)`, and its --budget
picks one of two budgets for the off-policy learners, both at the reference's env count
and update rate (1 env; 1 update per env step, or 0.2 on LunarLander and Block-Picking):
- "reference": the reference's whole run, its iterations times the episode's step limit;
  an upper bound, since the reference counts episodes: where they end early (Bumps-1D's,
  at the first push) its N episodes come in fewer env steps, and runs are compared at
  that episode count (scripts/at_episodes.py) rather than at their last evaluation;
- "machine" (the default): fewer env steps, so that 4 seeds of one algorithm take about
  one to three hours on a 2-core CPU.
On-policy learners (PPO, ADV-On) keep their configs' budget: they trade many more env
steps for cheap updates, and the paper compares them on their own (its figure 15). VRM
takes the budget's env steps at its own update rate (its authors' defaults, as the paper
runs it: one SAC update per env step).
"""
from typing import NamedTuple

from cosil_jax.algorithms.registry import get_algorithm
from cosil_jax.envs import env_spec

# The paper's main comparison (its learning curves per domain); TD3 is continuous only.
MAIN = ("cosil", "bc", "dagger", "sac", "bc2sac", "bc_sac", "advisor")
CONTINUOUS_ONLY = ("td3",)
BUDGETS = ("machine", "reference")


class Rate(NamedTuple):
    num_envs: int
    steps_per_iteration: int
    updates_per_step: float


class Budget(NamedTuple):
    total_env_steps: int  # after the random-action warm-up
    eval_every: int


EVERY_STEP = Rate(1, 1, 1.0)
EVERY_FIFTH = Rate(1, 5, 0.2)  # 5 env steps per iteration make 0.2 a whole update

# Domain: the reference's rate, its whole budget, and the machine's.
DOMAINS = {
    "car_flag": (EVERY_STEP, Budget(160_000, 4_000), Budget(10_000, 2_500)),  # 1000 x 160 steps
    "bumps_1d": (EVERY_STEP, Budget(50_000, 2_500), Budget(9_600, 2_400)),  # 500 x 100
    "bumps_2d": (EVERY_STEP, Budget(100_000, 5_000), Budget(10_000, 2_500)),  # 1000 x 100
    "minigrid_memory": (EVERY_STEP, Budget(100_000, 5_000), Budget(10_000, 2_500)),
    "minigrid_crossing": (EVERY_STEP, Budget(100_000, 5_000), Budget(10_000, 2_500)),
    "lunarlander_p": (EVERY_FIFTH, Budget(80_000, 4_000), Budget(40_000, 5_000)),  # 500 x 160
    "lunarlander_v": (EVERY_FIFTH, Budget(80_000, 4_000), Budget(40_000, 5_000)),
    "block_picking": (EVERY_FIFTH, Budget(100_000, 5_000), Budget(10_000, 2_500)),  # 2000 x 50; a GPU's
}


def paper_algorithms(env_name: str) -> list:
    """The algorithms the paper compares on this env, COSIL first."""
    return list(MAIN) + ([] if env_spec(env_name).discrete else list(CONTINUOUS_ONLY))


def budget_overrides(env_name: str, algo: str, budget: str) -> dict:
    """The config overrides that set `budget` ("machine" or "reference") for `algo` on
    `env_name`: env steps, evaluation period, env count and update rate. None for an
    on-policy algorithm, or an env that the paper does not run."""
    if budget not in BUDGETS:
        raise ValueError(f"unknown budget {budget!r}; valid: {', '.join(BUDGETS)}")
    if env_name not in DOMAINS or get_algorithm(algo).on_policy:
        return {}
    rate, reference, machine = DOMAINS[env_name]
    steps = reference if budget == "reference" else machine
    overrides = {"train.total_env_steps": steps.total_env_steps, "train.eval_every": steps.eval_every}
    if get_algorithm(algo).variational_models:
        return overrides
    return {**overrides, "train.num_envs": rate.num_envs, "train.steps_per_iteration": rate.steps_per_iteration,
            "train.updates_per_step": rate.updates_per_step}
