"""Orbax checkpoints, one directory of numbered steps per seed and kind: trained params
(steps are env steps) and whole training states to resume from (steps are evaluations).

Orbax writes each step into a temporary directory and renames it when complete, so an
interrupted save never replaces the last readable checkpoint; a killed save leaves only
that temporary directory, which orbax ignores and `remove_unfinished` deletes. Orbax does
not notice damaged data (a truncated array file restored without error here), so each
step directory also holds the sha256 of its arrays, written after the save completed and
checked by `restore`: a damaged checkpoint is a CorruptCheckpoint that names its
directory, never numbers handed on.
"""
import hashlib
import logging
import os
import re
import shutil
from pathlib import Path

import jax
import numpy as np
import orbax.checkpoint as ocp

# Orbax logs every save at INFO; the CLI's progress bar is the user's record.
logging.getLogger("absl").setLevel(logging.WARNING)
# ...and warns each time a directory is opened read-only, which is how every checkpoint
# is read here (a run of 4 seeds printed 24 such lines before resuming).
logging.getLogger("absl").addFilter(
    lambda record: not str(record.msg).startswith("Given directory is read only")
)


DIGEST_NAME = "cosil_sha256.txt"  # in each step directory


class CorruptCheckpoint(ValueError):
    """A saved step that cannot be read, or whose arrays differ from what was saved."""


def _digest(tree) -> str:
    """sha256 of the tree's arrays: shapes, dtypes and bytes, in flattening order."""
    digest = hashlib.sha256()
    for leaf in jax.tree.leaves(tree):
        leaf = np.ascontiguousarray(leaf)
        digest.update(f"{leaf.shape}{leaf.dtype.str}".encode())
        digest.update(leaf.tobytes())
    return digest.hexdigest()


def step_dir(directory: Path, step: int) -> Path:
    return Path(directory).absolute() / str(int(step))


def _manager(directory: Path, read_only: bool = False, keep=None) -> ocp.CheckpointManager:
    # A reader keeps and saves nothing; saying so avoids orbax's warnings that it overrode
    # max_to_keep and save_interval_steps for a read-only manager.
    # Each process reads and writes its checkpoints alone: in a multi-host run only process
    # 0 saves (cosil_jax/tools/launch.py), so orbax must not wait for the others at a barrier.
    me = jax.process_index()
    options = ocp.CheckpointManagerOptions(
        max_to_keep=None if read_only else keep, save_interval_steps=0 if read_only else 1,
        enable_async_checkpointing=False, read_only=read_only, create=not read_only,
        multiprocessing_options=ocp.options.MultiprocessingOptions(primary_host=me, active_processes={me}),
    )
    return ocp.CheckpointManager(Path(directory).absolute(), options=options)


class CheckpointWriter:
    """Saves numbered checkpoints of one seed's tree (params, or a TrainState) into
    `directory`, keeping the last `keep` of them (None: all)."""

    def __init__(self, directory: Path, keep=None):
        self._manager = _manager(directory, keep=keep)

    def save(self, step: int, tree) -> None:
        # Orbax refuses zero-size arrays (an MJX state has some); `restore` recreates them.
        tree = jax.tree.map(lambda x: np.asarray(x) if np.size(x) else None, tree)
        self._manager.save(int(step), args=ocp.args.StandardSave(tree))
        self._manager.wait_until_finished()
        # Written after orbax's rename, by rename too: a step without it (killed in
        # between, or saved before digests were kept) is read unchecked.
        target = step_dir(self._manager.directory, step) / DIGEST_NAME
        partial = target.with_suffix(".tmp")
        partial.write_text(_digest(tree) + "\n")
        os.replace(partial, target)

    def close(self) -> None:
        self._manager.close()


def latest_step(directory: Path):
    if not Path(directory).is_dir():
        return None
    return _manager(directory, read_only=True).latest_step()


def all_steps(directory: Path) -> list:
    """The steps saved in `directory`, ascending ([] when there is none)."""
    if not Path(directory).is_dir():
        return []
    return sorted(_manager(directory, read_only=True).all_steps())


def remove_unfinished(directory: Path) -> list:
    """Deletes the temporary directories of saves that never completed (a process killed
    mid-save); returns their names. Only the run's writer may call it (cosil_jax/tools/run_lock.py)."""
    if not Path(directory).is_dir():
        return []
    unfinished = [p for p in Path(directory).iterdir() if p.is_dir() and ".orbax-checkpoint-tmp" in p.name]
    for path in unfinished:
        shutil.rmtree(path, ignore_errors=True)
    return [p.name for p in unfinished]


def delete_after(directory: Path, step: int) -> None:
    """Removes the checkpoints of steps after `step` (outputs a resumed run recomputes)."""
    if not Path(directory).is_dir():
        return
    manager = _manager(directory)
    for later in [s for s in manager.all_steps() if s > step]:
        manager.delete(later)
    manager.close()


def _first_difference(message: str):
    """The first path where orbax found the saved tree and the template to differ, from its
    error message, or None for another error. Orbax words it two ways: a saved subtree the
    template lacks ("structures do not match", then every differing subtree with its
    metadata), or a template path the saved tree lacks (then the saved tree's every key)."""
    if "structures do not match" in message:
        return next((line.rstrip(":") for line in message.splitlines()[1:] if line and not line[0].isspace()), "?")
    missing = re.search(r"Target path \(([^)]*)\) not found in metadata_tree", message)
    if missing:
        return ".".join(part.strip().strip("'\"") for part in missing.group(1).split(",") if part.strip())
    return None


def restore(directory: Path, template, step=None):
    """The tree saved in `directory` (the latest step by default) as numpy arrays, shaped
    like `template` (arrays or jax.ShapeDtypeStruct)."""
    manager = _manager(directory, read_only=True)
    step = manager.latest_step() if step is None else step
    if step is None:
        raise FileNotFoundError(f"no checkpoint in {directory}")
    abstract = jax.tree.map(lambda x: jax.ShapeDtypeStruct(np.shape(x), x.dtype) if np.size(x) else None, template)
    where = step_dir(directory, step)
    try:
        restored = manager.restore(step, args=ocp.args.StandardRestore(abstract))
    except Exception as error:  # orbax and tensorstore raise many kinds for a damaged file
        differs = _first_difference(str(error)) if isinstance(error, ValueError) else None
        if differs is not None:
            raise ValueError(f"the checkpoint at step {step} in {directory} holds another tree than this code "
                             f"expects (it differs at {differs}; was it saved by another version of cosil-jax?)") from None
        cause = (str(error).splitlines() or [""])[0]
        cause = cause if len(cause) <= 400 else cause[:400] + " ..."
        raise CorruptCheckpoint(f"the checkpoint {where} cannot be read, it is damaged "
                                f"({type(error).__name__}: {cause})") from None
    recorded = where / DIGEST_NAME
    if recorded.is_file() and recorded.read_text().strip() != _digest(restored):
        raise CorruptCheckpoint(f"the checkpoint {where} is damaged: its arrays differ from those saved there "
                                f"(their sha256 is in {recorded})")
    saved_shapes = [np.shape(x) for x in jax.tree.leaves(restored)]
    wanted = [np.shape(x) for x in jax.tree.leaves(abstract)]
    if saved_shapes != wanted:  # orbax would hand them back as saved
        bad = next((a, b) for a, b in zip(saved_shapes, wanted) if a != b)
        raise ValueError(f"the checkpoint at step {step} in {directory} does not fit this config: an array of shape "
                         f"{bad[0]} where {bad[1]} is expected (was the config or the code changed?)")
    # Zero-size leaves come back as None; an empty (None) node of the template stays None.
    return jax.tree.map(lambda r, t: np.zeros(np.shape(t), t.dtype) if r is None and t is not None else r,
                        restored, template, is_leaf=lambda x: x is None)


def restore_latest_good(directory: Path, template):
    """(step, tree, damaged) for the newest checkpoint in `directory` that reads back
    whole, and the CorruptCheckpoint errors of the newer ones passed over. Raises
    FileNotFoundError when there is none, and the newest error when none is whole."""
    damaged = []
    for step in reversed(all_steps(directory)):
        try:
            return step, restore(directory, template, step=step), damaged
        except CorruptCheckpoint as error:
            damaged.append(error)
    if damaged:
        raise damaged[0]
    raise FileNotFoundError(f"no checkpoint in {directory}")
