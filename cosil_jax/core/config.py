"""Typed run configuration: the dataclasses, and YAML read into them.

A config has four sections (env, network, algo, train) plus the seed. Every key is a
dataclass field with a type; unknown keys and wrong types raise a ConfigError that names
the key and what would be valid. Checks that need the registries above (env and
algorithm names, sizes against an env) live in cosil_jax/training/validate.py, whose
`load_config` is the one users call; `read_config` here only parses.
"""
import dataclasses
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
    # "mlp" (the FC above) or an image encoder of appendix table 3 (cosil_jax/nets/encoders.py):
    # "minigrid_cnn" for minigrid's 7x7x3 views, "nature_cnn" for Block-Picking's 84x84x3.
    obs_encoder: str = "mlp"
    action_embed: int = 8  # FC(|A|, 8) + ReLU
    head_sizes: tuple[int, ...] = (128, 128)
    # Operand precision of every network matmul, accumulated in float32 either way;
    # "bfloat16" is 1.5-2x faster on CPUs with AMX/AVX512-BF16 (cosil_jax/nets/precision.py).
    matmul_dtype: str = "float32"
    # DPFRL's particle belief (cosil_jax/nets/particle_belief.py; rnn_size is each particle's
    # latent size): K particles, MGF features, soft-resampling alpha (1: plain resampling).
    particles: int = 30
    mgf_features: int = 256
    resample_alpha: float = 0.9
    # VRM's two variational recurrent models (cosil_jax/nets/variational_model.py): LSTM
    # size, latent z size, feature and hidden size of phi, prior, posterior and decoder.
    vrm_rnn_size: int = 256
    vrm_latent: int = 64
    vrm_features: int = 128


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
    # (mu - tanh(mean))^2 (cosil_jax/algorithms/divergence.py). Discrete D is the cross entropy.
    divergence: str = "pre_tanh"
    target_entropy: Optional[float] = None  # SAC; None means -|A|, or beta log|A| when discrete
    target_entropy_ratio: float = 0.7  # SAC-discrete's beta (the reference's default)
    # Baselines (docs/method.md#baselines; appendix G.2 grids in the comments).
    p_bc: float = 0.1  # bc2sac: fraction of env steps trained with BC, grid {0.1, ..., 0.9}
    w_bc: float = 0.5  # bc_sac: weight of the BC loss, grid {0.1, ..., 0.9}
    advisor_alpha: float = 20.0  # advisor: w = exp(-advisor_alpha D(mu, pi_IL)); ADV-On's grid is {4, 8, 16, 32}
    dagger_decay_fraction: float = 0.5  # dagger: beta falls linearly from 1 to 0 over this fraction
    exploration_noise: float = 0.1  # td3: std of the behaviour noise
    target_noise: float = 0.2  # td3: std of the target policy smoothing noise
    target_noise_clip: float = 0.5  # td3: the smoothing noise is clipped to +-this
    policy_delay: int = 2  # td3: critic updates per actor and target update
    # On-policy learners, ppo and adv_on (cosil_jax/training/on_policy.py). Each iteration's rollout
    # is train.steps_per_iteration steps of each of train.num_envs envs.
    gae_lambda: float = 0.95  # GAE's lambda (appendix table 2: PPO 0.95, ADV-On 1.0)
    clip_eps: float = 0.2  # the probability ratio is clipped to 1 +- clip_eps
    ppo_epochs: int = 4  # passes over each rollout
    num_minibatches: int = 4  # each pass splits the envs' whole sequences into this many minibatches
    value_coef: float = 0.5  # weight of the value loss (V - R)^2 / 2
    entropy_coef: float = 0.01  # weight of the entropy bonus
    max_grad_norm: float = 0.5  # each network's gradient is clipped to this global norm
    # VRM (cosil_jax/training/vrm.py): Adam's learning rate of each model; the training window
    # of each sampled episode and the burn-in before it (filtered without gradient); the
    # keep-learning model's update every this many SAC updates (5: 0.2 per env step at one
    # SAC update per env step); the first-impression model's updates after the warm-up.
    model_lr: float = 8e-4
    model_window: int = 64
    model_burn_in: int = 64
    klm_update_period: int = 5
    fim_pretrain_updates: int = 5000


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
    # Within a length bucket, the per-step layers (encoders, heads) run on the valid rows
    # only, packed to the smallest of this many equal buckets of the batch's total
    # length that holds it (cosil_jax/nets/packing.py); 1 runs them on every row. Each bucket
    # is another compiled variant of the update.
    pack_buckets: int = 1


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


def read_config(path: Union[str, Path, None] = None, overrides: Optional[Mapping[str, Any]] = None) -> Config:
    """Reads a YAML config (or the defaults when path is None) and applies dotted overrides
    such as {"train.total_env_steps": 20000}; types are checked, names and sizes are not
    (cosil_jax.training.validate.load_config does both)."""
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
    return _build(Config, raw, prefix="")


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
