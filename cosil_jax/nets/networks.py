"""Networks of docs/method.md#settings: per-step encoders, a recurrent core, policy and twin-Q heads.

Sequences are time-major, [T, B, ...]. The actor and the critic each own a recurrent
encoder whose input at step t is (previous action, current observation).
"""
import math
from typing import Any, NamedTuple, Optional, Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp

from cosil_jax.core.config import NetworkConfig
from cosil_jax.nets.encoders import OBS_ENCODERS
from cosil_jax.nets.gru import gru_scan
from cosil_jax.nets.lstm import lstm_scan
from cosil_jax.nets.packing import per_step
from cosil_jax.nets.precision import MATMUL_DTYPES, dot_general_for

LOG_STD_MIN, LOG_STD_MAX = -20.0, 2.0


def dense(features: int, matmul_dtype: str, name=None) -> nn.Dense:
    """nn.Dense whose product runs with `matmul_dtype` operands (cosil_jax/nets/precision.py)."""
    return nn.Dense(features, dot_general=dot_general_for(MATMUL_DTYPES[matmul_dtype]), name=name)


class MLP(nn.Module):
    """Dense layers with ReLU between them, applied to the last axis."""

    sizes: Sequence[int]
    activate_final: bool = False
    matmul_dtype: str = "float32"

    @nn.compact
    def __call__(self, x):
        x, unflatten = flatten_leading(x)
        for i, size in enumerate(self.sizes):
            x = dense(size, self.matmul_dtype, name=f"Dense_{i}")(x)
            if i < len(self.sizes) - 1 or self.activate_final:
                x = nn.relu(x)
        return unflatten(x)


def flatten_leading(x):
    """[..., F] -> [N, F] and the function that restores the leading axes of a result.

    XLA's CPU backward of a dense layer over [T, B, F] (contracting two axes) is several
    times slower than over [T*B, F], so every per-step layer runs on flattened inputs.
    """
    lead = x.shape[:-1]
    return x.reshape(-1, x.shape[-1]), lambda y: y.reshape(lead + y.shape[-1:])


def orthogonal(key, shape, dtype=jnp.float32):
    """A random matrix with orthonormal rows (or columns, when taller than wide): the
    polar factor of a Gaussian matrix, which is Haar-distributed like the QR-based
    initialiser, computed with matmuls only (Newton-Schulz iterations).

    Why not flax's orthogonal(): its QR runs in LAPACK, and under vmap (a seed sweep)
    the batched QR's parallel map deadlocked XLA's thread pool on this 2-core CPU: two
    concurrent QRs each waited for pool threads the other held, and training hung at 0%
    CPU right after compiling.
    """
    rows, cols = shape
    tall = rows > cols
    g = jax.random.normal(key, (cols, rows) if tall else (rows, cols), jnp.float32)
    short, long = sorted(g.shape)
    # Singular values of g lie near [sqrt(long) - sqrt(short), sqrt(long) + sqrt(short)];
    # scaled into (0, 1) they converge to 1 under x <- 1.5 x - 0.5 x x^T x.
    x = g / (1.2 * (math.sqrt(long) + math.sqrt(short)))
    for _ in range(30):
        x = 1.5 * x - 0.5 * (x @ x.T) @ x
    return (x.T if tall else x).astype(dtype)


class GRU(nn.Module):
    """GRU whose input projections for all steps are one matmul; only the recurrence scans
    (cosil_jax/nets/gru.py, with its hand-written backward pass)."""

    size: int
    matmul_dtype: str = "float32"

    @nn.compact
    def __call__(self, xs, carry, rows=None, resets=None):
        x_proj = per_step(dense(3 * self.size, self.matmul_dtype, name="input"), xs, rows=rows)
        w_h = self.param("hidden_kernel", orthogonal, (self.size, 3 * self.size))
        b_h = self.param("hidden_bias", nn.initializers.zeros, (3 * self.size,))
        hs = gru_scan(w_h, b_h, x_proj, carry, MATMUL_DTYPES[self.matmul_dtype], resets)
        return hs, hs[-1]


class LSTM(nn.Module):
    """LSTM with the same split: one input matmul for the sequence, a scanned recurrence
    (cosil_jax/nets/lstm.py, with its hand-written backward pass)."""

    size: int
    matmul_dtype: str = "float32"

    @nn.compact
    def __call__(self, xs, carry, rows=None, resets=None):
        x_proj = per_step(dense(4 * self.size, self.matmul_dtype, name="input"), xs, rows=rows)
        w_h = self.param("hidden_kernel", orthogonal, (self.size, 4 * self.size))
        hs, cs = lstm_scan(w_h, x_proj, *carry, MATMUL_DTYPES[self.matmul_dtype], resets)
        return hs, (hs[-1], cs[-1])


class Memoryless(nn.Module):
    """FC(., size)+ReLU at each step in place of the RNN; the carry passes through
    unchanged. With it the encoder is a Markovian MLP (network.rnn: none)."""

    features: int
    matmul_dtype: str = "float32"

    @nn.compact
    def __call__(self, xs, carry, rows=None, resets=None):
        layer = dense(self.features, self.matmul_dtype)
        return per_step(lambda x: nn.relu(layer(x)), xs, rows=rows), carry


class RecurrentEncoder(nn.Module):
    """FC(dim(O), 32)+ReLU (or an image encoder, network.obs_encoder: cosil_jax/nets/encoders.py)
    and FC(|A|, 8)+ReLU embeddings feeding a GRU or LSTM. With rnn "none" the observation
    embedding alone feeds a memoryless layer: no history, not even the previous action.
    Observations may arrive in a compact dtype (uint8 views); they are read as float32."""

    config: NetworkConfig

    def setup(self):
        c = self.config
        image = OBS_ENCODERS[c.obs_encoder]
        self.obs_embed = dense(c.obs_embed, c.matmul_dtype) if image is None else image()
        if c.rnn == "none":
            self.core = Memoryless(c.rnn_size, c.matmul_dtype)
        else:
            self.action_embed = dense(c.action_embed, c.matmul_dtype)
            self.core = (GRU if c.rnn == "gru" else LSTM)(c.rnn_size, c.matmul_dtype)

    def __call__(self, prev_action, obs, carry, rows=None, resets=None):
        """rows: the valid rows of a batch (cosil_jax/nets/packing.py), or None for all;
        resets [T, B]: the steps that begin an episode, where the RNN state is zeroed
        (sequences that cross episode boundaries, cosil_jax/training/on_policy.py), or None."""
        def embed(a, o):
            x = nn.relu(self.obs_embed(o.astype(jnp.float32)))
            if self.config.rnn != "none":
                x = jnp.concatenate([nn.relu(self.action_embed(a)), x], -1)
            return x

        return self.core(per_step(embed, prev_action, obs, rows=rows), carry, rows, resets)


class GaussianHead(nn.Module):
    """MLP [128, 128] to the mean and log-std of a Gaussian that is tanh-squashed later."""

    sizes: Sequence[int]
    action_size: int
    matmul_dtype: str = "float32"

    @nn.compact
    def __call__(self, h):
        x, unflatten = flatten_leading(h)
        x = MLP(tuple(self.sizes), activate_final=True, matmul_dtype=self.matmul_dtype)(x)
        mean = dense(self.action_size, self.matmul_dtype, name="mean")(x)
        log_std = dense(self.action_size, self.matmul_dtype, name="log_std")(x)
        return unflatten(mean), unflatten(jnp.clip(log_std, LOG_STD_MIN, LOG_STD_MAX))


class CategoricalHead(nn.Module):
    """MLP [128, 128] to the logits of a categorical policy over |A| actions."""

    sizes: Sequence[int]
    action_size: int
    matmul_dtype: str = "float32"

    @nn.compact
    def __call__(self, h):
        x, unflatten = flatten_leading(h)
        x = MLP(tuple(self.sizes), activate_final=True, matmul_dtype=self.matmul_dtype)(x)
        return unflatten(dense(self.action_size, self.matmul_dtype, name="logits")(x))


class TwinQ(nn.Module):
    """Two Q heads on the critic's hidden state. Continuous (num_values None): the current
    action is an input and each head gives one value, [2, ...]. Discrete: the hidden
    state alone, and each head gives all num_values = |A| values, [2, ..., A]."""

    sizes: Sequence[int]
    matmul_dtype: str = "float32"
    num_values: int | None = None

    @nn.compact
    def __call__(self, h, action=None):
        x, unflatten = flatten_leading(h if action is None else jnp.concatenate([h, action], -1))
        sizes = tuple(self.sizes) + (self.num_values or 1,)
        qs = [unflatten(MLP(sizes, matmul_dtype=self.matmul_dtype, name=f"q{i}")(x)) for i in (1, 2)]
        return jnp.stack(qs) if self.num_values else jnp.stack(qs)[..., 0]


class ValueHead(nn.Module):
    """MLP [128, 128] to one state value V(h): the critic of the on-policy learners
    (cosil_jax/training/on_policy.py). It takes (and ignores) an action so that it is built and
    initialised like a Q head."""

    sizes: Sequence[int]
    matmul_dtype: str = "float32"

    @nn.compact
    def __call__(self, h, action=None):
        return MLP(tuple(self.sizes) + (1,), matmul_dtype=self.matmul_dtype)(h)[..., 0]


class Networks(NamedTuple):
    """The modules of a recurrent actor-critic and the sizes they were built for.

    Continuous: a tanh-Gaussian policy (mean, log_std) and Q(h, a). Discrete: a
    categorical policy (logits) and Q(h) over all actions; actions are one-hot vectors
    wherever the networks see them (RNN input, Q selection)."""

    actor_encoder: RecurrentEncoder
    policy_head: nn.Module
    critic_encoder: RecurrentEncoder
    q_head: nn.Module
    obs_size: int
    action_size: int
    discrete: bool = False
    # ADVISOR's auxiliary imitation-only policy head pi_IL on the actor's hidden state.
    il_head: Optional[nn.Module] = None

    @property
    def has_il_head(self) -> bool:
        return self.il_head is not None

    def init(self, key: jax.Array) -> dict:
        k1, k2, k3, k4, k5 = jax.random.split(key, 5)
        obs = jnp.zeros((1, 1, self.obs_size))
        act = jnp.zeros((1, 1, self.action_size))
        carry = self.initial_carry((1,))
        h = jnp.zeros((1, 1, self.actor_encoder.config.rnn_size))
        actor = {"encoder": self.actor_encoder.init(k1, act, obs, carry), "head": self.policy_head.init(k2, h)}
        if self.has_il_head:
            actor["il_head"] = self.il_head.init(k5, h)
        return {
            "actor": actor,
            "critic": {
                "encoder": self.critic_encoder.init(k3, act, obs, carry),
                "head": self.q_head.init(k4, h) if self.discrete else self.q_head.init(k4, h, act),
            },
        }

    def initial_carry(self, batch_shape: tuple) -> Any:
        """Zero RNN state: an array for a GRU, an (h, c) pair for an LSTM."""
        config = self.actor_encoder.config
        zeros = jnp.zeros(batch_shape + (config.rnn_size,))
        return (zeros, zeros) if config.rnn == "lstm" else zeros

    # Every method below takes `rows`: a batch's valid rows (cosil_jax/nets/packing.py), on
    # which alone the per-step layers then run (zeros elsewhere); None runs all rows.

    def actor(self, params, prev_action, obs, carry, rows=None, resets=None):
        """Policy parameters over a sequence ((mean, log_std), or logits when discrete),
        and the final RNN carry. resets: see RecurrentEncoder."""
        hs, carry = self.actor_hidden(params, prev_action, obs, carry, rows, resets)
        return self.policy(params, hs, rows), carry

    def actor_hidden(self, params, prev_action, obs, carry, rows=None, resets=None):
        """The actor's RNN states h_t over a sequence, and the final carry."""
        return self.actor_encoder.apply(params["encoder"], prev_action, obs, carry, rows, resets)

    def policy(self, params, hs, rows=None):
        if rows is None:
            return self.policy_head.apply(params["head"], hs)
        return per_step(lambda h: self.policy_head.apply(params["head"], h), hs, rows=rows)

    def il_policy(self, params, hs, rows=None):
        """pi_IL(h) of ADVISOR, in the same form as `policy`."""
        return per_step(lambda h: self.il_head.apply(params["il_head"], h), hs, rows=rows)

    def critic_hidden(self, params, prev_action, obs, rows=None):
        batch_shape = obs.shape[1:-1]
        hs, _ = self.critic_encoder.apply(params["encoder"], prev_action, obs, self.initial_carry(batch_shape), rows)
        return hs

    def value(self, params, prev_action, obs, carry, resets=None):
        """On-policy critics only (make_networks' state_value): V(h_t) over a sequence
        [T, B] from the critic's own RNN carry, and its final carry."""
        hs, carry = self.critic_encoder.apply(params["encoder"], prev_action, obs, carry, None, resets)
        return self.q_head.apply(params["head"], hs), carry

    def q(self, params, hs, action, rows=None):
        """Twin Q(h, a) [2, ...]; for discrete actions `action` is one-hot."""
        if self.discrete:
            return jnp.sum(self.q_all(params, hs, rows) * action, axis=-1)
        if rows is None:
            return self.q_head.apply(params["head"], hs, action)
        # The twin axis leads the head's output; per_step wants the rows first.
        q = per_step(lambda h, a: jnp.moveaxis(self.q_head.apply(params["head"], h, a), 0, -1), hs, action, rows=rows)
        return jnp.moveaxis(q, -1, 0)

    def q_all(self, params, hs, rows=None):
        """Discrete only: twin Q(h) over every action, [2, ..., A]."""
        if rows is None:
            return self.q_head.apply(params["head"], hs)
        q = per_step(lambda h: jnp.moveaxis(self.q_head.apply(params["head"], h), 0, 1), hs, rows=rows)
        return jnp.moveaxis(q, -2, 0)


def make_networks(config: NetworkConfig, obs_size: int, action_size: int, discrete: bool = False,
                  il_head: bool = False, state_value: bool = False) -> Networks:
    """state_value: the critic is V(h) (ValueHead) instead of the twin Q heads."""
    head = CategoricalHead if discrete else GaussianHead
    policy_head = head(config.head_sizes, action_size, config.matmul_dtype)
    q_head = (ValueHead(config.head_sizes, config.matmul_dtype) if state_value
              else TwinQ(config.head_sizes, config.matmul_dtype, num_values=action_size if discrete else None))
    return Networks(
        actor_encoder=RecurrentEncoder(config),
        policy_head=policy_head,
        critic_encoder=RecurrentEncoder(config),
        q_head=q_head,
        obs_size=obs_size,
        action_size=action_size,
        discrete=discrete,
        il_head=head(config.head_sizes, action_size, config.matmul_dtype) if il_head else None,
    )


def networks_for_env(config: NetworkConfig, env, il_head: bool = False, state_value: bool = False) -> Networks:
    """The networks for an environment's observation and action spaces."""
    return make_networks(config, env.observation_size, env.action_size, env.discrete, il_head, state_value)
