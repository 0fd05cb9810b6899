"""One pinned process per CPU core: the layout that `cosil train`, `compare`, `sweep` and
`resume` choose on a CPU for several runs.

XLA:CPU runs a recurrent update as a long chain of small ops, one after another, and
splits only the large ones over the cores, so one program of 4 vmapped seeds leaves a
core idle about half the time. Two processes of 2 seeds each, each pinned to its own
core, keep both busy (docs/performance.md, "Seed sweeps on a CPU"). The command the user
typed becomes a supervisor: it starts one `cosil` process per core with the same
arguments plus the multi-host flags (--coordinator localhost:PORT, --num-processes,
--process-id), which join them through jax.distributed into one program over as many CPU
devices (cosil_jax/tools/launch.py); process 0 writes the one run directory and prints, as on
several hosts. On a GPU, or with one core, or for one run, one process runs it all.

Stopping: Ctrl-C or SIGTERM goes to process 0 alone, which stops at its next evaluation
and saves its state as a one-process run does; the others, which hold no files, are then
ended. A process that fails ends the others, and the supervisor prints its error.
"""
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Optional, Sequence

LAYOUTS = ("auto", "one", "processes")
# The variable that sets --layout's default (the test suite runs in one process).
DEFAULT_VARIABLE = "COSIL_LAYOUT"
# The time in default run directory names, the same in every process of one layout.
STARTED_VARIABLE = "COSIL_STARTED"
# The core a process of a layout runs on: it pins itself (`pin`) before JAX starts its
# threads. (A pre-exec function would fork a process that JAX's threads run in.)
CORE_VARIABLE = "COSIL_CORE"
COMMAND = [sys.executable, "-m", "cosil_jax.cli"]


def cores() -> list:
    """The CPU cores this process may run on (taskset and cgroups included)."""
    return sorted(os.sched_getaffinity(0))


def choose(layout: str, num_runs: int, backend: str) -> tuple:
    """(number of processes, why): one per core for several runs on a CPU ("auto"), all
    in one ("one"), or one per core whatever the backend ("processes")."""
    if layout not in LAYOUTS:
        raise ValueError(f"unknown layout {layout!r}; valid: {', '.join(LAYOUTS)}")
    usable = len(cores())
    if layout == "one":
        return 1, "--layout one"
    if num_runs < 2 or usable < 2:
        return 1, "one run" if num_runs < 2 else "one CPU core"
    if layout == "auto" and backend != "cpu":
        return 1, f"one {backend.upper()} takes every run"
    return min(usable, num_runs), "one process per CPU core"


def describe(processes: int, num_runs: int, why: str) -> str:
    if processes == 1:
        return f"layout: one process for {num_runs} run(s) ({why})"
    share = ", ".join(str(len(range(i, num_runs, processes))) for i in range(processes))
    return (f"layout: {processes} processes, one pinned to each CPU core, of {share} vmapped runs "
            f"(--layout one: a single process)")


def pin() -> None:
    """Pins this process to its layout's core, if it is one of a layout's processes."""
    core = os.environ.pop(CORE_VARIABLE, None)
    if core is not None:
        os.sched_setaffinity(0, {int(core)})


def free_port() -> int:
    """A free localhost port, for the coordinator of jax.distributed."""
    with socket.socket() as s:
        s.bind(("localhost", 0))
        return s.getsockname()[1]


def supervise(argv: Sequence[str], processes: int, command: Optional[list] = None,
              grace_seconds: float = 10.0) -> int:
    """Runs `command + argv` as `processes` pinned processes joined over localhost, and
    returns the exit code of process 0 (or of the first process that failed)."""
    command = list(command or COMMAND)
    port = free_port()
    pinned = cores()
    env = dict(os.environ)
    env.setdefault(STARTED_VARIABLE, time.strftime("%Y%m%d-%H%M%S"))
    logs, children = [], []
    for i in range(processes):
        args = [*command, *argv, "--coordinator", f"localhost:{port}", "--num-processes", str(processes),
                "--process-id", str(i)]
        core = pinned[i % len(pinned)]
        # The others' output goes to a file: process 0 speaks for the run; theirs is shown if they fail.
        log = None if i == 0 else tempfile.NamedTemporaryFile("w+", prefix=f"cosil-process-{i}-", suffix=".log",
                                                               delete=False)
        logs.append(log)
        children.append(subprocess.Popen(
            args, stdout=log, stderr=subprocess.STDOUT if log else None, env={**env, CORE_VARIABLE: str(core)},
            start_new_session=True))  # Ctrl-C in the terminal reaches the supervisor only

    def forward(signum, frame):
        if children[0].poll() is None:
            children[0].send_signal(signum)

    previous = {s: signal.signal(s, forward) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        code = _wait(children, logs, grace_seconds)
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        for child in children:
            if child.poll() is None:
                child.kill()
                child.wait()
        for log in logs[1:]:
            log.close()
            Path(log.name).unlink(missing_ok=True)
    return code


def _wait(children: list, logs: list, grace_seconds: float) -> int:
    while True:
        codes = [child.poll() for child in children]
        if codes[0] is not None:
            # Process 0 is done. After a finished run the others end with it; after a
            # stop they may wait in a collective for it, so they are ended.
            deadline = time.monotonic() + (grace_seconds if codes[0] == 0 else 2.0)
            while time.monotonic() < deadline and any(c.poll() is None for c in children[1:]):
                time.sleep(0.1)
            for i, child in enumerate(children[1:], start=1):
                if child.poll() is None:
                    child.kill()
                elif child.returncode != 0 and codes[0] == 0:
                    _show(logs[i], i)
                    return child.returncode
            return codes[0]
        failed = [i for i, c in enumerate(codes) if c not in (None, 0)]
        if failed:
            i = failed[0]
            _show(logs[i], i)
            children[0].terminate()  # it saves at its next evaluation, if it gets there
            try:
                children[0].wait(timeout=grace_seconds)
            except subprocess.TimeoutExpired:
                children[0].kill()  # saves are atomic: the last complete one stays readable
            return children[i].returncode
        time.sleep(0.2)


def _show(log, i: int) -> None:
    log.flush()
    log.seek(0)
    tail = log.read()[-4000:]
    print(f"error: process {i} of the run failed; its last output:\n{tail}", file=sys.stderr)
