"""The Minigrid CNN of appendix table 3 (cosil_jax/nets/encoders.py), the networks that use
it on uint8 views, and the compact buffer that stores them."""
import chex
import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import cosil_jax as cj
from cosil_jax.nets.encoders import MinigridCNN
from cosil_jax.nets.networks import networks_for_env
from cosil_jax.training.train import train_state_template

MEMORY = "configs/minigrid_memory/cosil.yaml"


def test_cnn_layers_chain_as_documented():
    """One-hot planes 11 + 6 + 3 = 20 -> 16 -> pool -> 32 -> 64, 2x2 kernels, stride 1:
    a 7x7 view ends as 1x1x64."""
    params = MinigridCNN().init(jax.random.key(0), jnp.zeros((1, 147)))["params"]
    kernels = [params[f"Conv_{i}"]["kernel"].shape for i in range(3)]
    assert kernels == [(2, 2, 20, 16), (2, 2, 16, 32), (2, 2, 32, 64)]
    out = MinigridCNN().apply({"params": params}, jnp.zeros((5, 147), jnp.uint8))
    assert out.shape == (5, 64)


def _parameter_gradient(module, params, obs):
    """The gradient of a smooth function of the features, to compare two forms' backward passes."""
    return jax.grad(lambda q: jnp.sum(jnp.tanh(module.apply({"params": q}, obs))))(params)


class _ConvReference(nn.Module):
    """The table-3 chain written with flax's nn.Conv, the independent form of MinigridCNN."""

    @nn.compact
    def __call__(self, obs):
        view = obs.reshape((-1, 7, 7, 3)).astype(jnp.int32)
        x = jnp.concatenate([jax.nn.one_hot(view[..., c], n) for c, n in enumerate((11, 6, 3))], axis=-1)
        x = nn.relu(nn.Conv(16, (2, 2), padding="VALID")(x))
        x = nn.max_pool(x, (2, 2), strides=(2, 2))
        x = nn.relu(nn.Conv(32, (2, 2), padding="VALID")(x))
        x = nn.relu(nn.Conv(64, (2, 2), padding="VALID")(x))
        return x.reshape(x.shape[0], -1)


def test_the_im2col_convolutions_equal_nn_conv_in_init_output_and_gradient():
    views = jax.random.randint(jax.random.key(1), (9, 147), 0, 3).astype(jnp.uint8)
    ours = MinigridCNN().init(jax.random.key(0), views)["params"]
    reference = _ConvReference().init(jax.random.key(0), views)["params"]
    chex.assert_trees_all_equal(ours, reference)  # same names, shapes and initial values
    params = jax.tree.map(lambda x: x + 0.1 * jax.random.normal(jax.random.key(2), x.shape), ours)  # nonzero biases
    np.testing.assert_allclose(MinigridCNN().apply({"params": params}, views),
                               _ConvReference().apply({"params": params}, views), rtol=1e-5, atol=1e-6)
    chex.assert_trees_all_close(_parameter_gradient(MinigridCNN(), params, views),
                                _parameter_gradient(_ConvReference(), params, views), rtol=1e-4, atol=1e-6)


def test_networks_act_on_uint8_views():
    cfg = cj.load_config(MEMORY)
    env = cj.make_env("minigrid_memory")
    nets = networks_for_env(cfg.network, env)
    params = nets.init(jax.random.key(0))
    state = env.reset(jax.random.key(0))
    assert state.obs.dtype == jnp.uint8
    logits, _ = nets.actor(params["actor"], jnp.zeros((1, 1, 3)), state.obs[None, None], nets.initial_carry((1,)))
    assert logits.shape == (1, 1, 3) and np.all(np.isfinite(logits))


def test_buffer_keeps_views_and_states_as_uint8():
    """1e5 transitions of Memory S13: obs 101 rows x 147 bytes and state 101 x 176 bytes
    per episode slot (1000 slots): 32.6 MB, a quarter of float32's."""
    cfg = cj.load_config(MEMORY, {"train.buffer_size": 100_000})
    buf = train_state_template(cfg).collector.buffer
    assert buf.obs.dtype == jnp.uint8 and buf.state.dtype == jnp.uint8
    assert buf.obs.shape == (1000, 101, 147) and buf.state.shape == (1000, 101, 13 * 13 + 7)
    views_and_states = buf.obs.size + buf.state.size
    assert views_and_states == 1000 * 101 * (147 + 176)


@pytest.mark.parametrize("overrides,message", [
    ({"network.obs_encoder": "resnet"}, "network.obs_encoder must be one of mlp, minigrid_cnn, nature_cnn, got 'resnet'"),
    ({"env.name": "car_flag", "env.kwargs": {}},
     "network.obs_encoder minigrid_cnn reads observations of size 147; car_flag gives 3"),
    ({"env.observe_state": True, "network.rnn": "none"},
     "with env.observe_state the observation is the privileged state, a flat vector: use network.obs_encoder: mlp"),
])
def test_encoder_config_errors(overrides, message):
    with pytest.raises(cj.ConfigError, match=message):
        cj.load_config(MEMORY, overrides)


class _NatureReference(nn.Module):
    """Table 3's Block-Picking CNN as written plainly: the 84x84x3 tensor built, then
    lax.conv and flax's nn.Conv (the independent form of NatureCNN)."""

    @nn.compact
    def __call__(self, obs):
        n = obs.shape[0]
        depth = obs[:, :84 * 84].reshape(n, 84, 84, 1) / 255.0
        planes = jnp.broadcast_to(obs[:, None, None, -2:].astype(jnp.float32), (n, 84, 84, 2))
        kernel = self.param("first_kernel", nn.initializers.lecun_normal(), (8, 8, 3, 32))
        bias = self.param("first_bias", nn.initializers.zeros, (32,))
        x = jax.lax.conv_general_dilated(jnp.concatenate([depth, planes], axis=-1), kernel, (4, 4), "VALID",
                                         dimension_numbers=("NHWC", "HWIO", "NHWC"))
        x = nn.relu(x + bias)
        x = nn.relu(nn.Conv(64, (4, 4), strides=(2, 2), padding="VALID")(x))
        x = nn.relu(nn.Conv(64, (3, 3), padding="VALID")(x))
        return nn.relu(nn.Dense(128)(x.reshape(n, -1)))


@pytest.mark.slow
def test_nature_cnn_builds_the_84x84x3_tensor_inside_and_gives_128_features():
    """Table 3's Block-Picking CNN with the Nature-DQN strides: 84 -> 20 -> 9 -> 7, 7x7x64 = 3136."""
    from cosil_jax.nets.encoders import NatureCNN

    params = NatureCNN().init(jax.random.key(0), jnp.zeros((1, 84 * 84 + 2)))["params"]
    assert params["first_kernel"].shape == (8, 8, 3, 32)
    assert [params[f"Conv_{i}"]["kernel"].shape for i in range(2)] == [(4, 4, 32, 64), (3, 3, 64, 64)]
    assert params["Dense_0"]["kernel"].shape == (3136, 128)
    # Same names, shapes and initial values as the plain form's.
    chex.assert_trees_all_equal(params, _NatureReference().init(jax.random.key(0), jnp.zeros((1, 84 * 84 + 2)))["params"])
    obs = jax.random.randint(jax.random.key(1), (2, 84 * 84 + 2), 0, 256).astype(jnp.uint8)
    obs = obs.at[:, -2:].set(jnp.array([[0, 1], [1, 0]], jnp.uint8))  # (holding, reward) per image
    params = jax.tree.map(lambda x: x + 0.01 * jax.random.normal(jax.random.key(2), x.shape), params)  # nonzero biases
    out = NatureCNN().apply({"params": params}, obs)
    assert out.shape == (2, 128) and not np.allclose(out[0], out[1])
    # Flag planes folded into the first layer, im2col convolutions: the plain form's numbers.
    np.testing.assert_allclose(out, _NatureReference().apply({"params": params}, obs), rtol=1e-4, atol=1e-5)
    chex.assert_trees_all_close(_parameter_gradient(NatureCNN(), params, obs),
                                _parameter_gradient(_NatureReference(), params, obs), rtol=1e-3, atol=1e-5)


def test_block_picking_buffer_of_1e5_transitions_fits_in_a_gigabyte():
    """2000 episode slots x 51 rows: uint8 observations (7056 height levels + 2 flags)
    720 MB, float32 states 4.9 MB; with actions, expert actions, rewards: under 1 GB."""
    pytest.importorskip("pybullet")
    cfg = cj.load_config("configs/block_picking/cosil.yaml")
    buf = train_state_template(cfg).collector.buffer
    assert buf.obs.dtype == jnp.uint8 and buf.obs.shape == (2000, 51, 84 * 84 + 2)
    total = sum(x.size * x.dtype.itemsize for x in jax.tree.leaves(buf))
    assert 0.72e9 < total < 1e9
