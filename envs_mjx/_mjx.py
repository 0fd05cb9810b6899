"""Loading MJCF assets into MJX, quietly.

mujoco prints "Failed to import warp" on import when NVIDIA Warp is absent; that
backend is irrelevant here, so the message is swallowed once, at import.

mujoco picks its OpenGL backend when it is imported; on Linux the offscreen renderer of
`cosil render` needs EGL (headless), so MUJOCO_GL defaults to egl here unless set. A
missing EGL only fails rendering, not simulation (mujoco then holds a placeholder).
"""
import contextlib
import io
import os
import sys
from importlib import resources

if sys.platform.startswith("linux"):
    os.environ.setdefault("MUJOCO_GL", "egl")

with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
    import mujoco
    from mujoco import mjx


def load_model(asset: str) -> tuple["mujoco.MjModel", "mjx.Model"]:
    """Returns the host MjModel and its device copy for an XML file in envs_mjx/assets."""
    path = resources.files("envs_mjx") / "assets" / asset
    mj_model = mujoco.MjModel.from_xml_path(os.fspath(path))
    return mj_model, mjx.put_model(mj_model, device=local_device())


def make_data(model: "mjx.Model") -> "mjx.Data":
    """mjx.make_data on this process's device."""
    return mjx.make_data(model, device=local_device())


def local_device():
    """This process's first device. MJX's default is jax.devices()[0], which in a
    multi-host run belongs to process 0, where no other process may place arrays."""
    import jax

    return jax.local_devices()[0]


__all__ = ["load_model", "mjx", "mujoco"]
