"""The Minigrid CNN's first layer under a seed sweep: a 2x2 VALID convolution of
[3232, 7, 7, 20] one-hot views (one update's batch) to 16 channels, its gradient with
respect to the kernel, for one seed and for 4 vmapped seeds (each with its own kernel).

vmap turns a convolution with per-seed kernels into a grouped convolution, which XLA:CPU
runs slowly; the same layer written as im2col (the four shifted views side by side, one
matmul) vmaps into a batched matmul. Both are computed alternately in one run, with
their largest difference.

    python benchmarks/conv_vmap.py
"""
import time

import jax
import jax.numpy as jnp
from jax import lax


def conv(x, kernel):
    return lax.conv_general_dilated(x, kernel, (1, 1), "VALID", dimension_numbers=("NHWC", "HWIO", "NHWC"))


def im2col(x, kernel):
    """The same 2x2 VALID convolution: patches [N, H-1, W-1, 4C] times the [4C, F] kernel."""
    h, w = x.shape[1] - 1, x.shape[2] - 1
    patches = jnp.concatenate([x[:, i:i + h, j:j + w] for i in (0, 1) for j in (0, 1)], axis=-1)
    return patches @ kernel.reshape(-1, kernel.shape[-1])


def _ms(fn, *args, repeats=5):
    jax.block_until_ready(fn(*args))
    start = time.perf_counter()
    for _ in range(repeats):
        jax.block_until_ready(fn(*args))
    return (time.perf_counter() - start) / repeats * 1e3


def main():
    x = jax.random.normal(jax.random.PRNGKey(0), (4, 3232, 7, 7, 20))
    kernel = jax.random.normal(jax.random.PRNGKey(1), (4, 2, 2, 20, 16))
    print(f"largest difference, conv against im2col: {float(jnp.max(jnp.abs(conv(x[0], kernel[0]) - im2col(x[0], kernel[0])))):.2e}")
    grads = {}
    for name, layer in (("lax.conv", conv), ("im2col", im2col)):
        grad = jax.grad(lambda k, v, layer=layer: jnp.sum(jnp.tanh(layer(v, k))))
        grads[name] = (jax.jit(grad), jax.jit(jax.vmap(grad)))
    times = {name: ([], []) for name in grads}
    for _ in range(3):  # alternated rounds
        for name, (one, four) in grads.items():
            times[name][0].append(_ms(one, kernel[0], x[0]))
            times[name][1].append(_ms(four, kernel, x))
    for name, (one, four) in times.items():
        one, four = sorted(one)[1], sorted(four)[1]
        print(f"{name}: kernel gradient, 1 seed {one:.1f} ms, 4 vmapped seeds {four:.1f} ms ({four / one:.2f}x one seed)")


if __name__ == "__main__":
    main()
