"""Fault injection for tests/test_faults.py, loaded only by the `cosil` processes those
tests start (their PYTHONPATH names this folder): with COSIL_PAUSE_SAVE=N set, the Nth
checkpoint save of the process stops after orbax has written its temporary directory and
before the rename that completes it, and touches the file COSIL_PAUSE_MARKER, so that a
test can SIGKILL the process in the middle of a save.
"""
import os

if os.environ.get("COSIL_PAUSE_SAVE"):
    import asyncio
    from pathlib import Path

    from orbax.checkpoint._src.path import atomicity

    _pause_at = int(os.environ["COSIL_PAUSE_SAVE"])
    _original = atomicity.AtomicRenameTemporaryPath.finalize
    _count = [0]

    async def _finalize(self, *args, **kwargs):
        _count[0] += 1
        if _count[0] == _pause_at:
            Path(os.environ["COSIL_PAUSE_MARKER"]).write_text("paused in a save\n")
            await asyncio.sleep(3600)  # killed here
        return await _original(self, *args, **kwargs)

    atomicity.AtomicRenameTemporaryPath.finalize = _finalize
