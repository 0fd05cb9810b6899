"""The host side of a run: live progress, per-seed metrics.csv, TensorBoard events and
checkpoints.

The jitted train calls `progress` and `evaluation` through jax.debug.callback, once per
seed under vmap, each with the run's key, which names the seed. After each evaluation a
seed's params go to seed_<i>/checkpoints (step: env steps) and its whole TrainState to
seed_<i>/resume (step: evaluation index), written by a background thread that `close()`
drains on every exit path. A save still running at the next evaluation after
`save_timeout` seconds of the process's CPU time stops training with an error, so at most
one evaluation's states go unsaved. metrics.csv's wall_seconds is the run's elapsed time
summed over resumed segments; TensorBoard has one run per seed, at the env step. Why:
docs/design.md#why-the-code-is-as-it-is.
"""
import csv
import logging
import math
import queue
import sys
import threading
import time
import traceback
from pathlib import Path
from typing import Optional, Sequence

import numpy as np
from tensorboardX import SummaryWriter
from tqdm import tqdm

from cosil_jax.storage.checkpoint import CheckpointWriter, latest_step
from cosil_jax.training.train import Reporter, final_params


class TrainingInterrupted(RuntimeError):
    """Raised inside a callback to stop a running jitted train (Ctrl-C)."""


class TrainingDiverged(FloatingPointError):
    """A NaN or infinity appeared in the training metrics."""


class CheckpointFailed(OSError):
    """Writing a checkpoint or a metrics row failed (disk full, permissions): training
    stops rather than going on without them."""


class _DeliberateStops(logging.Filter):
    """JAX logs the traceback of every exception raised in a debug callback before it
    re-raises it. For the stops above, raised on purpose and reported by the CLI in one
    line, that traceback is noise (a Ctrl-C printed a screen of it); other errors keep it."""

    def filter(self, record: logging.LogRecord) -> bool:
        error = record.exc_info[1] if record.exc_info else None
        return not isinstance(error, (TrainingInterrupted, TrainingDiverged, CheckpointFailed))


logging.getLogger("jax._src.debugging").addFilter(_DeliberateStops())


def _seed_key(key) -> tuple:
    return tuple(np.asarray(key).ravel().tolist())


class RunReporter:
    """Records len(keys) runs, run i under `out_dir`/seed_<seeds[i]>/, or under
    run_dirs[i]/seed_<seeds[i]>/ when run_dirs is given (the points of a grid)."""

    def __init__(self, out_dir: Path, keys: Sequence, seeds: Sequence[int], total_env_steps: int,
                 progress_every: int, show_progress: bool = True, resumed_at_steps: int = 0,
                 wall_offset: float = 0.0, run_dirs: Optional[Sequence[Path]] = None,
                 save_timeout: float = 600.0):
        """keys: what each run's callbacks receive to name it (its key or run_id);
        callbacks from any other run (the padding of a sharded sweep) are ignored.
        resumed_at_steps and wall_offset continue a resumed run: its env steps and
        elapsed seconds so far; metrics.csv files are then appended to."""
        self.out_dir = Path(out_dir)
        self._run_dirs = [Path(d) for d in run_dirs] if run_dirs is not None else [self.out_dir] * len(seeds)
        self._append = resumed_at_steps > 0
        self.start_time = time.time() - wall_offset  # wall_seconds count from here
        self._index = {_seed_key(k): i for i, k in enumerate(keys)}
        self.seeds = list(seeds)
        self._steps = [resumed_at_steps] * len(seeds)
        self._success = [math.nan] * len(seeds)
        self._csv = [None] * len(seeds)
        self._events = [None] * len(seeds)
        self.last_checkpoint = [latest_step(self.seed_dir(i) / "checkpoints") for i in range(len(seeds))]
        self.stop_requested = False
        self.closed = False
        self.error = None
        self.save_timeout = save_timeout
        self._saving = None  # (run index, env step, process time, wall time) of the save in progress
        self._stuck = False  # that save was found stuck: close() does not wait for it
        self._bar = tqdm(total=total_env_steps, initial=resumed_at_steps, unit="step", disable=not show_progress,
                         dynamic_ncols=True, desc="env steps")
        # Every evaluation's params are kept (a few MB per run: they show how a policy
        # changed); of the whole training states (tens of MB each) only the last two.
        self._writers = [CheckpointWriter(self.seed_dir(i) / "checkpoints") for i in range(len(seeds))]
        self._resume_writers = [CheckpointWriter(self.seed_dir(i) / "resume", keep=2) for i in range(len(seeds))]
        self._queue: "queue.Queue" = queue.Queue()
        self._thread = threading.Thread(target=self._write_checkpoints, daemon=True)
        self._thread.start()
        self.reporter = Reporter(progress=self._progress, evaluation=self._evaluation, progress_every=progress_every,
                                 diverged=self._diverged)

    def seed_dir(self, i: int) -> Path:
        return self._run_dirs[i] / f"seed_{self.seeds[i]}"

    def _label(self, i: int) -> str:
        grid_point = "" if self._run_dirs[i] == self.out_dir else f"{self._run_dirs[i].name}, "
        return f"{grid_point}seed {self.seeds[i]}"

    # -- callbacks (run on XLA's callback thread) --------------------------------------

    def _diverged(self, key, env_steps, nonfinite: Sequence[str]) -> None:
        i = self._index.get(_seed_key(key))
        if i is not None:  # not padding
            self.error = TrainingDiverged(
                f"{self._label(i)}: {', '.join(f'train/{name}' for name in nonfinite)} became NaN or infinite in "
                f"an update before env step {int(env_steps)} (after the previous progress report); training stopped "
                f"there, and the last finite checkpoint is kept in {self.seed_dir(i)}"
            )
            raise self.error

    def _progress(self, key, env_steps) -> None:
        if self.stop_requested or self.closed:
            raise TrainingInterrupted("training interrupted")
        i = self._index.get(_seed_key(key))
        if i is None:  # padding
            return
        self._steps[i] = int(env_steps)
        self._bar.update(min(self._steps) - self._bar.n)

    def _evaluation(self, key, eval_index, record, state) -> None:
        self._check_writer()
        if self.closed:  # a second Ctrl-C left training running: write nothing more
            raise TrainingInterrupted("training interrupted")
        i = self._index.get(_seed_key(key))
        if i is None:  # padding
            return
        row = {name: float(np.asarray(value)) for name, value in record.items()}
        row["wall_seconds"] = round(time.time() - self.start_time, 2)
        bad = [name for name, value in row.items() if not math.isfinite(value)]
        if bad:
            self.error = TrainingDiverged(
                f"{self._label(i)}: {', '.join(bad)} became NaN or infinite at env step "
                f"{int(row['env_steps'])}; the last finite checkpoint is kept in {self.seed_dir(i)}"
            )
            raise self.error
        try:
            self._write_row(i, row)
        except OSError as error:  # a full disk, say: stop, as for a checkpoint that cannot be written
            self.error = CheckpointFailed(f"{self._label(i)}: writing the metrics of env step {int(row['env_steps'])} "
                                          f"in {self.seed_dir(i)} failed: {error}")
            raise self.error from None
        self._queue.put((i, int(row["env_steps"]), int(eval_index), state))
        self._success[i] = row["eval/success"]
        self._steps[i] = int(row["env_steps"])
        self._bar.set_postfix(eval_success=f"{np.nanmean(self._success):.2f}", refresh=False)
        self._bar.update(min(self._steps) - self._bar.n)
        if self.stop_requested:
            raise TrainingInterrupted("training interrupted")

    # -- host side ---------------------------------------------------------------------

    def _stuck_save(self, waiting_since: Optional[float] = None) -> Optional[CheckpointFailed]:
        """The error for a save running past save_timeout: seconds of the process's CPU
        time (training keeps a core busy), or, with waiting_since (close(), when nothing
        else runs), wall seconds since then. Its thread's stack goes to
        stuck_checkpoint.txt in the run directory, for finding out where it hangs."""
        saving = self._saving
        if saving is None:
            return None
        i, step, started_cpu, started_wall = saving
        running = (time.process_time() - started_cpu if waiting_since is None
                   else time.time() - max(started_wall, waiting_since))
        if running <= self.save_timeout:
            return None
        frame = sys._current_frames().get(self._thread.ident)
        stack = "".join(traceback.format_stack(frame)) if frame is not None else "(the thread has ended)\n"
        (self.out_dir / "stuck_checkpoint.txt").write_text(f"{self._label(i)}, env step {step}:\n{stack}")
        return CheckpointFailed(f"{self._label(i)}: saving the checkpoint of env step {step} in {self.seed_dir(i)} "
                                f"has not finished in {self.save_timeout:g} s (its stack: "
                                f"{self.out_dir / 'stuck_checkpoint.txt'}); training stops rather than go on unsaved: "
                                f"`cosil resume {self.out_dir}` continues from the last evaluation that every seed saved")

    def _check_writer(self) -> None:
        """Raises the checkpoint thread's failure, or a save stuck past save_timeout."""
        if self.error is None:
            self.error = self._stuck_save()
            self._stuck = self.error is not None
        if self.error is not None:
            raise self.error

    def _write_row(self, i: int, row: dict) -> None:
        if self._csv[i] is None:
            self.seed_dir(i).mkdir(parents=True, exist_ok=True)
            path = self.seed_dir(i) / "metrics.csv"
            if self._append:
                with open(path, newline="") as existing:
                    header = next(csv.reader(existing), [])
                if header != list(row):
                    self.error = ValueError(f"{path} has the columns {header}, and the resumed run records "
                                            f"{list(row)}; it cannot be continued by this version")
                    raise self.error
            handle = open(path, "a" if self._append else "w", newline="")
            writer = csv.DictWriter(handle, fieldnames=list(row))
            if not self._append:
                writer.writeheader()
            self._csv[i] = (handle, writer)
        handle, writer = self._csv[i]
        writer.writerow(row)
        handle.flush()
        if self._events[i] is None:
            self._events[i] = SummaryWriter(str(self.seed_dir(i) / "tensorboard"))
        step = int(row["env_steps"])
        for name, value in row.items():
            if name != "env_steps":
                self._events[i].add_scalar(name, value, global_step=step)
        self._events[i].flush()

    def _write_checkpoints(self) -> None:
        while True:
            item = self._queue.get()
            if item is None:
                return
            i, step, eval_index, state = item
            self._saving = (i, step, time.process_time(), time.time())
            try:
                self._writers[i].save(step, final_params(state.learner))
                self.last_checkpoint[i] = step
                self._resume_writers[i].save(eval_index, state)
                self._saving = None
            except Exception as error:  # reported by the next evaluation callback, and by close()
                self.error = CheckpointFailed(f"{self._label(i)}: saving the checkpoint of env step {step} "
                                              f"in {self.seed_dir(i)} failed: {error}")
                return

    def close(self) -> None:
        """Finishes pending checkpoints and closes files; safe to call more than once."""
        self.closed = True
        if self._thread.is_alive() and not self._stuck:
            self._queue.put(None)
            # A stuck save never returns; waiting for it would hang the exit too.
            closing = time.time()
            while self._thread.is_alive():
                self._thread.join(timeout=1.0)
                stuck = self._stuck_save(closing)
                if stuck is not None:
                    self.error, self._stuck = self.error or stuck, True
                    break
        if not self._thread.is_alive():  # a stuck one's writers are left to the process's exit
            for writer in self._writers + self._resume_writers:
                writer.close()
        for entry in self._csv:
            if entry is not None:
                entry[0].close()
        self._csv = [None] * len(self.seeds)
        for events in self._events:
            if events is not None:
                events.close()
        self._events = [None] * len(self.seeds)
        self._bar.close()
