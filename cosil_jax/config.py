"""Typed run configuration, loaded from YAML and validated before anything is built.

A config has four sections (env, network, algo, train) plus the seed. Every key is a
dataclass field with a type; unknown keys, wrong types and impossible sizes raise a
ConfigError that names the key and what would be valid.
"""
import dataclasses
import math
import types
import typing
from pathlib import Path
from typing import Any, Mapping, Optional, Union

import yaml


class ConfigError(ValueError):
    """A config key is unknown, has the wrong type, or an impossible value."""


@dataclasses.dataclass(frozen=True)
class EnvConfig:
    name: str = "car_flag"
    kwargs: dict = dataclasses.field(default_factory=dict)  # passed to the env constructor
    # Observe the privileged state instead of the partial observation (Markovian agents
    # such as the state expert, `cosil train-expert`).
    observe_state: bool = False
    # The time limit ends the task: the critic does not bootstrap through it (default:
    # it does, as the limit is only where the run stops watching).
    time_limit_terminal: bool = False


@dataclasses.dataclass(frozen=True)
class NetworkConfig:
    rnn: str = "gru"  # "gru", "lstm", or "none" (a Markovian MLP: Markovian SAC, state experts)
    rnn_size: int = 128
    obs_embed: int = 32  # FC(dim(O), 32) + ReLU
    action_embed: int = 8  # FC(|A|, 8) + ReLU
    head_sizes: tuple[int, ...] = (128, 128)
    # Operand precision of every network matmul, accumulated in float32 either way;
    # "bfloat16" is 1.5-2x faster on CPUs with AMX/AVX512-BF16 (cosil_jax/precision.py).
    matmul_dtype: str = "float32"


@dataclasses.dataclass(frozen=True)
class AlgoConfig:
    name: str = "cosil"
    gamma: float = 0.9
    actor_lr: float = 1e-3
    critic_lr: float = 1e-3
    alpha_lr: float = 1e-3
    tau: float = 0.005
    init_alpha: float = 1.0
    autotune_alpha: bool = True  # false keeps alpha at init_alpha
    # COSIL's divergence target: alpha grows while D > Dbar. A negative Dbar is never
    # reached (D >= 0), so alpha grows at every update (the reference's LunarLander).
    Dbar: float = 1.0
    # Continuous D: "pre_tanh" (mu - mean)^2, the reference's form, or "squashed"
    # (mu - tanh(mean))^2 (cosil_jax/divergence.py). Discrete D is the cross entropy.
    divergence: str = "pre_tanh"
    target_entropy: Optional[float] = None  # SAC; None means -|A|, or beta log|A| when discrete
    target_entropy_ratio: float = 0.7  # SAC-discrete's beta (the reference's default)
    # Baselines (SPEC 3; appendix G.2 grids in the comments).
    p_bc: float = 0.1  # bc2sac: fraction of env steps trained with BC, grid {0.1, ..., 0.9}
    w_bc: float = 0.5  # bc_sac: weight of the BC loss, grid {0.1, ..., 0.9}
    advisor_alpha: float = 20.0  # advisor: w = exp(-advisor_alpha D(mu, pi_IL)), grid {4, 8, 16, 32}
    dagger_decay_fraction: float = 0.5  # dagger: beta falls linearly from 1 to 0 over this fraction
    exploration_noise: float = 0.1  # td3: std of the behaviour noise
    target_noise: float = 0.2  # td3: std of the target policy smoothing noise
    target_noise_clip: float = 0.5  # td3: the smoothing noise is clipped to +-this
    policy_delay: int = 2  # td3: critic updates per actor and target update


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    total_env_steps: int = 160_000  # after the random-action warm-up
    num_envs: int = 1
    steps_per_iteration: int = 1  # env steps per env between update phases
    updates_per_step: float = 1.0  # gradient updates per env step
    batch_size: int = 32  # episodes, or transitions with sample: transitions
    # "episodes" (whole histories, which recurrent networks need) or "transitions"
    # (independent single steps, for Markovian networks: network.rnn: none).
    sample: str = "episodes"
    buffer_size: int = 1_000_000  # transitions
    random_init_episodes: int = 5
    eval_every: int = 4_000  # env steps
    num_eval_episodes: int = 20
    # Sequences are cut to the smallest of this many equal length buckets that holds the
    # longest sampled episode; 1 pads every sequence to the full episode length.
    length_buckets: int = 4


@dataclasses.dataclass(frozen=True)
class Config:
    env: EnvConfig = dataclasses.field(default_factory=EnvConfig)
    network: NetworkConfig = dataclasses.field(default_factory=NetworkConfig)
    algo: AlgoConfig = dataclasses.field(default_factory=AlgoConfig)
    train: TrainConfig = dataclasses.field(default_factory=TrainConfig)
    seed: int = 0

    def env_steps_per_iteration(self) -> int:
        return self.train.num_envs * self.train.steps_per_iteration

    def updates_per_iteration(self) -> int:
        return round(self.train.updates_per_step * self.env_steps_per_iteration())

    def to_dict(self) -> dict:
        return _plain(dataclasses.asdict(self))


def _plain(value):
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    return value


def load_config(path: Union[str, Path, None] = None, overrides: Optional[Mapping[str, Any]] = None) -> Config:
    """Reads a YAML config (or the defaults when path is None), applies dotted overrides
    such as {"train.total_env_steps": 20000}, and validates the result."""
    raw: dict = {}
    if path is not None:
        path = Path(path)
        if not path.is_file():
            raise ConfigError(f"config file not found: {path}")
        raw = yaml.safe_load(path.read_text()) or {}
        if not isinstance(raw, dict):
            raise ConfigError(f"{path}: the top level must be a mapping of sections")
    for dotted, value in (overrides or {}).items():
        _set_dotted(raw, dotted, value)
    cfg = _build(Config, raw, prefix="")
    validate(cfg)
    return cfg


def parse_override(text: str) -> tuple[str, Any]:
    """'train.num_envs=4' -> ('train.num_envs', 4); the value is read as YAML."""
    if "=" not in text:
        raise ConfigError(f"override {text!r} must look like key=value, e.g. train.num_envs=4")
    key, value = text.split("=", 1)
    return key.strip(), yaml.safe_load(value)


def _set_dotted(raw: dict, dotted: str, value: Any) -> None:
    parts = dotted.split(".")
    node = raw
    for part in parts[:-1]:
        node = node.setdefault(part, {})
        if not isinstance(node, dict):
            raise ConfigError(f"override {dotted!r}: {part!r} is not a section")
    node[parts[-1]] = value


def _build(cls, raw: Any, prefix: str):
    if not isinstance(raw, dict):
        raise ConfigError(f"{prefix.rstrip('.') or 'config'} must be a mapping, got {raw!r}")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    hints = typing.get_type_hints(cls)
    unknown = sorted(set(raw) - set(fields))
    if unknown:
        raise ConfigError(
            f"unknown config key '{prefix}{unknown[0]}'; valid keys in "
            f"{prefix.rstrip('.') or 'the top level'}: {', '.join(fields)}"
        )
    values = {}
    for name, value in raw.items():
        hint = hints[name]
        key = prefix + name
        if dataclasses.is_dataclass(hint):
            values[name] = _build(hint, value, key + ".")
        else:
            values[name] = _coerce(key, value, hint)
    return cls(**values)


def _coerce(key: str, value: Any, hint) -> Any:
    origin = typing.get_origin(hint)
    if origin in (Union, types.UnionType):
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        if value is None:
            return None
        return _coerce(key, value, args[0])
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{key} must be a list, got {value!r}")
        (item,) = typing.get_args(hint)[:1]
        return tuple(_coerce(f"{key}[{i}]", v, item) for i, v in enumerate(value))
    if hint is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{key} must be true or false, got {value!r}")
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer():
                return int(value)
            raise ConfigError(f"{key} must be an integer, got {value!r}")
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{key} must be a number, got {value!r}")
        return float(value)
    if hint in (str, dict):
        if not isinstance(value, hint):
            raise ConfigError(f"{key} must be a {hint.__name__}, got {value!r}")
        return value
    raise TypeError(f"config field {key} has an unsupported type {hint}")


def _require(ok: bool, message: str) -> None:
    if not ok:
        raise ConfigError(message)


def validate(cfg: Config) -> None:
    """Checks names against the registries and sizes against each other."""
    from cosil_jax.algorithms import ALGORITHMS
    from cosil_jax.buffer import capacity_for, min_capacity
    from cosil_jax.envs import env_options, env_spec

    try:
        spec = env_spec(cfg.env.name)
    except ValueError as error:
        raise ConfigError(f"env.name: {error}") from None
    options = env_options(cfg.env.name)
    for key in cfg.env.kwargs:
        _require(key in options, f"env.kwargs: {cfg.env.name} has no option {key!r}; valid: {', '.join(options) or 'none'}")
    _require(
        cfg.algo.name in ALGORITHMS,
        f"algo.name: unknown algorithm {cfg.algo.name!r}; valid: {', '.join(sorted(ALGORITHMS))}",
    )
    _require(cfg.network.rnn in ("gru", "lstm", "none"),
             f"network.rnn must be 'gru', 'lstm' or 'none', got {cfg.network.rnn!r}")
    from cosil_jax.precision import MATMUL_DTYPES

    _require(
        cfg.network.matmul_dtype in MATMUL_DTYPES,
        f"network.matmul_dtype must be one of {', '.join(MATMUL_DTYPES)}, got {cfg.network.matmul_dtype!r}",
    )
    for key in ("rnn_size", "obs_embed", "action_embed"):
        _require(getattr(cfg.network, key) > 0, f"network.{key} must be positive")
    _require(all(s > 0 for s in cfg.network.head_sizes), "network.head_sizes must be positive")
    a = cfg.algo
    _require(0.0 <= a.gamma <= 1.0, f"algo.gamma must be in [0, 1], got {a.gamma}")
    _require(0.0 < a.tau <= 1.0, f"algo.tau must be in (0, 1], got {a.tau}")
    for key in ("actor_lr", "critic_lr", "alpha_lr", "init_alpha"):
        _require(getattr(a, key) > 0, f"algo.{key} must be positive, got {getattr(a, key)}")
    from cosil_jax.divergence import CONTINUOUS_FORMS

    _require(a.divergence in CONTINUOUS_FORMS,
             f"algo.divergence must be one of {', '.join(CONTINUOUS_FORMS)}, got {a.divergence!r}")
    for key in ("p_bc", "w_bc"):
        _require(0.0 <= getattr(a, key) <= 1.0, f"algo.{key} must be in [0, 1], got {getattr(a, key)}")
    _require(0.0 < a.dagger_decay_fraction <= 1.0,
             f"algo.dagger_decay_fraction must be in (0, 1], got {a.dagger_decay_fraction}")
    for key in ("advisor_alpha", "exploration_noise", "target_noise", "target_noise_clip"):
        _require(getattr(a, key) >= 0, f"algo.{key} must be >= 0, got {getattr(a, key)}")
    _require(a.policy_delay >= 1, f"algo.policy_delay must be >= 1, got {a.policy_delay}")
    algorithm = ALGORITHMS[a.name]
    _require(algorithm.discrete or not spec.discrete,
             f"algo.name: {a.name} is defined for continuous actions only, and {cfg.env.name} is discrete; "
             f"valid for it: {', '.join(sorted(n for n, al in ALGORITHMS.items() if al.discrete))}")
    t = cfg.train
    for key in ("total_env_steps", "num_envs", "steps_per_iteration", "batch_size", "eval_every",
                "num_eval_episodes", "length_buckets", "buffer_size"):
        _require(getattr(t, key) > 0, f"train.{key} must be positive, got {getattr(t, key)}")
    _require(t.sample in ("episodes", "transitions"),
             f"train.sample must be 'episodes' or 'transitions', got {t.sample!r}")
    _require(t.sample == "episodes" or cfg.network.rnn == "none",
             f"train.sample: transitions carry no history, so they need network.rnn: none "
             f"(got {cfg.network.rnn!r}); a recurrent network samples episodes")
    _require(t.random_init_episodes >= 1, "train.random_init_episodes must be >= 1 (updates need stored episodes)")
    _require(t.updates_per_step > 0, f"train.updates_per_step must be positive, got {t.updates_per_step}")
    per_iter = cfg.env_steps_per_iteration()
    updates = t.updates_per_step * per_iter
    _require(
        math.isclose(updates, round(updates)) and round(updates) >= 1,
        f"train.updates_per_step * num_envs * steps_per_iteration must be a whole number >= 1, "
        f"got {t.updates_per_step} * {t.num_envs} * {t.steps_per_iteration} = {updates:g}",
    )
    _require(
        t.eval_every % per_iter == 0,
        f"train.eval_every ({t.eval_every}) must be a multiple of num_envs * steps_per_iteration ({per_iter})",
    )
    _require(
        t.total_env_steps % t.eval_every == 0,
        f"train.total_env_steps ({t.total_env_steps}) must be a multiple of train.eval_every ({t.eval_every})",
    )
    _require(
        t.length_buckets <= spec.max_episode_steps + 1,
        f"train.length_buckets must be at most max_episode_steps + 1 = {spec.max_episode_steps + 1}",
    )
    capacity, least = capacity_for(t.buffer_size, spec.max_episode_steps), min_capacity(t.num_envs)
    _require(
        capacity >= least,
        f"train.buffer_size ({t.buffer_size}) holds {capacity} episodes of {spec.max_episode_steps} steps; "
        f"it must hold at least 2 x num_envs ({least})",
    )
