"""A pool of gymnasium environment instances, stepped in worker processes.

The jitted loop addresses instances by integer id (cosil_jax/envs/bridge.py). Each call
handles a whole batch of ids: the pool splits it by worker, sends every worker its
part at once and gathers the answers, so W workers step their instances in parallel.
With num_workers = 0 the instances live in this process.

An exception inside an environment is re-raised here with the environment's message
and traceback; a worker that dies or stops answering is an error too, never a hang.
Workers are daemons that also exit when their parent disappears, and `close()` (also
run at interpreter exit) stops them.
"""
import multiprocessing as mp
import os
import signal
import threading
import traceback
import weakref
from typing import Callable

import numpy as np


class EnvError(RuntimeError):
    """An environment raised, or a worker died or stopped answering."""


class _Instances:
    """The instances of one process: id -> env, plus what a finished episode left."""

    def __init__(self, make_env: Callable):
        self.make_env = make_env
        self.envs, self.last = {}, {}

    def reset(self, ids, seeds):
        obs = []
        for i, seed in zip(ids, seeds):
            if i not in self.envs:
                self.envs[i] = self.make_env()
            o, _ = self.envs[i].reset(seed=int(seed))
            self.last[i] = None
            obs.append(np.asarray(o, np.float32))
        return np.stack(obs) if obs else None

    def step(self, ids, actions):
        out = []
        for i, action in zip(ids, actions):
            if self.last[i] is not None:  # finished: stay put (the jitted loop masks these steps)
                out.append(self.last[i])
                continue
            o, r, terminated, truncated, _ = self.envs[i].step(action)
            result = (np.asarray(o, np.float32), float(r), bool(terminated), bool(truncated))
            if terminated or truncated:
                self.last[i] = (result[0], 0.0, bool(terminated), bool(truncated))
            out.append(result)
        return out

    def close(self):
        for env in self.envs.values():
            env.close()
        self.envs.clear()


def _worker(conn, make_env, parent_pid):
    # Ctrl-C reaches the whole process group; the parent decides how training stops.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    instances = _Instances(make_env)
    while True:
        # Poll with a timeout so that a worker whose parent was killed exits too.
        if not conn.poll(1.0):
            if os.getppid() != parent_pid:
                break
            continue
        try:
            message = conn.recv()
        except EOFError:
            break
        command, args = message
        if command == "close":
            break
        try:
            conn.send(("ok", getattr(instances, command)(*args)))
        except BaseException:
            conn.send(("error", traceback.format_exc()))
    instances.close()


class EnvPool:
    """Instances of make_env() by id; ids are allocated by `allocate`."""

    def __init__(self, make_env: Callable, num_workers: int = 0, timeout: float = 60.0):
        self.num_workers = int(num_workers)
        self.timeout = timeout
        self._next_id = 0
        self._free: list[int] = []
        self._make_env = make_env
        self._local = _Instances(make_env) if self.num_workers == 0 else None
        # Workers start at the first command, not here: an env built only for its shapes
        # (a template to restore a checkpoint) never spawns processes.
        self._workers = []
        self._finalizer = weakref.finalize(self, EnvPool._shutdown, self._workers)  # also runs at exit
        # Calls from different parts of one jitted program (training and evaluation envs)
        # are not ordered against each other; one at a time keeps every pipe in step.
        self._lock = threading.RLock()
        self._broken = None  # the first EnvError: a pipe may hold a late answer after it

    # -- ids ---------------------------------------------------------------------------

    def allocate(self, n: int) -> np.ndarray:
        """n instance ids, reusing released ones first (their envs are kept)."""
        with self._lock:
            ids = [self._free.pop(0) if self._free else self._new_id() for _ in range(n)]
        return np.asarray(ids, np.int32)

    def _new_id(self) -> int:
        self._next_id += 1
        return self._next_id - 1

    def release(self, ids) -> None:
        with self._lock:
            for i in np.asarray(ids).ravel().tolist():
                if i not in self._free:
                    self._free.append(int(i))
            self._free.sort()

    # -- batched commands --------------------------------------------------------------

    def reset(self, ids, seeds) -> np.ndarray:
        """Resets instances ids with the given seeds; [n, O] first observations."""
        parts = self._call("reset", ids, lambda sel: (np.asarray(seeds)[sel].tolist(),))
        return np.stack([parts[k] for k in range(len(ids))])

    def step(self, ids, actions):
        """One step of each instance: obs [n, O], reward [n], terminated [n], truncated [n]."""
        actions = np.asarray(actions)
        parts = self._call("step", ids, lambda sel: (list(actions[sel]),))
        results = [parts[k] for k in range(len(ids))]
        obs = np.stack([r[0] for r in results])
        reward, terminated, truncated = (np.asarray([r[j] for r in results], np.float32) for j in (1, 2, 3))
        return obs, reward, terminated, truncated

    def _call(self, command, ids, args_for):
        """Runs command on every worker's share of ids; {position in ids: result}."""
        with self._lock:
            if self._broken is not None:
                raise EnvError(f"the environment pool stopped after an earlier error: {self._broken}")
            try:
                return self._call_unlocked(command, np.asarray(ids).ravel().tolist(), args_for)
            except EnvError as error:
                self._broken = error
                raise

    def _start_workers(self) -> None:
        if not self._finalizer.alive:
            raise EnvError("the environment pool was closed")
        context = mp.get_context("spawn")  # fork would copy JAX's threads and locks
        for _ in range(self.num_workers):
            parent, child = context.Pipe()
            process = context.Process(target=_worker, args=(child, self._make_env, os.getpid()), daemon=True)
            process.start()
            child.close()
            self._workers.append((process, parent))

    def _call_unlocked(self, command, ids, args_for):
        if self._local is not None:
            return self._unpack(range(len(ids)), self._local_call(command, ids, args_for(slice(None))))
        if not self._workers:
            self._start_workers()
        shares = {}
        for k, i in enumerate(ids):
            shares.setdefault(i % self.num_workers, []).append(k)
        for w, positions in shares.items():
            process, conn = self._workers[w]
            try:
                conn.send((command, ([ids[k] for k in positions], *args_for(positions))))
            except OSError:
                raise EnvError(f"environment worker {w} died before {command!r} (exit code {process.exitcode})") from None
        out, error = {}, None
        for w, positions in shares.items():  # every worker's answer is read, so none is left in a pipe
            process, conn = self._workers[w]
            if not conn.poll(self.timeout):
                alive = "alive but silent" if process.is_alive() else f"dead (exit code {process.exitcode})"
                error = error or EnvError(
                    f"environment worker {w} did not answer {command!r} within {self.timeout:.0f} s; it is {alive}")
                continue
            try:
                status, value = conn.recv()
            except (EOFError, OSError):
                error = error or EnvError(f"environment worker {w} died during {command!r} (exit code {process.exitcode})")
                continue
            if status == "error":
                error = error or EnvError(f"environment raised during {command!r}:\n{value}")
                continue
            out.update(self._unpack(positions, value))
        if error is not None:
            raise error
        return out

    def _local_call(self, command, ids, args):
        try:
            return getattr(self._local, command)(ids, *args)
        except Exception:
            raise EnvError(f"environment raised during {command!r}:\n{traceback.format_exc()}") from None

    @staticmethod
    def _unpack(positions, value):
        return {k: value[j] for j, k in enumerate(positions)}

    def close(self) -> None:
        self._finalizer()
        if self._local is not None:
            self._local.close()

    @staticmethod
    def _shutdown(workers) -> None:
        for process, conn in workers:
            try:
                conn.send(("close", None))
            except (BrokenPipeError, OSError):
                pass
        for process, conn in workers:
            process.join(2.0)
            if process.is_alive():
                process.kill()
                process.join(1.0)
            conn.close()
        workers.clear()
