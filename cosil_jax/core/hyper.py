"""Shape-free hyper-parameters: the algo settings that may be traced inputs of train.

A hyper-parameter grid (`cosil sweep`) runs every grid point and seed as one vmapped
program with one compile. That works for a setting only if changing it changes no shape
and no Python control flow of the program: the learning rates, gamma, tau, the initial
alpha, Dbar, the target entropy ratio, and the baselines' weights and schedules (TRACEABLE). Such a value reaches the losses as a traced
scalar, by `with_values(algo, values)`, which puts it into the AlgoConfig where the
losses read it. Settings that change shapes or what is compiled (network sizes, batch
size, number of envs, the algorithm's name, D's form) cannot be swept this way.
"""
import dataclasses
from typing import Mapping, Optional

from cosil_jax.core.config import AlgoConfig, Config, ConfigError

# AlgoConfig fields that only enter the program as numbers (appendix G.2's grids, and the
# optimiser and TD settings). Kept explicit: a new field is shape-free only once checked.
TRACEABLE = (
    "gamma", "actor_lr", "critic_lr", "alpha_lr", "tau", "init_alpha", "Dbar", "target_entropy_ratio",
    "p_bc", "w_bc", "advisor_alpha", "dagger_decay_fraction",
    "exploration_noise", "target_noise", "target_noise_clip",
)


def check_traceable(dotted_keys) -> None:
    """Refuses keys that a one-compile grid cannot vary, naming the ones it can."""
    sections = {f.name: f.type for f in dataclasses.fields(Config)}
    for key in dotted_keys:
        section, _, name = key.partition(".")
        known = section in sections and dataclasses.is_dataclass(sections[section]) and \
            name in {f.name for f in dataclasses.fields(sections[section])}
        if not known:
            raise ConfigError(f"--grid {key}: unknown setting; sweepable: {', '.join('algo.' + n for n in TRACEABLE)}")
        if section != "algo" or name not in TRACEABLE:
            raise ConfigError(
                f"--grid {key}: a grid varies only settings that change no shape or compiled branch "
                f"(one program, one compile); {key} does. Sweepable: "
                f"{', '.join('algo.' + n for n in TRACEABLE)}. Run other settings as separate `cosil train` runs."
            )


def with_values(algo: AlgoConfig, new: Optional[Mapping]) -> AlgoConfig:
    """algo with some traceable settings replaced (by floats or traced scalars); None
    replaces nothing (a run that is no grid point)."""
    if new is None:
        return algo
    unknown = set(new) - set(TRACEABLE)
    if unknown:
        raise ConfigError(f"not traceable: {sorted(unknown)}; traceable: {', '.join(TRACEABLE)}")
    return dataclasses.replace(algo, **new)
