"""Observation encoders for image-like observations (appendix table 3); the flat
domains use FC(dim(O), 32) + ReLU (networks.RecurrentEncoder).

The Block-Picking CNN. Table 3: CNNR(3, 32, 8, 4) + CNNR(32, 64, 4, 2) + CNNR(64, 64,
3, 2) + FCR(3136, 128). On 84x84 input 3136 = 7x7x64 is the Nature-DQN shape, whose
third layer has stride 1 (stride 2 would give 4x4x64 = 1024), so the third layer runs
at stride 1: 20x20x32, 9x9x64, 7x7x64, then 128 features. Its input is the uint8 height
map (scaled to [0, 1]) and the holding flag and last reward, each an 84x84 plane made
inside the network (so that the buffer holds them once per step), whose convolution is
computed without building the planes.

The Minigrid CNN. Table 3 prints it as CNNR(3, 16, 2, 2) + CNNR(32, 64, 4, 2) +
MaxPool(2, 2) + CNNR(16, 32, 2, 2) + CNNR(32, 64, 2, 2), whose channels do not chain
(16 out, then 32 in). We read it as the chain 3 -> 16, max-pool, 16 -> 32, 32 -> 64:
the stray CNNR(32, 64, 4, 2) is dropped (it cannot follow 16 channels, and the last
layer already gives 32 -> 64), and each "2, 2" is a 2x2 kernel with stride 1, since with
stride 2 a 7x7 view is 3x3 after the first layer and 1x1 after the pool, leaving nothing
for two more 2x2 convolutions. On the 7x7 view: 6x6x16, pooled 3x3x16, 2x2x32, 1x1x64,
so the encoder gives 64 features. The view's cells are categories (object, colour and
state indices), not intensities, so each channel is one-hot encoded first (11 + 6 + 3 =
20 input planes instead of table 3's 3 raw index planes).

Layer: pieces.
"""
import flax.linen as nn
import jax
import jax.numpy as jnp
from jax import lax

MINIGRID_VIEW = (7, 7, 3)
MINIGRID_VOCAB = (11, 6, 3)  # minigrid's object types, colours, door states


class Conv2x2(nn.Module):
    """nn.Conv(features, (2, 2), padding="VALID"), the same parameters (names, shapes,
    initialisers), computed as im2col: the four shifted views side by side, times the
    kernel as one [4C, F] matrix. Under vmap over seeds, each with its own kernel,
    lax.conv becomes a grouped convolution, which XLA:CPU runs 6.4x slower than one seed;
    this is a batched matmul (benchmarks/conv_vmap.py)."""

    features: int

    @nn.compact
    def __call__(self, x):
        kernel = self.param("kernel", nn.initializers.lecun_normal(), (2, 2, x.shape[-1], self.features))
        bias = self.param("bias", nn.initializers.zeros, (self.features,))
        h, w = x.shape[-3] - 1, x.shape[-2] - 1
        # The order (i, j) then channel matches the kernel's [2, 2, C] leading axes.
        patches = jnp.concatenate([x[..., i:i + h, j:j + w, :] for i in (0, 1) for j in (0, 1)], axis=-1)
        return patches @ kernel.reshape(-1, self.features) + bias


class MinigridCNN(nn.Module):
    """[N, 147] flattened minigrid views (indices, [x, y, channel]; any dtype) -> [N, 64]."""

    @nn.compact
    def __call__(self, obs):
        view = obs.reshape((-1,) + MINIGRID_VIEW).astype(jnp.int32)
        x = jnp.concatenate([jax.nn.one_hot(view[..., c], n) for c, n in enumerate(MINIGRID_VOCAB)], axis=-1)
        # Named as nn.Conv's would be, so that checkpoints of either form load in both.
        x = nn.relu(Conv2x2(16, name="Conv_0")(x))
        x = nn.max_pool(x, (2, 2), strides=(2, 2))
        x = nn.relu(Conv2x2(32, name="Conv_1")(x))
        x = nn.relu(Conv2x2(64, name="Conv_2")(x))
        return x.reshape(x.shape[0], -1)


DEPTH_IMAGE = 84


class NatureCNN(nn.Module):
    """[N, 84*84 + 2] (height map levels 0-255, holding, last reward) -> [N, 128]."""

    @nn.compact
    def __call__(self, obs):
        n, pixels = obs.shape[0], DEPTH_IMAGE * DEPTH_IMAGE
        depth = obs[:, :pixels].reshape(n, DEPTH_IMAGE, DEPTH_IMAGE, 1) / 255.0
        flags = obs[:, pixels:pixels + 2].astype(jnp.float32)
        # The first layer on [depth, holding plane, reward plane]. A flag's plane is
        # constant and every VALID window covers it whole, so its share of each output is
        # the flag times the sum of its kernel slice: the 84x84x3 tensor's convolution,
        # computed without building the two planes (1.65x faster forward and backward
        # on 1632 images, 2026-12-16; tests/test_encoders.py checks the equality).
        kernel = self.param("first_kernel", nn.initializers.lecun_normal(), (8, 8, 3, 32))
        bias = self.param("first_bias", nn.initializers.zeros, (32,))
        x = lax.conv_general_dilated(depth, kernel[:, :, :1], (4, 4), "VALID", dimension_numbers=("NHWC", "HWIO", "NHWC"))
        x = nn.relu(x + (flags @ jnp.sum(kernel[:, :, 1:], axis=(0, 1)))[:, None, None] + bias)
        x = nn.relu(nn.Conv(64, (4, 4), strides=(2, 2), padding="VALID")(x))
        x = nn.relu(nn.Conv(64, (3, 3), strides=(1, 1), padding="VALID")(x))
        return nn.relu(nn.Dense(128)(x.reshape(n, -1)))


OBS_ENCODERS = {"mlp": None, "minigrid_cnn": MinigridCNN, "nature_cnn": NatureCNN}
# The flat observation size each image encoder reads.
ENCODER_INPUT_SIZE = {"minigrid_cnn": MINIGRID_VIEW[0] * MINIGRID_VIEW[1] * MINIGRID_VIEW[2],
                      "nature_cnn": DEPTH_IMAGE * DEPTH_IMAGE + 2}
