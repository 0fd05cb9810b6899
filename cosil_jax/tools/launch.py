"""Many runs as one program: vmapped over a run axis, sharded over every device.

A run is one (config, seed). The runs of `cosil train --seeds N`, of one algorithm in
`cosil compare`, or of a whole `cosil sweep` grid share one config up to shape-free
hyper-parameters (cosil_jax/core/hyper.py), so they are one vmapped train(key, state, hyper,
run_id), compiled once. The run axis is laid out on a 1-D jax.sharding.Mesh of all
devices (every host's, after jax.distributed.initialize): jit with in and out shardings
lets XLA (GSPMD) run each device's share of the runs on it. Runs do not talk to each
other, except that every update picks one length bucket for all runs (an all-reduce of
the longest sampled episode), so the numbers do not depend on the device count, up to
float rounding (tests/test_launch.py). With one device nothing changes: plain jit.

When the run count is not a multiple of the device count, the run axis is padded with
copies of the last run under unused keys and run ids; the reporter ignores their
callbacks and their results are dropped.
"""
import itertools
import os
from typing import NamedTuple, Optional

import jax
import jax.numpy as jnp
import numpy as np
from orbax.checkpoint import multihost

from cosil_jax.core.config import ConfigError

AXIS = "runs"


class Layout(NamedTuple):
    """Where the runs go: the mesh (None on one device) and the padded run count."""

    mesh: Optional[jax.sharding.Mesh]
    num_runs: int
    padded: int  # num_runs rounded up to a multiple of the device count

    def describe(self) -> dict:
        """For run.json."""
        devices = 1 if self.mesh is None else self.mesh.devices.size
        return {"devices": devices, "processes": jax.process_count(), "mesh": {AXIS: devices},
                "padded_runs": self.padded - self.num_runs}


def layout(num_runs: int) -> Layout:
    """All devices when there are at least as many runs, else one device per run."""
    devices = jax.devices()
    if len(devices) == 1 or (num_runs == 1 and jax.process_count() == 1):
        return Layout(None, num_runs, num_runs)
    if jax.process_count() == 1:
        devices = devices[:num_runs]  # fewer runs than devices: no padding
    padded = -(-num_runs // len(devices)) * len(devices)
    return Layout(jax.sharding.Mesh(np.array(devices), (AXIS,)), num_runs, padded)


def note(lay: Layout) -> Optional[str]:
    """A line for the user when the layout is not the plain one-device run."""
    if lay.mesh is None:
        return None
    text = f"{lay.num_runs} runs on {lay.mesh.devices.size} devices ({jax.process_count()} processes)"
    if lay.padded > lay.num_runs:
        text += (f"; {lay.num_runs} is not a multiple of {lay.mesh.devices.size}, so {lay.padded - lay.num_runs} "
                 f"padding run(s) fill the last devices and are dropped")
    return text


def _pad(tree, extra: int):
    return jax.tree.map(lambda x: np.concatenate([x, np.repeat(x[-1:], extra, axis=0)]), tree)


def program(train, lay: Layout):
    """jit(vmap(train)) over the runs (or jit(train) for one run on one device), laid out
    per `lay`, as run(keys, states=None, hyper=None, run_ids=None): keys [N, 2]; states,
    hyper and run_ids per-run pytrees with a leading N axis, or None. run returns the
    per-run outputs of the N real runs, or None in a multi-host run (each process holds
    only its devices' runs; the reporter on process 0 has recorded them all). The same
    program called again with inputs of the same shapes reuses its compile."""
    if lay.mesh is None:
        if lay.num_runs == 1:
            one = jax.jit(train)
            take = (lambda t: None if t is None else jax.tree.map(lambda x: x[0], t))
            return lambda keys, states=None, hyper=None, run_ids=None: one(
                keys[0], take(states), take(hyper), take(run_ids))
        return jax.jit(jax.vmap(train))
    sharding = jax.sharding.NamedSharding(lay.mesh, jax.sharding.PartitionSpec(AXIS))
    sharded = jax.jit(jax.vmap(train), in_shardings=sharding, out_shardings=sharding)
    extra = lay.padded - lay.num_runs
    place = (lambda t: None if t is None else jax.tree.map(lambda x: _global(np.asarray(x), sharding), t))

    def run(keys, states=None, hyper=None, run_ids=None):
        keys = np.asarray(keys)
        if extra:
            # Unused keys (never a real run's), and run ids that name no run.
            pad_keys = np.stack([np.asarray(jax.random.PRNGKey(2**31 - 1 - j)) for j in range(extra)])
            keys = np.concatenate([keys, pad_keys])
            states, hyper = _pad(states, extra), _pad(hyper, extra)
            if run_ids is not None:
                run_ids = np.concatenate([np.asarray(run_ids), -1 - np.arange(extra, dtype=np.int32)])
        args = (place(keys), place(states), place(hyper), place(run_ids))
        if jax.process_count() == 1:
            return jax.tree.map(lambda x: x[: lay.num_runs], sharded(*args))
        compiled = sharded.lower(*args).compile()  # cached: a second call with these shapes reuses it
        wait_for_every_process("compiled")
        compiled(*args)
        return None  # each process holds only its devices' runs; the reporter has written all

    return run


# How long a process waits for the others at a barrier (they may be compiling the same
# program): minutes on a busy machine, but a process that died ends the others long before.
BARRIER_WAIT_SECONDS = 3600
_calls = itertools.count()


def wait_for_every_process(name: str) -> None:
    """A barrier of the coordination service (not a collective); nothing in one process.
    Every process calls it as often, in the same order (its key counts the calls).

    Before a program's first collective: each process compiles its copy of the program
    in its own time, and that collective gives its peers only 30 s to arrive (gloo's
    key-value lookup, fixed in XLA), so without this wait a process whose compile runs
    30 s longer (a busy machine) ends the run with "Gloo context initialization failed".
    Waiting here puts every process at that collective within moments of the others.
    Before process 0 writes in a run directory whose state every process reads first
    (cosil compare): otherwise a process that gets there later finds it half written."""
    if jax.process_count() == 1:
        return
    try:
        multihost.get_barrier_sync_fn()(key=f"cosil_{name}_{next(_calls)}", timeout_ms=BARRIER_WAIT_SECONDS * 1000)
    except jax.errors.JaxRuntimeError as error:
        raise RuntimeError(f"process {jax.process_index()} waited {BARRIER_WAIT_SECONDS} s for the other "
                           f"processes ({name}): {error}") from error


def _global(host: np.ndarray, sharding) -> jax.Array:
    """A global array from the same host array on every process (each places its shards)."""
    return jax.make_array_from_callback(host.shape, sharding, lambda index: host[index])


def initialize_distributed(coordinator: Optional[str], num_processes: Optional[int], process_id: Optional[int]) -> None:
    """Joins a multi-host run (every host runs the same command): jax.distributed with the
    coordinator's host:port, the process count and this process's index (flags, or the
    environment variables JAX_COORDINATOR_ADDRESS, JAX_NUM_PROCESSES, JAX_PROCESS_ID).
    Nothing to do when none is set. On CPUs the hosts' collectives go over gloo."""
    coordinator = coordinator or os.environ.get("JAX_COORDINATOR_ADDRESS")
    num_processes = num_processes or _int_env("JAX_NUM_PROCESSES")
    process_id = process_id if process_id is not None else _int_env("JAX_PROCESS_ID")
    given = [v is not None for v in (coordinator, num_processes, process_id)]
    if not any(given):
        return
    if not all(given):
        raise ConfigError("a multi-host run needs all of --coordinator HOST:PORT, --num-processes N and "
                          "--process-id I (or JAX_COORDINATOR_ADDRESS, JAX_NUM_PROCESSES, JAX_PROCESS_ID); "
                          f"got coordinator={coordinator}, num_processes={num_processes}, process_id={process_id}")
    jax.config.update("jax_cpu_collectives_implementation", "gloo")  # only read by the CPU backend
    jax.distributed.initialize(coordinator, num_processes=num_processes, process_id=process_id)
    # Arrays made outside the jit (an MJX model's data, keys) go to this process's own
    # first device, not to the global first one, which another process holds.
    jax.config.update("jax_default_device", jax.local_devices()[0])


def _int_env(name: str) -> Optional[int]:
    value = os.environ.get(name)
    return None if value in (None, "") else int(value)


def is_writer() -> bool:
    """Whether this process writes the run directory: process 0 (every callback runs there,
    with every run's data: XLA places a callback on the first device)."""
    return jax.process_index() == 0


def stack_keys(seeds) -> jax.Array:
    return jnp.stack([jax.random.PRNGKey(s) for s in seeds])
