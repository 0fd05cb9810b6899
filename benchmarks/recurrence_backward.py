"""The recurrences' hand-written backward passes (cosil_jax/nets/gru.py, cosil_jax/nets/lstm.py)
against autodiff of the plain lax.scan (exact sigmoid and tanh), at the update's shapes
(B=32 episodes of 161 rows, 128 units).

    python benchmarks/recurrence_backward.py [--repeats 20]          # the recurrence alone
    python benchmarks/recurrence_backward.py --update [--seeds 1]    # in a whole COSIL update

The first times the forward, and the forward plus the gradient of a sum of squares.
`--update` times one whole COSIL update on Car-Flag's shapes (throughput.make_update)
with each RNN both ways: the plain scan is swapped in for the network's recurrence
before the second update is traced. Calls alternate (timed_interleaved), so a slow spell
of this shared host hits every variant alike; min and median ms, and the ratio
plain / ours of the medians (above 1: ours is faster).
"""
import argparse
import os
import sys

import jax
import jax.numpy as jnp
from jax import lax

sys.path.insert(0, os.path.dirname(__file__))
from throughput import make_update, timed_interleaved  # noqa: E402

from cosil_jax.nets import networks  # noqa: E402
from cosil_jax.nets.gru import gru_scan, keep_mask  # noqa: E402
from cosil_jax.nets.lstm import lstm_scan  # noqa: E402

T, B, H = 161, 32, 128


def plain_gru(w_h, b_h, x_proj, h0, dtype=jnp.float32, resets=None):
    """gru_scan's equations and signature, differentiated by JAX (float32 matmuls only)."""
    def step(h, inputs):
        keep_t, x = inputs
        h = keep_t * h
        h_r, h_z, h_n = jnp.split(h @ w_h + b_h, 3, -1)
        x_r, x_z, x_n = jnp.split(x, 3, -1)
        r, z = jax.nn.sigmoid(x_r + h_r), jax.nn.sigmoid(x_z + h_z)
        h = (1 - z) * jnp.tanh(x_n + r * h_n) + z * h
        return h, h

    return lax.scan(step, h0, (keep_mask(x_proj, resets), x_proj))[1]


def plain_lstm(w_h, x_proj, h0, c0, dtype=jnp.float32, resets=None):
    """lstm_scan's equations and signature, differentiated by JAX (float32 matmuls only)."""
    def step(hc, inputs):
        keep_t, x = inputs
        h, c = keep_t * hc[0], keep_t * hc[1]
        i, f, g, o = jnp.split(x + h @ w_h, 4, -1)
        c = jax.nn.sigmoid(f) * c + jax.nn.sigmoid(i) * jnp.tanh(g)
        h = jax.nn.sigmoid(o) * jnp.tanh(c)
        return (h, c), (h, c)

    return lax.scan(step, (h0, c0), (keep_mask(x_proj, resets), x_proj))[1]


def recurrence_alone(repeats: int) -> None:
    ks = jax.random.split(jax.random.PRNGKey(0), 3)
    h0 = jnp.zeros((B, H))
    w_gru, b_gru = jax.random.normal(ks[0], (H, 3 * H)) * 0.1, jnp.zeros(3 * H)
    w_lstm = jax.random.normal(ks[2], (H, 4 * H)) * 0.1
    cases = {  # name: ({variant: hidden states of (w, x_proj)}, w, x_proj)
        "gru": ({"ours": lambda w, xp: gru_scan(w, b_gru, xp, h0), "plain": lambda w, xp: plain_gru(w, b_gru, xp, h0)},
                w_gru, jax.random.normal(ks[1], (T, B, 3 * H))),
        "lstm": ({"ours": lambda w, xp: lstm_scan(w, xp, h0, h0)[0], "plain": lambda w, xp: plain_lstm(w, xp, h0, h0)[0]},
                 w_lstm, jax.random.normal(ks[1], (T, B, 4 * H))),
    }
    fns = {}
    for name, (variants, w, xp) in cases.items():
        for variant, fn in variants.items():
            forward = jax.jit(fn)
            grad = jax.jit(jax.grad(lambda w, xp, fn=fn: jnp.sum(fn(w, xp) ** 2), argnums=(0, 1)))
            fns[(name, "forward", variant)] = lambda f=forward, w=w, xp=xp: f(w, xp)
            fns[(name, "gradient", variant)] = lambda g=grad, w=w, xp=xp: g(w, xp)
    times = timed_interleaved(fns, repeats)
    print(f"The recurrence alone, T={T}, B={B}, H={H}; min / median ms of {repeats} alternated calls:")
    for name in cases:
        for part in ("forward", "gradient"):
            _report(f"{name} {part}", times[(name, part, "ours")], times[(name, part, "plain")])


def whole_update(repeats: int, seeds: int) -> None:
    fns = {}
    for rnn, attribute, plain in (("gru", "gru_scan", plain_gru), ("lstm", "lstm_scan", plain_lstm)):
        ours = make_update(160, 1, seeds=seeds, rnn=rnn)
        jax.block_until_ready(ours())  # traced (and compiled) with the hand-written pass
        original = getattr(networks, attribute)
        setattr(networks, attribute, plain)
        try:
            fns[(rnn, "plain")] = make_update(160, 1, seeds=seeds, rnn=rnn)
            jax.block_until_ready(fns[(rnn, "plain")]())
        finally:
            setattr(networks, attribute, original)
        fns[(rnn, "ours")] = ours
    times = timed_interleaved(fns, repeats)
    print(f"One COSIL update, B=32, T=161, float32, {seeds or 1} seed(s); min / median ms of {repeats} alternated calls:")
    for rnn in ("gru", "lstm"):
        _report(f"{rnn} update", times[(rnn, "ours")], times[(rnn, "plain")])


def _report(what, ours, plain):
    print(f"  {what:14s} ours {ours[0] * 1e3:7.1f} / {ours[1] * 1e3:7.1f}   plain autodiff "
          f"{plain[0] * 1e3:7.1f} / {plain[1] * 1e3:7.1f}   plain / ours {plain[1] / ours[1]:.2f}x")


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--update", action="store_true", help="time whole COSIL updates instead")
    parser.add_argument("--seeds", type=int, default=0, help="with --update: vmap the update over this many seeds")
    args = parser.parse_args()
    print(f"jax {jax.__version__}, {len(os.sched_getaffinity(0))} usable CPUs")
    if args.update:
        whole_update(args.repeats, args.seeds)
    else:
        recurrence_alone(args.repeats)


if __name__ == "__main__":
    main()
