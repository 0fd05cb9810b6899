"""One writer per run directory (cosil_jax/tools/run_lock.py) and what run.json records of the
machine and packages (cosil_jax/tools/provenance.py)."""
import json
import os
import subprocess
import sys
from importlib import metadata

import pytest

from cosil_jax.tools import provenance, run_lock


def test_a_live_holder_is_named_and_refused_and_a_dead_ones_lock_is_taken_over(tmp_path, capsys):
    # A real second process holds the lock, as a running `cosil train` does.
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys, time; from cosil_jax.tools import run_lock\n"
         f"with run_lock.held({str(tmp_path)!r}):\n    print('held', flush=True); time.sleep(600)"],
        stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(run_lock.RunLocked, match=rf"is being written by process {holder.pid} on "):
            with run_lock.held(tmp_path):
                pass
    finally:
        holder.kill()
        holder.wait()
    # It died holding it: the file is left, naming it, and the next writer takes over.
    assert json.loads((tmp_path / "lock").read_text())["pid"] == holder.pid
    with run_lock.held(tmp_path):
        assert json.loads((tmp_path / "lock").read_text())["pid"] == os.getpid()
        assert f"taking over the lock of process {holder.pid}" in capsys.readouterr().err
        with pytest.raises(run_lock.RunLocked):  # also within one process: a second writer
            with run_lock.held(tmp_path):
                pass
    assert not (tmp_path / "lock").exists()  # released: nothing is left behind
    with run_lock.held(tmp_path):  # and a clean start says nothing
        pass
    assert "taking over" not in capsys.readouterr().err


def test_run_json_records_the_versions_and_the_cpu():
    record = provenance.describe()
    assert set(record["versions"]) == {"jax", "jaxlib", "flax", "optax", "mujoco", "mujoco-mjx", "brax", "gymnax",
                                       "orbax-checkpoint"}
    assert record["versions"]["jax"] == metadata.version("jax")
    assert record["versions"]["mujoco-mjx"] == metadata.version("mujoco-mjx")
    with open("/proc/cpuinfo") as cpuinfo:
        models = {line.split(":", 1)[1].strip() for line in cpuinfo if line.startswith("model name")}
    assert record["machine"]["cpu"] in models and record["machine"]["platform"] == "cpu"
