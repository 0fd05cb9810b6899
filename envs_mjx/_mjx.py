"""Loading MJCF assets into MJX, quietly.

mujoco prints "Failed to import warp" on import when NVIDIA Warp is absent; that
backend is irrelevant here, so the message is swallowed once, at import.

Layer: pieces.
"""
import contextlib
import io
import os
from importlib import resources

with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
    import mujoco
    from mujoco import mjx


def load_model(asset: str) -> tuple["mujoco.MjModel", "mjx.Model"]:
    """Returns the host MjModel and its device copy for an XML file in envs_mjx/assets."""
    path = resources.files("envs_mjx") / "assets" / asset
    mj_model = mujoco.MjModel.from_xml_path(os.fspath(path))
    return mj_model, mjx.put_model(mj_model)


__all__ = ["load_model", "mjx", "mujoco"]
