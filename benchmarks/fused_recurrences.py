"""Would running the update's three GRU recurrences as one scan be faster?

    python benchmarks/fused_recurrences.py [--repeats 15]

An update runs three independent recurrences over the same batch: the actor's and the
critic's (both differentiated) and the target critic's (not). On this CPU the update is a
long chain of small ops (docs/performance.md, "Where a sweep's update spends its time"), so
one scan doing all three per step might beat three scans one after another. Timed here,
forward and backward of T=161, B=32, GRU(128) through cosil_jax.nets.gru.gru_scan, alternated,
median and min of the repeats:
- separate: three gru_scan calls, the third under stop_gradient (what the losses do);
- vmapped: one gru_scan vmapped over the three stacked parameter sets (a batched matmul
  per step);
- block-diagonal: one GRU of 3 x 128 units whose hidden kernel is block-diagonal (one
  plain matmul per step, 3x the arithmetic).
"""
import argparse
import statistics
import time

import jax
import jax.numpy as jnp

from cosil_jax.nets.gru import gru_scan

T, B, H, K = 161, 32, 128, 3


def separate(w, b, x, h0):
    total = 0.0
    for i in range(K):
        wi, xi = (w[i], x[i]) if i < K - 1 else (jax.lax.stop_gradient(w[i]), jax.lax.stop_gradient(x[i]))
        total = total + jnp.sum(jnp.tanh(gru_scan(wi, b[i], xi, h0)))
    return total


def vmapped(w, b, x, h0):
    hs = jax.vmap(lambda wi, bi, xi: gru_scan(wi, bi, xi, h0))(jnp.stack(w), jnp.stack(b), jnp.stack(x))
    return jnp.sum(jnp.tanh(hs))


def block_diagonal(w, b, x, h0):
    # Gates laid out [r_1..r_K | z_1..z_K | n_1..n_K], each recurrence's block on the diagonal.
    kernel = jnp.zeros((K * H, 3 * K * H))
    for i in range(K):
        for g in range(3):
            kernel = kernel.at[i * H:(i + 1) * H, (g * K + i) * H:(g * K + i + 1) * H].set(w[i][:, g * H:(g + 1) * H])
    bias = jnp.concatenate([b[i][g * H:(g + 1) * H] for g in range(3) for i in range(K)])
    xs = jnp.concatenate([x[i][..., g * H:(g + 1) * H] for g in range(3) for i in range(K)], -1)
    return jnp.sum(jnp.tanh(gru_scan(kernel, bias, xs, jnp.tile(h0, (1, K)))))


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=15)
    args = parser.parse_args()
    keys = jax.random.split(jax.random.PRNGKey(0), 2 * K)
    w = [0.05 * jax.random.normal(keys[i], (H, 3 * H)) for i in range(K)]
    b = [jnp.zeros(3 * H) for _ in range(K)]
    x = [jax.random.normal(keys[K + i], (T, B, 3 * H)) for i in range(K)]
    h0 = jnp.zeros((B, H))
    forms = {"separate": separate, "vmapped": vmapped, "block-diagonal": block_diagonal}
    grads = {name: jax.jit(jax.grad(f, argnums=(0, 2))) for name, f in forms.items()}
    reference = grads["separate"](w, b, x, h0)
    for name, g in grads.items():
        dw, _ = g(w, b, x, h0)
        # The fused forms differentiate the target's recurrence too; compare the other two.
        err = max(float(jnp.max(jnp.abs(dw[i] - reference[0][i]))) for i in range(K - 1))
        print(f"{name}: max |d kernel - separate's| over the differentiated recurrences {err:.1e}")
    times = {name: [] for name in grads}
    for _ in range(args.repeats):
        for name, g in grads.items():
            start = time.perf_counter()
            jax.block_until_ready(g(w, b, x, h0))
            times[name].append(time.perf_counter() - start)
    base = statistics.median(times["separate"])
    for name, ts in times.items():
        median = statistics.median(ts)
        print(f"{name}: median {1000 * median:.1f} ms, min {1000 * min(ts):.1f} ms, {median / base:.2f}x separate's time")


if __name__ == "__main__":
    main()
