"""One writer per run directory: a second `cosil train`, `resume`, `compare` or `sweep`
on a directory that a live process is writing is refused, naming that process.

The lock is an flock on RUN_DIR/lock, which also holds the writer's pid and host. The
kernel drops an flock when its process dies, however it dies (SIGKILL included), so a
lock file left by a dead process is simply taken over: no pid has to be probed, and a
reused pid cannot keep a directory locked.
"""
import contextlib
import fcntl
import json
import os
import socket
import sys
import time
from pathlib import Path

from cosil_jax.core.config import ConfigError

LOCK_NAME = "lock"


class RunLocked(ConfigError):
    """Another live process writes the run directory."""


def _holder(path: Path) -> str:
    try:
        record = json.loads(path.read_text())
        return f"process {record['pid']} on {record['host']} (since {record['since']})"
    except (OSError, ValueError, KeyError):
        return "another process"


@contextlib.contextmanager
def held(run_dir: Path):
    """Holds run_dir's lock for the block; raises RunLocked when a live process holds it."""
    path = Path(run_dir) / LOCK_NAME
    while True:
        handle = open(path, "a+")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.close()
            raise RunLocked(f"{run_dir} is being written by {_holder(path)}; wait for it to end or stop it "
                            "(nothing was changed)") from None
        # The holder we waited out may have removed the file after we opened it: then our
        # lock is on a name nobody else sees, so take the lock of the file there now.
        try:
            same = os.stat(path).st_ino == os.fstat(handle.fileno()).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        handle.close()
    try:
        handle.seek(0)
        left = handle.read().strip()
        if left:  # a writer that died without removing it (killed, or its machine went down)
            print(f"note: taking over the lock of {_holder(path)}, which has ended", file=sys.stderr)
        handle.seek(0)
        handle.truncate()
        handle.write(json.dumps({"pid": os.getpid(), "host": socket.gethostname(),
                                 "since": time.strftime("%Y-%m-%d %H:%M:%S")}))
        handle.flush()
        yield
    finally:
        with contextlib.suppress(FileNotFoundError):
            path.unlink()  # while still locked: a later writer finds no stale file
        handle.close()
