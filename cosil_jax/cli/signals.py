"""Signals and threads of a running program: Ctrl-C and SIGTERM reach a jitted run.

A jitted computation with host callbacks is dispatched synchronously, so a main thread
that called it would sit in XLA until the run ends and never see Ctrl-C. The run goes to
a worker thread instead; the main thread waits in Python, where the signal handler sets
the reporter's stop flag, which the next progress callback turns into an exception
inside the computation. A second Ctrl-C stops waiting for that callback.
"""
import contextlib
import re
import signal
import threading

import jax

# The exit codes of a run stopped by Ctrl-C (SIGINT) or SIGTERM, 128 + the signal's number.
INTERRUPTED = (128 + signal.SIGINT, 128 + signal.SIGTERM)


def run_interruptibly(fn):
    """Runs fn in a worker thread and returns its result, or raises its exception."""
    box = {}

    def work():
        try:
            box["result"] = fn()
        except BaseException as error:  # handed to the main thread below
            box["error"] = error

    worker = threading.Thread(target=work, daemon=True)
    worker.start()
    while worker.is_alive():
        worker.join(0.2)
    if "error" in box:
        raise box["error"]
    return box["result"]


@contextlib.contextmanager
def stop_requests(reporter):
    """While inside, SIGINT and SIGTERM (kill, a batch system's time limit) set
    reporter.stop_requested, as Ctrl-C does; yields the list of the signals received."""
    stopped_by = []

    def request_stop(signum, frame):
        if reporter.stop_requested:  # a second Ctrl-C: stop waiting for the next callback
            raise KeyboardInterrupt
        stopped_by.append(signum)
        reporter.stop_requested = True

    previous = {signum: signal.signal(signum, request_stop) for signum in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield stopped_by
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


def callback_error(error: BaseException):
    """The exception a host callback raised (a host env's worker that died, say), as its
    last line, from the runtime error XLA raises in its place; None for anything else."""
    if not isinstance(error, jax.errors.JaxRuntimeError) or "CpuCallback error" not in str(error):
        return None
    lines = re.findall(r"^[A-Za-z_][\w.]*(?:Error|Exception): .*$", str(error), re.MULTILINE)
    return lines[-1] if lines else None
