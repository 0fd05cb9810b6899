"""DPFRL's belief (Ma et al., ICLR 2020): a discriminative particle filter over K latent
states, aggregated into one vector, with A2C's policy and value heads on it.

Per step, from x_t = [relu(W_a a_{t-1}), f_o(o_t)] (f_o: FC(o, 64)+ReLU, FC(64, 64)+ReLU,
or the domain's image encoder, computed once per env and shared by the particles):
- transition, a PF-GRU per particle k:
      z = sig(W_z [h, x]),  r = sig(W_r [h, x]),  [m, s] = W_n [r * h, x],
      n = relu(Norm(m + softplus(s) * eps)),  eps ~ N(0, I),  h' = (1 - z) * n + z * h;
- observation weight: l' = log_softmax_k(l + f([h', x])), f an MLP;
- soft resampling, alpha = network.resample_alpha (0.9): q = alpha w + (1 - alpha) / K;
  K indices drawn from Cat(q) with replacement; new log-weight log(w_j / q_j),
  renormalised. Gradients flow through the weights, not through the draw;
- aggregation (MGF features, network.mgf_features = 256): mean = sum_k w_k h_k,
  M = sum_k w_k relu(Norm(W_m h_k)), belief b = relu(W_merge [mean, M]).
An episode's first step starts from h = 0 and uniform weights (the carry is replaced
there, so no gradient crosses the boundary either).

Where we depart from the authors' code, on purpose:
- Norm is a LayerNorm over each particle's features, one env at a time. Their code uses
  BatchNorm over the batch of envs (never in eval mode), so one env's belief depends on
  what the other envs observe.
- f is an MLP on [h', x] (FC 64 + ReLU, then FC 1). Their f is linear, so its x part is
  the same for every particle and cancels in the softmax: the observation weighs the
  particles only through h'.
- A continuous action is a tanh-squashed Gaussian, in the env's bounds (their Gaussian
  is unbounded), with the state-free log-std and the 0.01-scaled mean weights of theirs.

The noise of a step (eps and the resampling draws) comes from a key of that step, which
the collector keeps, so that the training pass recomputes the collecting belief exactly.
"""
import math
from typing import NamedTuple

import flax.linen as nn
import jax
import jax.numpy as jnp
from jax import lax

from cosil_jax.core.config import NetworkConfig
from cosil_jax.nets.encoders import OBS_ENCODERS
from cosil_jax.nets.networks import MLP, flatten_leading

EMBED = 64  # DPFRL's observation and action embeddings


class Particles(NamedTuple):
    """The carry: K latent states and their log-weights per env."""

    h: jax.Array  # [..., K, H]
    log_w: jax.Array  # [..., K], logsumexp 0 over K


class ParticleBelief(nn.Module):
    """The per-step pieces of the filter; `belief_scan` runs them over a sequence."""

    config: NetworkConfig

    def setup(self):
        c = self.config
        image = OBS_ENCODERS[c.obs_encoder]
        self.obs_embed = MLP((EMBED, EMBED), activate_final=True) if image is None else image()
        self.action_embed = nn.Dense(EMBED)
        self.gates = nn.Dense(2 * c.rnn_size)  # z and r
        self.candidate = nn.Dense(2 * c.rnn_size)  # m and s
        self.candidate_norm = nn.LayerNorm()
        self.obs_weight = MLP((EMBED, 1))
        self.mgf = nn.Dense(c.mgf_features, use_bias=False)
        self.mgf_norm = nn.LayerNorm()
        self.merge = nn.Dense(c.rnn_size)

    def embed(self, prev_action, obs):
        """x_t for every step and env, [..., X]: once per env, not per particle."""
        o, unflatten = flatten_leading(obs.astype(jnp.float32))
        x = self.obs_embed(o)
        if self.config.obs_encoder != "mlp":
            x = nn.relu(x)
        return jnp.concatenate([nn.relu(self.action_embed(prev_action)), unflatten(x)], -1)

    def transition(self, h, x, eps):
        """h' of every particle: h [B, K, H], x [B, X] (shared), eps [B, K, H]."""
        xk = jnp.broadcast_to(x[:, None], h.shape[:2] + x.shape[-1:])
        z, r = jnp.split(nn.sigmoid(self.gates(jnp.concatenate([h, xk], -1))), 2, -1)
        m, s = jnp.split(self.candidate(jnp.concatenate([r * h, xk], -1)), 2, -1)
        n = nn.relu(self.candidate_norm(m + nn.softplus(s) * eps))
        return (1.0 - z) * n + z * h

    def weigh(self, h, x):
        """f([h', x]) per particle, [B, K]."""
        xk = jnp.broadcast_to(x[:, None], h.shape[:2] + x.shape[-1:])
        return self.obs_weight(jnp.concatenate([h, xk], -1))[..., 0]

    def aggregate(self, p: Particles):
        """The belief vector b [B, H] of the weighted particles."""
        w = jnp.exp(p.log_w)[..., None]
        mean = jnp.sum(w * p.h, axis=-2)
        moments = jnp.sum(w * nn.relu(self.mgf_norm(self.mgf(p.h))), axis=-2)
        return nn.relu(self.merge(jnp.concatenate([mean, moments], -1)))

    def touch(self, prev_action, obs, p: Particles):
        """Calls every piece once (for init)."""
        x = self.embed(prev_action, obs)
        h = self.transition(p.h, x, jnp.zeros_like(p.h))
        return self.aggregate(p._replace(h=h)) + self.weigh(h, x)[..., :1]


def initial_particles(batch_shape: tuple, num_particles: int, size: int) -> Particles:
    """h = 0 and uniform weights."""
    return Particles(jnp.zeros(batch_shape + (num_particles, size)),
                     jnp.full(batch_shape + (num_particles,), -math.log(num_particles)))


def soft_resample(key, log_w, alpha: float):
    """(indices [B, K], new log-weights [B, K]) of soft resampling: K draws from
    q = alpha w + (1 - alpha) / K, each kept with weight w_j / q_j, renormalised."""
    k = log_w.shape[-1]
    log_q = jnp.logaddexp(math.log(alpha) + log_w, math.log(1.0 - alpha) - math.log(k)) if alpha < 1 else log_w
    index = jax.random.categorical(key, lax.stop_gradient(log_q), axis=-1, shape=(k,) + log_w.shape[:-1])
    index = jnp.moveaxis(index, 0, -1)
    picked = jnp.take_along_axis(log_w - log_q, index, axis=-1)
    return index, jax.nn.log_softmax(picked, axis=-1)


def filter_step(module: ParticleBelief, params, p: Particles, x, key, alpha: float, noise: bool = True):
    """One step of the filter for a batch of envs: (particles after, belief b [B, H])."""
    k_eps, k_draw = jax.random.split(key)
    eps = jax.random.normal(k_eps, p.h.shape) if noise else jnp.zeros_like(p.h)
    h = module.apply(params, p.h, x, eps, method=ParticleBelief.transition)
    log_w = jax.nn.log_softmax(p.log_w + module.apply(params, h, x, method=ParticleBelief.weigh), axis=-1)
    index, log_w = soft_resample(k_draw, log_w, alpha)
    h = jnp.take_along_axis(h, index[..., None], axis=-2)
    after = Particles(h, log_w)
    return after, module.apply(params, after, method=ParticleBelief.aggregate)


def belief_scan(module: ParticleBelief, params, prev_action, obs, carry: Particles, keys, alpha: float,
                resets=None, noise: bool = True):
    """Beliefs b_t [T, B, H] over a sequence [T, B, ...] with one key per step [T, 2],
    and the particles after it. resets [T, B]: the steps that begin an episode."""
    xs = module.apply(params, prev_action, obs, method=ParticleBelief.embed)
    resets = jnp.zeros(xs.shape[:2], bool) if resets is None else resets
    fresh = initial_particles(xs.shape[1:2], *carry.h.shape[-2:])

    def step(p, inputs):
        x, key, reset = inputs
        p = jax.tree.map(lambda a, b: jnp.where(reset.reshape(reset.shape + (1,) * (a.ndim - 1)), a, b), fresh, p)
        return filter_step(module, params, p, x, key, alpha, noise)

    return lax.scan(step, carry, (xs, keys, resets))[::-1]


class PolicyValueHeads(nn.Module):
    """A2C's heads on the belief: V = FC(H, 1), and a categorical FC(H, |A|) or a Gaussian
    whose mean FC starts at 0.01 of the default scale and whose log-std is a free vector
    starting at 0 (DPFRL's)."""

    action_size: int
    discrete: bool

    @nn.compact
    def __call__(self, b):
        value = nn.Dense(1, name="value")(b)[..., 0]
        if self.discrete:
            return nn.Dense(self.action_size, name="logits")(b), value
        scaled = nn.initializers.variance_scaling(1e-4, "fan_avg", "uniform")  # 0.01 x the weights' scale
        mean = nn.Dense(self.action_size, kernel_init=scaled, name="mean")(b)
        log_std = self.param("log_std", nn.initializers.zeros, (self.action_size,))
        return (mean, jnp.broadcast_to(log_std, mean.shape)), value


class BeliefNetworks(NamedTuple):
    """DPFRL's networks in the form the loop and evaluation read (cosil_jax/nets/networks.py's
    Networks): the actor holds the belief and both heads (A2C shares the belief between
    policy and value); the critic is empty. Its `actor` needs a key per call."""

    belief: ParticleBelief
    heads: PolicyValueHeads
    obs_size: int
    action_size: int
    discrete: bool
    resample_alpha: float
    num_particles: int
    il_head: None = None
    needs_key: bool = True  # rollout.policy_step passes one

    @property
    def has_il_head(self) -> bool:
        return False

    def init(self, key) -> dict:
        k1, k2 = jax.random.split(key)
        p = self.initial_carry((1,))
        params = self.belief.init(k1, jnp.zeros((1, self.action_size)), jnp.zeros((1, self.obs_size)), p,
                                  method=ParticleBelief.touch)
        b = jnp.zeros((1, self.belief.config.rnn_size))
        return {"actor": {"belief": params, "heads": self.heads.init(k2, b)}, "critic": {}}

    def initial_carry(self, batch_shape: tuple) -> Particles:
        return initial_particles(batch_shape, self.num_particles, self.belief.config.rnn_size)

    def beliefs(self, params, prev_action, obs, carry, keys, resets=None, noise=True):
        return belief_scan(self.belief, params["belief"], prev_action, obs, carry, keys, self.resample_alpha,
                           resets, noise)

    def heads_of(self, params, bs):
        """(policy output, V) of beliefs."""
        return self.heads.apply(params["heads"], bs)

    def actor(self, params, prev_action, obs, carry, rows=None, resets=None, key=None):
        """Policy output over a sequence [T, B] (T keys split from `key`), and the carry."""
        if key is None:
            raise ValueError("DPFRL's belief is stochastic: its actor needs a key")
        bs, carry = self.beliefs(params, prev_action, obs, carry, jax.random.split(key, obs.shape[0]), resets)
        return self.heads_of(params, bs)[0], carry


def make_belief_networks(config: NetworkConfig, obs_size: int, action_size: int, discrete: bool) -> BeliefNetworks:
    return BeliefNetworks(ParticleBelief(config), PolicyValueHeads(action_size, discrete), obs_size, action_size,
                          discrete, config.resample_alpha, config.particles)
