"""What a run ran on: the versions of the packages that shape its numbers, and the machine.

The same config and seed give other numbers on another CPU model or with other releases
of jax or mujoco (training amplifies float differences), so run.json records both.
"""
import platform
from importlib import metadata
from pathlib import Path

import jax

# The distributions whose releases change a run's numbers or its saved files.
PACKAGES = ("jax", "jaxlib", "flax", "optax", "mujoco", "mujoco-mjx", "brax", "gymnax", "orbax-checkpoint")


def versions() -> dict:
    """{distribution: version}, None for one that is not installed."""
    found = {}
    for name in PACKAGES:
        try:
            found[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            found[name] = None
    return found


def cpu_model() -> str:
    """The CPU's model name from /proc/cpuinfo (Linux), else what platform reports."""
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.is_file():
        for line in cpuinfo.read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    return platform.processor() or platform.machine()


def machine() -> dict:
    """The CPU model, and the accelerator's device kind when JAX runs on one."""
    device = jax.devices()[0]
    record = {"cpu": cpu_model(), "platform": device.platform}
    if device.platform != "cpu":
        record["device"] = device.device_kind
    return record


def describe() -> dict:
    """For run.json."""
    return {"versions": versions(), "machine": machine()}
