"""The Minigrid CNN's first layer under a seed sweep: a 2x2 VALID convolution of
[3232, 7, 7, 20] one-hot views (one update's batch) to 16 channels, its gradient with
respect to the kernel, for one seed and for 4 vmapped seeds (each with its own kernel).

vmap turns a convolution with per-seed kernels into a grouped convolution, which XLA:CPU
runs slowly; the same layer written as im2col (the four shifted views side by side, one
matmul) vmaps into a batched matmul. All four are timed with calls alternated in one
run (throughput.timed_interleaved, medians), and their largest difference printed.

    python benchmarks/conv_vmap.py
"""
import os
import sys

import jax
import jax.numpy as jnp
from jax import lax

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from throughput import timed_interleaved  # noqa: E402


def conv(x, kernel):
    return lax.conv_general_dilated(x, kernel, (1, 1), "VALID", dimension_numbers=("NHWC", "HWIO", "NHWC"))


def im2col(x, kernel):
    """The same 2x2 VALID convolution: patches [N, H-1, W-1, 4C] times the [4C, F] kernel."""
    h, w = x.shape[1] - 1, x.shape[2] - 1
    patches = jnp.concatenate([x[:, i:i + h, j:j + w] for i in (0, 1) for j in (0, 1)], axis=-1)
    return patches @ kernel.reshape(-1, kernel.shape[-1])


def main():
    x = jax.random.normal(jax.random.PRNGKey(0), (4, 3232, 7, 7, 20))
    kernel = jax.random.normal(jax.random.PRNGKey(1), (4, 2, 2, 20, 16))
    print(f"largest difference, conv against im2col: {float(jnp.max(jnp.abs(conv(x[0], kernel[0]) - im2col(x[0], kernel[0])))):.2e}")
    fns = {}
    for name, layer in (("lax.conv", conv), ("im2col", im2col)):
        grad = jax.grad(lambda k, v, layer=layer: jnp.sum(jnp.tanh(layer(v, k))))
        one, four = jax.jit(grad), jax.jit(jax.vmap(grad))
        fns[(name, 1)] = lambda one=one: one(kernel[0], x[0])
        fns[(name, 4)] = lambda four=four: four(kernel, x)
    medians = {key: median for key, (_, median) in timed_interleaved(fns, repeats=15).items()}
    for name in ("lax.conv", "im2col"):
        one, four = medians[(name, 1)] * 1e3, medians[(name, 4)] * 1e3
        print(f"{name}: kernel gradient, 1 seed {one:.1f} ms, 4 vmapped seeds {four:.1f} ms ({four / one:.2f}x one seed)")


if __name__ == "__main__":
    main()
