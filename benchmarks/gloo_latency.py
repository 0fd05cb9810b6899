"""What one collective and one host callback cost inside a loop of a 2-process program.

    python benchmarks/gloo_latency.py [--iterations 200]

The processes layout (cosil_jax/tools/local_processes.py) joins one pinned process per
core through jax.distributed, so every collective of the sweep's program is a gloo round
between them, and every host callback brings its operands to process 0
(benchmarks/sweep_collectives.py counts them: one all-reduce per iteration, a progress
callback every `progress_every` iterations). This starts two such processes on localhost
(as local_processes does) and times a lax.scan of --iterations steps over a 2-run array
sharded across them: with a max over the runs in the step (the shared length bucket's
all-reduce), and with a jax.debug.callback of the runs' values (the
progress report), each the second call of its compiled program. Process 0 prints ms per
iteration.
"""
import argparse
import os
import subprocess
import sys
import time

from cosil_jax.tools.local_processes import cores, free_port


def child(process_id: int, port: int, iterations: int) -> None:
    os.sched_setaffinity(0, {cores()[process_id]})  # before JAX sizes its thread pool
    import jax
    import jax.numpy as jnp
    import numpy as np

    from cosil_jax.tools.launch import initialize_distributed

    initialize_distributed(f"localhost:{port}", 2, process_id)  # as each process of the layout joins
    mesh = jax.sharding.Mesh(np.array(jax.devices()), ("runs",))
    sharding = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("runs"))
    runs = jax.make_array_from_callback((2,), sharding, lambda index: np.zeros(2, np.float32)[index])

    def loop(step):
        return jax.jit(lambda x: jax.lax.scan(lambda c, _: (step(c), None), x, None, length=iterations)[0])

    def with_callback(c):
        jax.debug.callback(lambda values: None, c)
        return c + 1

    steps = {"a max over the runs (all-reduce)": lambda c: c + 0 * jnp.max(c) + 1,
             "a debug callback of the runs' values": with_callback}
    for name, step in steps.items():
        program = loop(step)
        program(runs).block_until_ready()
        start = time.perf_counter()
        program(runs).block_until_ready()
        per = (time.perf_counter() - start) / iterations * 1e3
        if process_id == 0:
            print(f"  {name}: {per:.3f} ms per iteration", flush=True)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--iterations", type=int, default=200)
    parser.add_argument("--child", type=int, help=argparse.SUPPRESS)  # the process id
    parser.add_argument("--port", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child is not None:
        child(args.child, args.port, args.iterations)
        return 0
    port = free_port()
    print(f"{time.strftime('%Y-%m-%d %H:%M:%S UTC', time.gmtime())}, 2 pinned processes, a scan of "
          f"{args.iterations} iterations over 2 runs sharded across them:", flush=True)
    cmd = [sys.executable, __file__, "--iterations", str(args.iterations), "--port", str(port)]
    other = subprocess.Popen([*cmd, "--child", "1"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    first = subprocess.run([*cmd, "--child", "0"], stderr=subprocess.DEVNULL)
    return first.returncode or other.wait()


if __name__ == "__main__":
    sys.exit(main())
