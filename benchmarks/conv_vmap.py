"""Convolutions under a seed sweep, lax.conv against im2col (cosil_jax/nets/encoders.py), for
one seed and for 4 vmapped seeds (each with its own kernel):
- the Minigrid CNN's first layer: a 2x2 VALID convolution of [3232, 7, 7, 20] one-hot
  views (one update's batch) to 16 channels, its gradient with respect to the kernel;
- the whole Block-Picking Nature CNN (`--nature N`): its parameters' gradient over N
  height maps (an update's encoder sees 1632).

vmap turns a convolution with per-seed kernels into a grouped convolution, which XLA:CPU
runs slowly; the same layer written as im2col (the four shifted views side by side, one
matmul) vmaps into a batched matmul. All four are timed with calls alternated in one
run (throughput.timed_interleaved, medians), and their largest difference printed.

    python benchmarks/conv_vmap.py [--nature 408]
"""
import argparse
import os
import sys

import flax.linen as nn
import jax
import jax.numpy as jnp
from jax import lax

from cosil_jax.nets.encoders import DEPTH_IMAGE, NatureCNN, im2col_conv

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from throughput import timed_interleaved  # noqa: E402


def conv(x, kernel, stride=1):
    return lax.conv_general_dilated(x, kernel, (stride, stride), "VALID", dimension_numbers=("NHWC", "HWIO", "NHWC"))


def nature_with_lax_conv(params, obs):
    """NatureCNN's function (the flag planes folded into the first layer) with lax.conv."""
    n, pixels = obs.shape[0], DEPTH_IMAGE * DEPTH_IMAGE
    depth = obs[:, :pixels].reshape(n, DEPTH_IMAGE, DEPTH_IMAGE, 1) / 255.0
    flags = obs[:, pixels:pixels + 2].astype(jnp.float32)
    kernel = params["first_kernel"]
    x = conv(depth, kernel[:, :, :1], 4) + (flags @ jnp.sum(kernel[:, :, 1:], axis=(0, 1)))[:, None, None]
    x = nn.relu(x + params["first_bias"])
    x = nn.relu(conv(x, params["Conv_0"]["kernel"], 2) + params["Conv_0"]["bias"])
    x = nn.relu(conv(x, params["Conv_1"]["kernel"]) + params["Conv_1"]["bias"])
    return nn.relu(x.reshape(n, -1) @ params["Dense_0"]["kernel"] + params["Dense_0"]["bias"])


def time_one_and_four(forms: dict, one_args, four_args, what: str, repeats: int):
    """Each form's gradient with respect to its first argument, for one seed and for 4
    vmapped seeds, calls alternated; prints the medians and the 4-seed cost."""
    fns = {}
    for name, form in forms.items():
        grad = jax.grad(lambda a, b, form=form: jnp.sum(jnp.tanh(form(a, b))))
        one, four = jax.jit(grad), jax.jit(jax.vmap(grad))
        fns[(name, 1)] = lambda one=one: one(*one_args)
        fns[(name, 4)] = lambda four=four: four(*four_args)
    medians = {key: median for key, (_, median) in timed_interleaved(fns, repeats=repeats).items()}
    for name in forms:
        one, four = medians[(name, 1)] * 1e3, medians[(name, 4)] * 1e3
        print(f"{name}: {what}, 1 seed {one:.1f} ms, 4 vmapped seeds {four:.1f} ms ({four / one:.2f}x one seed)")


def nature(images: int):
    key = jax.random.PRNGKey(0)
    obs = jnp.concatenate([jax.random.randint(key, (4, images, DEPTH_IMAGE ** 2), 0, 256),
                           jax.random.randint(key, (4, images, 2), 0, 2)], axis=-1).astype(jnp.uint8)
    params = NatureCNN().init(key, obs[0, :1])["params"]
    params = jax.tree.map(lambda x: x + 0.01 * jax.random.normal(jax.random.PRNGKey(1), x.shape), params)
    ours = lambda p, o: NatureCNN().apply({"params": p}, o)
    out, want = ours(params, obs[0]), nature_with_lax_conv(params, obs[0])
    print(f"Nature CNN, largest relative difference, im2col against lax.conv: "
          f"{float(jnp.max(jnp.abs(out - want)) / jnp.max(jnp.abs(want))):.2e}")
    params4 = jax.tree.map(lambda x: jnp.stack([x] * 4), params)
    time_one_and_four({"lax.conv": nature_with_lax_conv, "im2col (NatureCNN)": ours}, (params, obs[0]),
                      (params4, obs), f"Nature CNN gradient over {images} images", repeats=3)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--nature", type=int, default=0, metavar="N",
                        help="time the Block-Picking CNN over N images instead of the Minigrid layer")
    args = parser.parse_args()
    if args.nature:
        return nature(args.nature)
    x = jax.random.normal(jax.random.PRNGKey(0), (4, 3232, 7, 7, 20))
    kernel = jax.random.normal(jax.random.PRNGKey(1), (4, 2, 2, 20, 16))
    print(f"largest difference, conv against im2col: {float(jnp.max(jnp.abs(conv(x[0], kernel[0]) - im2col_conv(x[0], kernel[0])))):.2e}")
    time_one_and_four({"lax.conv": lambda k, v: conv(v, k), "im2col": lambda k, v: im2col_conv(v, k)},
                      (kernel[0], x[0]), (kernel, x), "kernel gradient", repeats=15)


if __name__ == "__main__":
    main()
