"""The floor of a 4-seed sweep's cost against one seed's on a 2-core CPU: the update alone.

    python benchmarks/sweep_floor.py [--rounds 2] [--repeats 10] [--rnn gru]

End to end, `cosil train --seeds 4` costs about 4x `--seeds 1` on this machine kind
(benchmarks/sweep_layouts.py). The update is most of a run's time, so its ratio in each
layout bounds what any change outside the update can win. One COSIL update of Car-Flag's
shapes (throughput.py's make_update: B = 32, T = 161, GRU(128)), timed in fresh pinned
processes, rounds alternated so that a slow spell hits all alike:
- 1 seed on both cores (what `--seeds 1` runs), and on one core (the threads' gain);
- 4 seeds vmapped in one process on both cores (`--layout one`);
- 2 seeds vmapped on one core, alone, and as two such processes at once, one per core
  (`--layout processes`, the CPU default; alone against at once is what the two
  processes cost each other through the shared caches and memory).
It prints milliseconds per update call (the median of --repeats calls) and, for each
4-seed layout, its time over 1 seed's on both cores. Timings mean something only on a
quiet machine.
"""
import argparse
import os
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))


def parse():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=10)
    parser.add_argument("--rnn", default="gru", choices=["gru", "lstm"])
    parser.add_argument("--child-cores", help=argparse.SUPPRESS)  # a child's cores, e.g. "0" or "0,1"
    parser.add_argument("--seeds", type=int, default=1, help=argparse.SUPPRESS)  # a child's vmapped seeds
    return parser.parse_args()


def child(args) -> int:
    """One timing: pin to the given cores before JAX sizes its thread pool, then print the
    median ms of the update of --seeds vmapped seeds (0: unvmapped, one seed)."""
    cores = sorted(os.sched_getaffinity(0))
    os.sched_setaffinity(0, {cores[int(c)] for c in args.child_cores.split(",")})
    from peer_update import jax_update, alternate

    fn = jax_update(args.rnn, 0 if args.seeds == 1 else args.seeds)
    print(alternate({"ours": fn}, args.repeats)["ours"][1])
    return 0


LAYOUTS = {  # name: [(cores, seeds) of each process started at once]
    "1 seed, both cores": [("0,1", 1)],
    "1 seed, one core": [("0", 1)],
    "4 seeds vmapped, one process, both cores": [("0,1", 4)],
    "2 seeds vmapped, one core, alone": [("0", 2)],
    "4 seeds, two 1-core processes of 2 at once": [("0", 2), ("1", 2)],
}


def main() -> int:
    args = parse()
    if args.child_cores:
        return child(args)
    from peer_update import median_ms

    def start(cores, seeds):
        cmd = [sys.executable, __file__, "--repeats", str(args.repeats), "--rnn", args.rnn,
               "--child-cores", cores, "--seeds", str(seeds)]
        return subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True)

    print(f"{time.strftime('%Y-%m-%d %H:%M:%S UTC', time.gmtime())}, {os.uname().nodename}, COSIL update, "
          f"{args.rnn}, B=32, T=161, median of {args.repeats} calls, ms per update call:", flush=True)
    times = {name: [] for name in LAYOUTS}
    for round_ in range(args.rounds):
        for name, processes in LAYOUTS.items():
            started = [start(cores, seeds) for cores, seeds in processes]
            times[name].append(max(median_ms(p) for p in started))
        print(f"  round {round_ + 1}: " + "; ".join(f"{n} {t[-1]:.1f}" for n, t in times.items()), flush=True)
    best = {name: min(t) for name, t in times.items()}
    one = best["1 seed, both cores"]
    print("best of the rounds:")
    for name, ms in best.items():
        print(f"  {name}: {ms:.1f} ms ({ms / one:.2f}x 1 seed on both cores)", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
