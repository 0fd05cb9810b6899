"""The host side of a run: live progress, per-seed metrics.csv and checkpoints.

The jitted train calls `progress` and `evaluation` through jax.debug.callback, once
per seed under vmap, each with the run's key, which names the seed. Checkpoints are
written by a background thread so that the callback (and training) never waits on
disk; `close()` drains it, on every exit path.
"""
import csv
import math
import queue
import threading
from pathlib import Path
from typing import Sequence

import numpy as np
from tqdm import tqdm

from cosil_jax.checkpoint import CheckpointWriter
from cosil_jax.train import Reporter


class TrainingInterrupted(RuntimeError):
    """Raised inside a callback to stop a running jitted train (Ctrl-C)."""


class TrainingDiverged(FloatingPointError):
    """A NaN or infinity appeared in the training metrics."""


def _seed_key(key) -> tuple:
    return tuple(np.asarray(key).ravel().tolist())


class RunReporter:
    """Records a run of len(keys) seeds under `out_dir`/seed_<i>/."""

    def __init__(self, out_dir: Path, keys: Sequence, seeds: Sequence[int], total_env_steps: int,
                 progress_every: int, show_progress: bool = True):
        self.out_dir = Path(out_dir)
        self._index = {_seed_key(k): i for i, k in enumerate(keys)}
        self.seeds = list(seeds)
        self._steps = [0] * len(seeds)
        self._success = [math.nan] * len(seeds)
        self._csv = [None] * len(seeds)
        self.last_checkpoint = [None] * len(seeds)
        self.stop_requested = False
        self.error = None
        self._bar = tqdm(total=total_env_steps, unit="step", disable=not show_progress, dynamic_ncols=True,
                         desc="env steps")
        self._writers = [CheckpointWriter(self.seed_dir(i) / "checkpoints") for i in range(len(seeds))]
        self._queue: "queue.Queue" = queue.Queue()
        self._thread = threading.Thread(target=self._write_checkpoints, daemon=True)
        self._thread.start()
        self.reporter = Reporter(progress=self._progress, evaluation=self._evaluation, progress_every=progress_every)

    def seed_dir(self, i: int) -> Path:
        return self.out_dir / f"seed_{self.seeds[i]}"

    # -- callbacks (run on XLA's callback thread) --------------------------------------

    def _progress(self, key, env_steps) -> None:
        if self.stop_requested:
            raise TrainingInterrupted("training interrupted")
        i = self._index[_seed_key(key)]
        self._steps[i] = int(env_steps)
        self._bar.update(min(self._steps) - self._bar.n)

    def _evaluation(self, key, eval_index, record, params) -> None:
        i = self._index[_seed_key(key)]
        row = {name: float(np.asarray(value)) for name, value in record.items()}
        bad = [name for name, value in row.items() if not math.isfinite(value)]
        if bad:
            self.error = TrainingDiverged(
                f"seed {self.seeds[i]}: {', '.join(bad)} became NaN or infinite at env step "
                f"{int(row['env_steps'])}; the last finite checkpoint is kept in {self.seed_dir(i)}"
            )
            raise self.error
        self._write_row(i, row)
        self._queue.put((i, int(row["env_steps"]), params))
        self._success[i] = row["eval/success"]
        self._steps[i] = int(row["env_steps"])
        self._bar.set_postfix(eval_success=f"{np.nanmean(self._success):.2f}", refresh=False)
        self._bar.update(min(self._steps) - self._bar.n)
        if self.stop_requested:
            raise TrainingInterrupted("training interrupted")

    # -- host side ---------------------------------------------------------------------

    def _write_row(self, i: int, row: dict) -> None:
        if self._csv[i] is None:
            self.seed_dir(i).mkdir(parents=True, exist_ok=True)
            handle = open(self.seed_dir(i) / "metrics.csv", "w", newline="")
            writer = csv.DictWriter(handle, fieldnames=list(row))
            writer.writeheader()
            self._csv[i] = (handle, writer)
        handle, writer = self._csv[i]
        writer.writerow(row)
        handle.flush()

    def _write_checkpoints(self) -> None:
        while True:
            item = self._queue.get()
            if item is None:
                return
            i, step, params = item
            self._writers[i].save(step, params)
            self.last_checkpoint[i] = step

    def close(self) -> None:
        """Finishes pending checkpoints and closes files; safe to call more than once."""
        if self._thread.is_alive():
            self._queue.put(None)
            self._thread.join()
        for writer in self._writers:
            writer.close()
        for entry in self._csv:
            if entry is not None:
                entry[0].close()
        self._csv = [None] * len(self.seeds)
        self._bar.close()
