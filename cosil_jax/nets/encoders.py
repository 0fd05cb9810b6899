"""Observation encoders for image observations (appendix table 3; how its CNNs are read:
docs/method.md#domains). The flat domains use FC(dim(O), 32) + ReLU (networks.RecurrentEncoder).

The Block-Picking CNN: the Nature-DQN shape on the 84x84 uint8 height map (scaled to
[0, 1]), 20x20x32, 9x9x64, 7x7x64, then 128 features; the holding flag and the last
reward are constant planes made inside the network, whose convolution is computed without
building them. The Minigrid CNN: each cell's object, colour and state one-hot (20 planes),
3 -> 16 (2x2), max-pool, 16 -> 32, 32 -> 64: 64 features on the 7x7 view.

Both compute their convolutions as im2col with nn.Conv's parameter names, equal to
lax.conv (tested); why: docs/design.md#why-the-code-is-as-it-is.
"""
import flax.linen as nn
import jax
import jax.numpy as jnp

MINIGRID_VIEW = (7, 7, 3)
MINIGRID_VOCAB = (11, 6, 3)  # minigrid's object types, colours, door states


def im2col_conv(x, kernel, stride: int = 1):
    """A VALID convolution of [N, H, W, C] by a [k, k, C, F] kernel as im2col: the k*k
    strided views of x side by side, [N, Ho, Wo, k*k*C], times the kernel as one matrix.
    Under vmap over seeds, each with its own kernel, lax.conv becomes a grouped
    convolution, which XLA:CPU runs several times slower than the seeds one by one; this
    becomes a batched matmul (benchmarks/conv_vmap.py). It is faster for one seed too."""
    k = kernel.shape[0]
    ho, wo = (x.shape[-3] - k) // stride + 1, (x.shape[-2] - k) // stride + 1
    # The order (i, j) then channel matches the kernel's [k, k, C] leading axes.
    views = [x[..., i:i + stride * (ho - 1) + 1:stride, j:j + stride * (wo - 1) + 1:stride, :]
             for i in range(k) for j in range(k)]
    return jnp.concatenate(views, axis=-1) @ kernel.reshape(-1, kernel.shape[-1])


class Im2colConv(nn.Module):
    """nn.Conv(features, (k, k), strides=stride, padding="VALID") with the same parameters
    (names, shapes, initialisers), computed by im2col_conv."""

    features: int
    kernel_size: int
    stride: int = 1

    @nn.compact
    def __call__(self, x):
        kernel = self.param("kernel", nn.initializers.lecun_normal(),
                            (self.kernel_size, self.kernel_size, x.shape[-1], self.features))
        bias = self.param("bias", nn.initializers.zeros, (self.features,))
        return im2col_conv(x, kernel, self.stride) + bias


class MinigridCNN(nn.Module):
    """[N, 147] flattened minigrid views (indices, [x, y, channel]; any dtype) -> [N, 64]."""

    @nn.compact
    def __call__(self, obs):
        view = obs.reshape((-1,) + MINIGRID_VIEW).astype(jnp.int32)
        x = jnp.concatenate([jax.nn.one_hot(view[..., c], n) for c, n in enumerate(MINIGRID_VOCAB)], axis=-1)
        # Named as nn.Conv's would be, so that checkpoints of either form load in both.
        x = nn.relu(Im2colConv(16, 2, name="Conv_0")(x))
        x = nn.max_pool(x, (2, 2), strides=(2, 2))
        x = nn.relu(Im2colConv(32, 2, name="Conv_1")(x))
        x = nn.relu(Im2colConv(64, 2, name="Conv_2")(x))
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
        x = im2col_conv(depth, kernel[:, :, :1], 4)
        x = nn.relu(x + (flags @ jnp.sum(kernel[:, :, 1:], axis=(0, 1)))[:, None, None] + bias)
        # Named as nn.Conv's would be, so that checkpoints of either form load in both.
        x = nn.relu(Im2colConv(64, 4, 2, name="Conv_0")(x))
        x = nn.relu(Im2colConv(64, 3, 1, name="Conv_1")(x))
        return nn.relu(nn.Dense(128)(x.reshape(n, -1)))


OBS_ENCODERS = {"mlp": None, "minigrid_cnn": MinigridCNN, "nature_cnn": NatureCNN}
# The flat observation size each image encoder reads.
ENCODER_INPUT_SIZE = {"minigrid_cnn": MINIGRID_VIEW[0] * MINIGRID_VIEW[1] * MINIGRID_VIEW[2],
                      "nature_cnn": DEPTH_IMAGE * DEPTH_IMAGE + 2}
