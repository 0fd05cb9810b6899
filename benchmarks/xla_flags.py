"""The S-seed COSIL update (Car-Flag's shapes, as `throughput.py --sweep` times it) under
XLA:CPU flags that might change how it runs: the concurrency-optimised scheduler,
oneDNN, XNNPACK off, fast math. XLA_FLAGS is read once per process, so each variant runs
in its own process; the variants are alternated in rounds so that a slow spell of this
shared host hits them alike. Prints min / median ms of 7 calls per variant and round.

    python benchmarks/xla_flags.py [--seeds 4] [--rounds 2]
"""
import argparse
import os
import subprocess
import sys

VARIANTS = {
    "default": "",
    "concurrency-optimised scheduler off": "--xla_cpu_enable_concurrency_optimized_scheduler=false",
    "concurrency-optimised scheduler on": "--xla_cpu_enable_concurrency_optimized_scheduler=true",
    "oneDNN": "--xla_cpu_use_onednn=true",
    "XNNPACK off": "--xla_cpu_use_xnnpack=false",
    "fast math": "--xla_cpu_enable_fast_math=true",
}

CHILD = """
import sys
from throughput import make_update, timed_interleaved
fastest, median = timed_interleaved({"update": make_update(160, 4, seeds=int(sys.argv[1]))}, repeats=7)["update"]
print(f"RESULT {fastest * 1e3:.0f} {median * 1e3:.0f}")
"""


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=4)
    parser.add_argument("--rounds", type=int, default=2)
    args = parser.parse_args()
    here = os.path.dirname(os.path.abspath(__file__))
    for round_ in range(args.rounds):
        for name, flags in VARIANTS.items():
            env = dict(os.environ, XLA_FLAGS=flags, PYTHONPATH=here + os.pathsep + os.environ.get("PYTHONPATH", ""))
            done = subprocess.run([sys.executable, "-c", CHILD, str(args.seeds)], env=env, capture_output=True,
                                  text=True, cwd=os.path.dirname(here))
            result = [line.split()[1:] for line in done.stdout.splitlines() if line.startswith("RESULT")]
            text = f"{result[0][0]} / {result[0][1]} ms" if result else "failed: " + done.stderr[-300:]
            print(f"round {round_}, {name}: {text}", flush=True)


if __name__ == "__main__":
    main()
