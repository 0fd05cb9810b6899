"""What the runs of a sharded sweep send each other: the collectives XLA put in the program.

    python benchmarks/sweep_collectives.py [--config configs/car_flag/cosil.yaml] [--runs 4]

The processes layout (cosil_jax/tools/local_processes.py) runs a sweep as one program
over one CPU device per process (cosil_jax/tools/launch.py), so every collective in it is
a gloo message between the processes and a point where they wait for each other. This
compiles that program as the CLI builds it (the reporter's callbacks traced in, here doing
nothing) over 2 host devices in this one process (XLA_FLAGS
--xla_force_host_platform_device_count=2: the same partitioning as 2 processes), and
counts the collectives of each loop of the program: which run once per evaluation, once
per iteration (env steps and updates), or inside an update. It times nothing, so it can
run beside other work; one compile takes a few minutes.
"""
import argparse
import collections
import os
import re
import sys

os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " --xla_force_host_platform_device_count=2").strip()

import jax  # noqa: E402

from cosil_jax.core.config import read_config  # noqa: E402
from cosil_jax.tools import launch  # noqa: E402
from cosil_jax.training.train import Reporter, make_train  # noqa: E402

OPS = ("all-reduce", "all-gather", "collective-permute", "all-to-all", "reduce-scatter")


def compiled_text(config: str, runs: int) -> str:
    cfg = read_config(config, {"train.total_env_steps": 240, "train.eval_every": 80})
    lay = launch.layout(runs)
    sharding = jax.sharding.NamedSharding(lay.mesh, jax.sharding.PartitionSpec(launch.AXIS))
    program = jax.jit(jax.vmap(make_train(cfg, Reporter.silent())), in_shardings=sharding, out_shardings=sharding)
    keys = jax.device_put(launch.stack_keys(range(runs)), sharding)
    return program.lower(keys, None, None, None).compile().as_text()


def per_computation(text: str) -> tuple:
    """({computation: Counter of collectives}, {computation: [(callee, is a while body)]})."""
    collectives, bodies, name = collections.defaultdict(collections.Counter), collections.defaultdict(list), None
    for line in text.splitlines():
        if not line.startswith(" ") and line.rstrip().endswith("{"):
            name = "ENTRY" if line.startswith("ENTRY") else line.split(" ")[0]
        for op in OPS:
            if re.search(rf" {op}(-start)?\(", line):
                collectives[name][op] += 1
        body = re.search(r" while\(.*body=(%[^,\s]+)", line)
        if body:
            bodies[name].append((body.group(1), True))
        for group in re.findall(r"(?:branch_computations=\{([^}]*)\}|(?:calls|true_computation|false_computation|to_apply)=(%[^,\s]+))", line):
            for callee in ",".join(group).split(","):
                if callee.strip():
                    bodies[name].append((callee.strip(), False))
    return collectives, bodies


def depth_of(bodies: dict) -> dict:
    """Each computation's loop depth (1: the scan over evaluations), walking from ENTRY:
    a while body is one deeper than its caller, a branch or callee as deep."""
    depth, todo = {"ENTRY": 0}, [("ENTRY", 0)]
    while todo:
        name, d = todo.pop()
        for callee, is_loop in bodies.get(name, []):
            if callee not in depth:
                depth[callee] = d + is_loop
                todo.append((callee, d + is_loop))
    return depth


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", default="configs/car_flag/cosil.yaml")
    parser.add_argument("--runs", type=int, default=4)
    args = parser.parse_args()
    collectives, bodies = per_computation(compiled_text(args.config, args.runs))
    depth = depth_of(bodies)
    print(f"{args.config}, {args.runs} runs over 2 devices: collectives per computation "
          "(loop depth 0: once per call, 1: the evaluation periods, 2: their iterations, ...)")
    for name, counts in sorted(collectives.items(), key=lambda item: depth.get(item[0], 0)):
        print(f"  depth {depth.get(name, '?')} {name[:70]}: {dict(counts)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
