"""Where one COSIL update's time goes: an XLA profile of the update of S vmapped seeds.

    python benchmarks/profile_update.py [--seeds 1 4] [--calls 5] [--rnn gru] [--top 12]

Traces `calls` jitted updates (throughput.py's: B=32 episodes of 161 rows, Car-Flag's
networks, float32), takes each XLA op's *self* time on the CPU threads (its duration less
that of the ops nested in it, as a scan's while loop holds its body's ops), and sums it
by kind of op, classified from the compiled HLO:

    matmul        YNNPACK fusions (XLA's CPU dots, with whatever it fused around them)
    elementwise   loop fusions (activations, gates, Adam, masks)
    reduction     input fusions (sums over a batch or time axis)
    copy          copies, transposes, slices, concatenates, pads, broadcasts
    loop control  the while loops' own time (the scan's per-step bookkeeping)
    dispatch      the thunk runtime between ops, not inside any op

Printed per seed-update in CPU milliseconds summed over the worker threads, with the
wall time of the same calls, and the ops that cost most with their shapes and the
model code they came from (the HLO metadata). Run it on a quiet machine.
"""
import argparse
import collections
import glob
import re
import sys
import tempfile
import time
from pathlib import Path

import jax

sys.path.insert(0, str(Path(__file__).resolve().parent))
from throughput import update_and_args  # noqa: E402

INSTRUCTION = re.compile(r"^\s*(?:ROOT )?%(\S+) = (.*)$")
OPCODE = re.compile(r"\s([a-z][a-z0-9-]*)\(")
COPY_OPS = {"copy", "transpose", "slice", "dynamic-slice", "dynamic-update-slice", "concatenate", "pad",
            "broadcast", "reshape", "bitcast", "gather", "scatter", "iota", "tuple", "get-tuple-element"}


def classify(hlo_text: str) -> dict:
    """{instruction name: (kind, shape, source)} for every instruction of the compiled HLO."""
    kinds = {}
    for line in hlo_text.splitlines():
        match = INSTRUCTION.match(line)
        if not match:
            continue
        name, rest = match.groups()
        shape = rest.split(" ")[0] if not rest.startswith("(") else "(tuple)"
        op = OPCODE.search(rest)
        opcode = op.group(1) if op else "?"
        if "__ynn_fusion" in rest or opcode in ("dot", "convolution") or "onednn" in rest:
            kind = "matmul"
        elif opcode == "while":
            kind = "loop control"
        elif "kind=kLoop" in rest:
            kind = "copy" if re.match(r"(wrapped_)?(copy|transpose|slice|concatenate|pad|broadcast|bitcast)", name) else "elementwise"
        elif "kind=kInput" in rest or opcode in ("reduce", "reduce-window"):
            kind = "reduction"
        elif opcode in COPY_OPS:
            kind = "copy"
        else:
            kind = opcode
        source = re.search(r'op_name="([^"]*)"', rest)
        kinds[name] = (kind, shape, source.group(1) if source else "")
    return kinds


def self_times(events) -> dict:
    """{event name: summed self time in ns} of one thread's events (nested ones subtracted)."""
    totals = collections.Counter()
    stack = []  # (end, name) of the open events
    for start, duration, name in sorted(events, key=lambda e: (e[0], -e[1])):
        while stack and stack[-1][0] <= start:
            stack.pop()
        if stack:  # nested: its time belongs to it, not to its parent
            totals[stack[-1][1]] -= duration
        totals[name] += duration
        stack.append((start + duration, name))
    return totals


def profile(seeds: int, calls: int, rnn: str):
    update, args = update_and_args(160, 1, seeds=seeds, rnn=rnn)
    compiled = update.lower(*args).compile()
    kinds = classify(compiled.as_text())
    for _ in range(3):
        jax.block_until_ready(compiled(*args))
    with tempfile.TemporaryDirectory() as logdir:
        start = time.perf_counter()
        with jax.profiler.trace(logdir):
            for _ in range(calls):
                jax.block_until_ready(compiled(*args))
        wall = (time.perf_counter() - start) / calls
        (path,) = glob.glob(f"{logdir}/**/*.xplane.pb", recursive=True)
        data = jax.profiler.ProfileData.from_file(path)
    totals = collections.Counter()
    for plane in data.planes:
        for line in plane.lines:
            if line.name.startswith("tf_XLA"):  # XLA's worker and client threads, not Python's
                # (the client thread's "wait for completion" spans the whole call: idle)
                totals.update(self_times([(e.start_ns, e.duration_ns, e.name) for e in line.events
                                          if "wait for completion" not in e.name]))
    return wall, kinds, totals


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 4])
    parser.add_argument("--calls", type=int, default=5)
    parser.add_argument("--rnn", default="gru", choices=["gru", "lstm"])
    parser.add_argument("--top", type=int, default=12)
    args = parser.parse_args()
    for seeds in args.seeds:
        wall, kinds, totals = profile(seeds, args.calls, args.rnn)
        per = 1e6 * args.calls * seeds  # ns -> ms per seed-update
        by_kind = collections.Counter()
        for name, ns in totals.items():
            by_kind[kinds[name][0] if name in kinds else "dispatch"] += ns
        cpu = sum(by_kind.values())
        print(f"\nS={seeds} seeds, {args.rnn.upper()}(128): wall {wall * 1e3 / seeds:.1f} ms per seed-update, "
              f"CPU {cpu / per:.1f} ms over the XLA threads")
        for kind, ns in by_kind.most_common():
            print(f"  {kind:14s} {ns / per:7.1f} ms  {ns / cpu:6.1%}")
        print(f"  the {args.top} costliest ops (CPU ms per seed-update, shape, source):")
        for name, ns in [(n, t) for n, t in totals.most_common() if n in kinds][:args.top]:
            kind, shape, source = kinds[name]
            print(f"    {ns / per:6.1f} {kind:12s} {name:32s} {shape:28s} {source[-90:]}")


if __name__ == "__main__":
    main()
