"""VRM's variational recurrent model (Han, Doya and Tani, ICLR 2020): a latent-variable
LSTM that filters a history into a state d_t, trained to predict what it observes.

Rows follow the loop's convention: row t holds the previous action a_{t-1} (zeros at
t = 0) and x_t = the observation o_t with the previous reward r_{t-1} (the env wrapper
adapters.ObservePreviousReward appends it). One filtering step, from d_{t-1}:

    f_t = phi(x_t)                                     FC(128) + tanh, FC(128)
    prior      p(z_t | d_{t-1}, a_{t-1})               MLP(128, tanh) -> mean, softplus std
    posterior  q(z_t | d_{t-1}, a_{t-1}, f_t)          the same shape
    z_t ~ q;   d_t = LSTM([f_t, z_t], d_{t-1})
    decoder    p(x_t | d_{t-1}, z_t)                   MLP(128, 128, tanh) -> mean, softplus std + 1e-3

The decoder reads the posterior's sample, where the authors' code decodes the prior's
(docs/method.md#vrm). phi, the prior and the decoder need no recurrence: they run on all
rows at once outside the scan, which holds only the posterior and the LSTM. Image
observations (Block-Picking) go through the domain's CNN (cosil_jax/nets/encoders.py)
before phi; the decoder predicts the whole flat observation either way.
"""
import dataclasses
from typing import NamedTuple

import flax.linen as nn
import jax
import jax.numpy as jnp
from jax import lax

from cosil_jax.core.config import NetworkConfig
from cosil_jax.nets.encoders import OBS_ENCODERS
from cosil_jax.nets.networks import Networks, flatten_leading, make_networks, orthogonal

STD_FLOOR = 1e-3  # the decoder's softplus std is at least this, as in the authors' code


class Gaussian(NamedTuple):
    mean: jax.Array
    std: jax.Array


class Filtered(NamedTuple):
    """A filtered sequence, [T, B, ...] each: the states after each row and before it,
    the posterior's samples and the two distributions over z."""

    d: jax.Array  # d_t
    d_prev: jax.Array  # d_{t-1}
    z: jax.Array
    prior: Gaussian
    posterior: Gaussian


def _gaussian(out: jax.Array, floor: float = 0.0) -> Gaussian:
    mean, raw = jnp.split(out, 2, axis=-1)
    return Gaussian(mean, jax.nn.softplus(raw) + floor)


class _Tanh(nn.Module):
    """An MLP with tanh hidden layers, ending in a linear layer of `out` units."""

    hidden: tuple
    out: int

    @nn.compact
    def __call__(self, x):
        for size in self.hidden:
            x = jnp.tanh(nn.Dense(size)(x))
        return nn.Dense(self.out)(x)


class VariationalModel(nn.Module):
    config: NetworkConfig
    obs_size: int
    action_size: int

    def setup(self):
        c = self.config
        encoder = OBS_ENCODERS[c.obs_encoder]
        self.image = encoder() if encoder is not None else None
        self.phi_in = nn.Dense(c.vrm_features)
        self.phi_out = nn.Dense(c.vrm_features)
        self.prior_net = _Tanh((c.vrm_features,), 2 * c.vrm_latent)
        self.posterior_net = _Tanh((c.vrm_features,), 2 * c.vrm_latent)
        self.decoder_net = _Tanh((c.vrm_features, c.vrm_features), 2 * self.obs_size)
        self.cell = nn.OptimizedLSTMCell(c.vrm_rnn_size, recurrent_kernel_init=orthogonal)

    def features(self, x):
        """phi(x) on any leading shape."""
        flat, unflatten = flatten_leading(x)
        h = self.image(flat) if self.image is not None else flat.astype(jnp.float32)
        return unflatten(self.phi_out(jnp.tanh(self.phi_in(h))))

    def prior(self, d_prev, prev_action) -> Gaussian:
        return _gaussian(self.prior_net(jnp.concatenate([d_prev, prev_action], -1)))

    def posterior(self, d_prev, prev_action, f) -> Gaussian:
        return _gaussian(self.posterior_net(jnp.concatenate([d_prev, prev_action, f], -1)))

    def decode(self, d_prev, z) -> Gaussian:
        return _gaussian(self.decoder_net(jnp.concatenate([d_prev, z], -1)), STD_FLOOR)

    def step(self, carry, prev_action, f, noise):
        """One row: (new LSTM carry (c, d), z_t, q) from carry = (c, d_{t-1})."""
        q = self.posterior(carry[1], prev_action, f)
        z = q.mean + q.std * noise
        carry, _ = self.cell(carry, jnp.concatenate([f, z], -1))
        return carry, z, q

    def __call__(self, carry, prev_action, x, noise):
        """Initialises every part (one row of [B, ...] inputs)."""
        f = self.features(x)
        carry, z, _ = self.step(carry, prev_action, f, noise)
        return self.prior(carry[1], prev_action), self.decode(carry[1], z)


def initial_carry(config: NetworkConfig, batch_shape: tuple):
    """The zero state (c, d) of a model's LSTM."""
    zeros = jnp.zeros(batch_shape + (config.vrm_rnn_size,))
    return zeros, zeros


def init_model(model: VariationalModel, key: jax.Array) -> dict:
    c = model.config
    carry = initial_carry(c, (1,))
    return model.init(key, carry, jnp.zeros((1, model.action_size)), jnp.zeros((1, model.obs_size)),
                      jnp.zeros((1, c.vrm_latent)))


def filter_sequence(model: VariationalModel, params, prev_actions, xs, carry, noise, resets=None,
                    stop_gradient_at=None) -> tuple[Filtered, tuple]:
    """Filters [T, B, ...] rows from `carry`: returns (Filtered, the final carry).

    noise: [T, B, latent] standard normal draws for the posterior's samples. resets:
    [T, B], 1 where the state restarts from zero before the row (an episode's start, or
    where a burn-in begins). stop_gradient_at: [T, B], 1 where no gradient flows into the
    state entering the row (the first row of a training window after its burn-in)."""
    f = model.apply(params, xs, method=VariationalModel.features)
    zeros = jax.tree.map(jnp.zeros_like, carry)
    num_rows = xs.shape[0]
    resets = jnp.zeros(xs.shape[:2]) if resets is None else resets
    stops = jnp.zeros(xs.shape[:2]) if stop_gradient_at is None else stop_gradient_at

    def row(carry, inputs):
        a, f_t, eps, reset, stop = inputs
        carry = jax.tree.map(lambda z, c: jnp.where(reset[:, None] > 0, z, c), zeros, carry)
        carry = jax.tree.map(lambda c: jnp.where(stop[:, None] > 0, lax.stop_gradient(c), c), carry)
        d_prev = carry[1]
        carry, z, q = model.apply(params, carry, a, f_t, eps, method=VariationalModel.step)
        return carry, (carry[1], d_prev, z, q)

    carry, (d, d_prev, z, q) = lax.scan(row, carry, (prev_actions, f, noise, resets, stops), length=num_rows)
    prior = model.apply(params, d_prev, prev_actions, method=VariationalModel.prior)
    return Filtered(d, d_prev, z, prior, q), carry


class VRMNetworks(NamedTuple):
    """VRM's acting networks: the first-impression and the keep-learning model filter the
    history, and a Markovian SAC controller (Networks with rnn none) acts on their stopped
    states S_t = [d_fim_t, d_klm_t, x_t]; for image observations the keep-learning model's
    features phi(x_t) stand in for the pixels. Params: {"models": {"fim", "klm"},
    "policy": the controller's actor}; the carry is the two models' (c, d)."""

    model: VariationalModel
    controller: Networks
    image: bool = False

    needs_key = True  # the posterior's samples while acting (cosil_jax/training/rollout.py)

    @property
    def action_size(self) -> int:
        return self.controller.action_size

    @property
    def discrete(self) -> bool:
        return False

    def initial_carry(self, batch_shape: tuple):
        return initial_carry(self.model.config, batch_shape), initial_carry(self.model.config, batch_shape)

    def state_features(self, d_fim, d_klm, x, f_klm):
        """S_t, with no gradient to the models: RL never trains them."""
        seen = f_klm if self.image else x.astype(jnp.float32)
        return lax.stop_gradient(jnp.concatenate([d_fim, d_klm, seen], -1))

    def actor(self, params, prev_action, obs, carry, key=None, rows=None, resets=None):
        """One step of E envs ([1, E, ...] inputs, as rollout.policy_step passes them):
        the controller's policy output and the models' new carry."""
        a, x = prev_action[0], obs[0].astype(jnp.float32)
        size = (x.shape[0], self.model.config.vrm_latent)
        carries, features = [], []
        for name, part, k in zip(("fim", "klm"), carry, jax.random.split(key)):
            f = self.model.apply(params["models"][name], x, method=VariationalModel.features)
            part, _, _ = self.model.apply(params["models"][name], part, a, f, jax.random.normal(k, size),
                                          method=VariationalModel.step)
            carries.append(part)
            features.append(f)
        s = self.state_features(carries[0][1], carries[1][1], x, features[1])
        out, _ = self.controller.actor(params["policy"], prev_action, s[None], self.controller.initial_carry(size[:1]))
        return out, tuple(carries)


def make_vrm_networks(config: NetworkConfig, obs_size: int, action_size: int) -> VRMNetworks:
    image = OBS_ENCODERS[config.obs_encoder] is not None
    seen = config.vrm_features if image else obs_size
    controller = make_networks(dataclasses.replace(config, rnn="none", obs_encoder="mlp"),
                               2 * config.vrm_rnn_size + seen, action_size, False)
    return VRMNetworks(VariationalModel(config, obs_size, action_size), controller, image)
