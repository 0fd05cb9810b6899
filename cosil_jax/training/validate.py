"""Loading a config: read it (cosil_jax/core/config.py), then check it against the registries.

Names (env, algorithm, network and precision choices) are checked against the modules
that define them, and sizes against each other and against the env, before anything is
built. This sits above the registries it reads, so config.py itself imports none.
"""
import math
from pathlib import Path
from typing import Any, Mapping, Optional, Union

from cosil_jax.algorithms.divergence import CONTINUOUS_FORMS
from cosil_jax.algorithms.registry import ALGORITHMS
from cosil_jax.core.config import Config, ConfigError, read_config
from cosil_jax.envs import env_options, env_spec
from cosil_jax.nets.encoders import ENCODER_INPUT_SIZE, OBS_ENCODERS
from cosil_jax.nets.precision import MATMUL_DTYPES
from cosil_jax.storage.buffer import capacity_for, min_capacity


def load_config(path: Union[str, Path, None] = None, overrides: Optional[Mapping[str, Any]] = None) -> Config:
    """Reads a YAML config (or the defaults when path is None), applies dotted overrides
    such as {"train.total_env_steps": 20000}, and validates the result."""
    cfg = read_config(path, overrides)
    validate(cfg)
    return cfg


def _require(ok: bool, message: str) -> None:
    if not ok:
        raise ConfigError(message)


def validate(cfg: Config) -> None:
    """Checks names against the registries and sizes against each other."""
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
    _require(
        cfg.network.matmul_dtype in MATMUL_DTYPES,
        f"network.matmul_dtype must be one of {', '.join(MATMUL_DTYPES)}, got {cfg.network.matmul_dtype!r}",
    )
    _require(cfg.network.obs_encoder in OBS_ENCODERS,
             f"network.obs_encoder must be one of {', '.join(OBS_ENCODERS)}, got {cfg.network.obs_encoder!r}")
    reads = ENCODER_INPUT_SIZE.get(cfg.network.obs_encoder)
    _require(reads is None or not cfg.env.observe_state,
             f"network.obs_encoder {cfg.network.obs_encoder} reads images, and with env.observe_state the "
             f"observation is the privileged state, a flat vector: use network.obs_encoder: mlp")
    _require(reads is None or getattr(spec, "observation_size", reads) == reads,
             f"network.obs_encoder {cfg.network.obs_encoder} reads observations of size {reads}; "
             f"{cfg.env.name} gives {getattr(spec, 'observation_size', None)}")
    for key in ("rnn_size", "obs_embed", "action_embed", "particles", "mgf_features", "vrm_rnn_size", "vrm_latent",
                "vrm_features"):
        _require(getattr(cfg.network, key) > 0, f"network.{key} must be positive")
    _require(0.0 < cfg.network.resample_alpha <= 1.0,
             f"network.resample_alpha must be in (0, 1], got {cfg.network.resample_alpha}")
    _require(all(s > 0 for s in cfg.network.head_sizes), "network.head_sizes must be positive")
    a = cfg.algo
    _require(0.0 <= a.gamma <= 1.0, f"algo.gamma must be in [0, 1], got {a.gamma}")
    _require(0.0 < a.tau <= 1.0, f"algo.tau must be in (0, 1], got {a.tau}")
    for key in ("actor_lr", "critic_lr", "alpha_lr", "init_alpha"):
        _require(getattr(a, key) > 0, f"algo.{key} must be positive, got {getattr(a, key)}")
    _require(a.divergence in CONTINUOUS_FORMS,
             f"algo.divergence must be one of {', '.join(CONTINUOUS_FORMS)}, got {a.divergence!r}")
    for key in ("p_bc", "w_bc"):
        _require(0.0 <= getattr(a, key) <= 1.0, f"algo.{key} must be in [0, 1], got {getattr(a, key)}")
    _require(0.0 < a.dagger_decay_fraction <= 1.0,
             f"algo.dagger_decay_fraction must be in (0, 1], got {a.dagger_decay_fraction}")
    for key in ("advisor_alpha", "exploration_noise", "target_noise", "target_noise_clip"):
        _require(getattr(a, key) >= 0, f"algo.{key} must be >= 0, got {getattr(a, key)}")
    _require(a.policy_delay >= 1, f"algo.policy_delay must be >= 1, got {a.policy_delay}")
    _require(a.model_lr > 0, f"algo.model_lr must be positive, got {a.model_lr}")
    for key, least in (("model_window", 1), ("model_burn_in", 0), ("klm_update_period", 1), ("fim_pretrain_updates", 0)):
        _require(getattr(a, key) >= least, f"algo.{key} must be >= {least}, got {getattr(a, key)}")
    algorithm = ALGORITHMS[a.name]
    why = algorithm.discrete if isinstance(algorithm.discrete, str) else "it is defined for continuous actions only"
    _require(algorithm.discrete is True or not spec.discrete,
             f"algo.name: {a.name} cannot train {cfg.env.name}, whose actions are discrete: {why}; "
             f"valid for it: {', '.join(sorted(n for n, al in ALGORITHMS.items() if al.discrete is True))}")
    _require(algorithm.continuous is True or spec.discrete,
             f"algo.name: {a.name} cannot train {cfg.env.name}, whose actions are continuous: {algorithm.continuous}; "
             f"valid for it: {', '.join(sorted(n for n, al in ALGORITHMS.items() if al.continuous is True))}")
    _require(0.0 <= a.gae_lambda <= 1.0, f"algo.gae_lambda must be in [0, 1], got {a.gae_lambda}")
    for key in ("clip_eps", "max_grad_norm", "ppo_epochs", "num_minibatches"):
        _require(getattr(a, key) > 0, f"algo.{key} must be positive, got {getattr(a, key)}")
    for key in ("value_coef", "entropy_coef"):
        _require(getattr(a, key) >= 0, f"algo.{key} must be >= 0, got {getattr(a, key)}")
    t = cfg.train
    for key in ("total_env_steps", "num_envs", "steps_per_iteration", "batch_size", "eval_every",
                "num_eval_episodes", "length_buckets", "pack_buckets", "buffer_size"):
        _require(getattr(t, key) > 0, f"train.{key} must be positive, got {getattr(t, key)}")
    _require(t.sample in ("episodes", "transitions"),
             f"train.sample must be 'episodes' or 'transitions', got {t.sample!r}")
    _require(t.sample == "episodes" or cfg.network.rnn == "none",
             f"train.sample: transitions carry no history, so they need network.rnn: none "
             f"(got {cfg.network.rnn!r}); a recurrent network samples episodes")
    per_iter = cfg.env_steps_per_iteration()
    if algorithm.on_policy and algorithm.particle_belief:
        pass  # DPFRL: one A2C update per rollout of steps_per_iteration steps (its n-step returns)
    elif algorithm.on_policy:
        # No buffer, no warm-up and no updates_per_step: each rollout of steps_per_iteration
        # steps per env gets ppo_epochs x num_minibatches updates.
        _require(t.num_envs % a.num_minibatches == 0,
                 f"algo.num_minibatches ({a.num_minibatches}) must divide train.num_envs ({t.num_envs}): "
                 "each minibatch holds whole env sequences")
    else:
        _require(t.random_init_episodes >= 1, "train.random_init_episodes must be >= 1 (updates need stored episodes)")
        _require(t.updates_per_step > 0, f"train.updates_per_step must be positive, got {t.updates_per_step}")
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
        algorithm.on_policy or capacity >= least,
        f"train.buffer_size ({t.buffer_size}) holds {capacity} episodes of {spec.max_episode_steps} steps; "
        f"it must hold at least 2 x num_envs ({least})",
    )
