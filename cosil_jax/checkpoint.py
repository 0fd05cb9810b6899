"""Orbax checkpoints of trained params, one directory of steps per seed.

Orbax writes each step into a temporary directory and renames it when complete, so an
interrupted save never replaces the last readable checkpoint.
"""
import logging
from pathlib import Path

import jax
import numpy as np
import orbax.checkpoint as ocp

# Orbax logs every save at INFO; the CLI's progress bar is the user's record.
logging.getLogger("absl").setLevel(logging.WARNING)


def _manager(directory: Path, read_only: bool = False) -> ocp.CheckpointManager:
    options = ocp.CheckpointManagerOptions(
        max_to_keep=2, enable_async_checkpointing=False, read_only=read_only, create=not read_only
    )
    return ocp.CheckpointManager(Path(directory).absolute(), options=options)


class CheckpointWriter:
    """Saves numbered checkpoints of one seed's params into `directory`."""

    def __init__(self, directory: Path):
        self._manager = _manager(directory)

    def save(self, step: int, params) -> None:
        params = jax.tree.map(np.asarray, params)
        self._manager.save(int(step), args=ocp.args.StandardSave(params))
        self._manager.wait_until_finished()

    def close(self) -> None:
        self._manager.close()


def latest_step(directory: Path):
    if not Path(directory).is_dir():
        return None
    return _manager(directory, read_only=True).latest_step()


def restore(directory: Path, template, step=None):
    """Params saved in `directory` (the latest step by default), shaped like `template`."""
    manager = _manager(directory, read_only=True)
    step = manager.latest_step() if step is None else step
    if step is None:
        raise FileNotFoundError(f"no checkpoint in {directory}")
    abstract = jax.tree.map(np.asarray, template)
    return manager.restore(step, args=ocp.args.StandardRestore(abstract))
