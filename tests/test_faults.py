"""Faults that end long runs, each injected into a real `cosil train` process: SIGKILL in
the middle of a checkpoint save, SIGTERM, a damaged checkpoint, a second writer, a full
disk, a dead host env worker, a NaN loss. What must survive is what was saved, and a
killed run resumed must equal the uninterrupted one (Car-Flag runs inside XLA, so bit for
bit). scripts/fault_injection.py repeats the SIGKILL at random points."""
import csv
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import jax
import numpy as np
import pytest

from cosil_jax import cli
from cosil_jax.storage import checkpoint
from cosil_jax.tools import resume
from cosil_jax.training.train import params_template, train_state_template
from cosil_jax.training.validate import load_config
from tests.conftest import TINY

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
HOOKS = Path(__file__).resolve().parent / "fault_hooks"
CONFIG = "configs/car_flag/cosil.yaml"
# Ten evaluations of the tiny run: a run long enough to stop in its middle.
FAULT = dict(TINY, **{"train.total_env_steps": 1600})
SETS = [f"--set={k}={v}" for k, v in FAULT.items()]


def cosil(*args, **env) -> subprocess.Popen:
    """A `cosil` process (the installed CLI's module), with extra environment variables."""
    environment = dict(os.environ, **env)
    return subprocess.Popen([sys.executable, "-m", "cosil_jax.cli", *args], cwd=ROOT, env=environment,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def finish(process: subprocess.Popen, timeout: float = 400) -> tuple:
    out, err = process.communicate(timeout=timeout)
    return process.returncode, out, err


def wait_for(condition, process: subprocess.Popen, timeout: float = 400) -> None:
    deadline = time.time() + timeout
    while not condition():
        if process.poll() is not None:
            raise AssertionError(f"the process ended first ({process.returncode}):\n{process.stderr.read()}")
        assert time.time() < deadline, "timed out"
        time.sleep(0.05)


def rows(run_dir: Path, seed: int = 0) -> list:
    """metrics.csv rows without the wall clock."""
    with open(run_dir / f"seed_{seed}" / "metrics.csv") as handle:
        return [{k: v for k, v in row.items() if k != "wall_seconds"} for row in csv.DictReader(handle)]


def saved_states(run_dir: Path) -> list:
    return checkpoint.all_steps(run_dir / "seed_0" / "resume")


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The uninterrupted run that every interrupted one must equal."""
    out = tmp_path_factory.mktemp("faults") / "reference"
    code, _, err = finish(cosil("train", CONFIG, "--out", str(out), "--no-progress", *SETS))
    assert code == 0, err
    assert len(rows(out)) == 10
    recorded = json.loads((out / "run.json").read_text())
    assert recorded["versions"]["jax"] and recorded["machine"]["cpu"]  # what the numbers depend on
    return out


def _damage(step_dir: Path, how: str) -> Path:
    """Flips bytes in (or truncates) the largest array file of a saved step."""
    # default/d/ holds the arrays orbax reads back (its per-process copies are not read).
    data = max((p for p in (step_dir / "default" / "d").iterdir() if p.is_file()), key=lambda p: p.stat().st_size)
    raw = bytearray(data.read_bytes())
    if how == "flip":
        for i in range(0, len(raw), 3):
            raw[i] ^= 0x55
        data.write_bytes(bytes(raw))
    else:
        data.write_bytes(bytes(raw[: len(raw) // 2]))
    return data


def test_sigkill_in_a_save_then_resume_equals_the_uninterrupted_run(tmp_path, reference):
    out, marker = tmp_path / "run", tmp_path / "paused"
    # Each evaluation saves the params, then the training state, and orbax completes each
    # save with two renames (its item's directory, then the step's): the 16th rename is the
    # one that would complete the training state of the 4th evaluation.
    process = cosil("train", CONFIG, "--out", str(out), "--no-progress", *SETS, PYTHONPATH=str(HOOKS),
                    COSIL_PAUSE_SAVE="16", COSIL_PAUSE_MARKER=str(marker))
    wait_for(marker.exists, process)
    unfinished = [p.name for p in (out / "seed_0" / "resume").iterdir() if ".orbax-checkpoint-tmp" in p.name]
    assert unfinished, "the save was not in progress"
    before = rows(out)
    os.kill(process.pid, signal.SIGKILL)
    process.wait(timeout=60)
    # keep=2; the 4th evaluation's state never completed (training ran on meanwhile).
    assert saved_states(out) == [1, 2] and len(before) >= 4
    assert (out / "lock").is_file()  # left by the dead writer
    code, printed, err = finish(cosil("resume", str(out), "--no-progress"))
    assert code == 0, err
    assert f"taking over the lock of process {process.pid}" in err
    assert "3 of 10 evaluations done" in printed
    assert rows(out) == rows(reference)  # nothing saved was lost, and the rest is recomputed identically
    assert before == rows(reference)[: len(before)]
    assert not [p for p in (out / "seed_0" / "resume").glob("*orbax-checkpoint-tmp*")]
    assert not (out / "lock").exists()


def test_sigterm_saves_and_a_damaged_state_resumes_from_the_one_before(tmp_path, reference, capsys):
    out = tmp_path / "run"
    sets = [f"--set={k}={v}" for k, v in dict(FAULT, **{"train.total_env_steps": 160 * 400}).items()]
    process = cosil("train", CONFIG, "--out", str(out), "--no-progress", *sets)
    wait_for(lambda: len(saved_states(out)) >= 2, process)
    # A second writer is refused while this one lives, naming it; nothing is changed.
    assert cli.main(["resume", str(out), "--no-progress"]) == 2
    assert f"is being written by process {process.pid}" in capsys.readouterr().err
    os.kill(process.pid, signal.SIGTERM)
    code, _, err = finish(process)
    assert code == 128 + signal.SIGTERM, err
    assert "interrupted (SIGTERM)" in err and f"cosil resume {out}" in err
    saved = saved_states(out)
    assert len(saved) == 2 and len(rows(out)) >= saved[-1] + 1
    # The newest training state and the newest params checkpoint are damaged on disk.
    bad_state = _damage(checkpoint.step_dir(out / "seed_0" / "resume", saved[-1]), "flip")
    params_steps = checkpoint.all_steps(out / "seed_0" / "checkpoints")
    bad_params = checkpoint.step_dir(out / "seed_0" / "checkpoints", params_steps[-1])
    _damage(bad_params, "truncate")
    # eval names the damaged checkpoint and evaluates the one before it.
    assert cli.main(["eval", str(out), "--episodes", "4"]) == 0
    captured = capsys.readouterr()
    assert f"the checkpoint {bad_params} cannot be read" in captured.err
    assert f"checkpoint at {params_steps[-2]} env steps" in captured.out
    # The damaged state is refused (by orbax, or by the digest where orbax reads it without
    # complaint); resume names it and continues from the state saved before it.
    template = train_state_template(load_config(out / "config.yaml"))
    with pytest.raises(checkpoint.CorruptCheckpoint, match="damaged"):
        checkpoint.restore(out / "seed_0" / "resume", template, step=saved[-1])
    point, _ = resume.plan(out)
    assert point.start_eval == saved[0] + 1
    assert str(bad_state.parents[2]) in capsys.readouterr().err


def test_a_full_disk_stops_the_run_and_keeps_the_last_checkpoint(tmp_path):
    disk = tmp_path / "small"
    disk.mkdir()
    # A params checkpoint of this run takes about 100 KB of a tmpfs, a training state at
    # most 350 KB (2026-12-21), and the last two states are kept: 900 KB fill up in the
    # middle of the run, during the save of a training state.
    size_kb = 900
    subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size_kb}k", "tmpfs", str(disk)], check=True)
    try:
        out = disk / "run"
        code, _, err = finish(cosil("train", CONFIG, "--out", str(out), "--no-progress", *SETS))
        assert code == 1, err
        # One line names the seed, the step and the cause: the disk fills in the save of a
        # checkpoint or, when the checkpoint thread's save just fits, in the write of the
        # next metrics row; which one comes first depends on the machine's load. Orbax's
        # threads write their own tracebacks to the same stream, and one left without its
        # newline can run into the start of ours, so the line is searched, not matched.
        said = r"error: seed 0: (saving the checkpoint|writing the metrics) of env step \d+ .*No space left on device"
        ours = [line for line in err.splitlines() if re.search(said, line)]
        assert len(ours) == 1, err[-3000:]
        cfg = load_config(out / "config.yaml")
        step, params, damaged = checkpoint.restore_latest_good(out / "seed_0" / "checkpoints", params_template(cfg))
        assert not damaged and 0 < step < 1600 + 320
        assert all(np.isfinite(x).all() for x in jax.tree.leaves(params))
        point, _ = resume.plan(out)  # and it can be resumed (on a disk with room)
        assert 1 <= point.start_eval < 10
    finally:
        subprocess.run(["umount", str(disk)], check=True)


def _children(pid: int) -> list:
    found = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            text = (task / "children").read_text().split()
        except FileNotFoundError:  # the thread ended meanwhile
            continue
        found += [int(c) for c in text]
    return found


def test_a_killed_host_env_worker_stops_the_run_with_its_error(tmp_path):
    out = tmp_path / "run"
    sets = dict(TINY, **{"env.kwargs": "{expert: none, num_workers: 1}", "train.total_env_steps": 160 * 400})
    process = cosil("train", "configs/lunarlander_p/sac.yaml", "--out", str(out), "--no-progress",
                    *[f"--set={k}={v}" for k, v in sets.items()])
    wait_for(lambda: checkpoint.latest_step(out / "seed_0" / "checkpoints") is not None, process)
    workers = _children(process.pid)
    assert workers, "no env worker process"
    for worker in workers:
        os.kill(worker, signal.SIGKILL)
    code, _, err = finish(process)
    assert code == 1, err
    # JAX logs the callback's traceback; the run's own last words name the env's error.
    assert "error: the run stopped: EnvError: environment worker 0 died" in err, err[-2000:]
    cfg = load_config(out / "config.yaml")
    step, _, damaged = checkpoint.restore_latest_good(out / "seed_0" / "checkpoints", params_template(cfg))
    assert not damaged and step > 0
    point, _ = resume.plan(out)
    assert point.start_eval >= 1


def test_a_nan_loss_stops_the_run_at_that_update_and_names_it(tmp_path):
    out = tmp_path / "run"
    # A learning rate this large overflows the critic within a few updates.
    sets = dict(FAULT, **{"algo.critic_lr": "1.0e+30"})
    code, _, err = finish(cosil("train", CONFIG, "--out", str(out), "--no-progress",
                                *[f"--set={k}={v}" for k, v in sets.items()]))
    assert code == 1, err
    assert "train/critic_loss" in err and "became NaN or infinite in an update before env step" in err
    assert (out / "diverged.txt").is_file()
    assert cli.main(["resume", str(out)]) == 2


def test_ctrl_c_across_the_processes_layout_then_resume_equals_one_process(tmp_path, reference):
    # Two seeds in two pinned processes (cosil_jax/tools/local_processes.py), stopped by Ctrl-C
    # in the middle and resumed in that layout; seed 0 against the one-process reference.
    out = tmp_path / "two"
    process = cosil("train", CONFIG, "--seeds", "2", "--layout", "processes", "--out", str(out), "--no-progress",
                    *SETS)
    wait_for(lambda: len(saved_states(out)) >= 2, process)
    process.send_signal(signal.SIGINT)
    code, printed, err = finish(process)
    assert code == 128 + signal.SIGINT, err
    assert "layout: 2 processes, one pinned to each CPU core, of 1, 1 vmapped runs" in printed
    assert "interrupted (SIGINT)" in err and "Shutdown barrier" not in err
    assert json.loads((out / "run.json").read_text())["layout"]["processes"] == 2
    assert 2 <= len(rows(out, 1)) < 10
    code, printed, err = finish(cosil("resume", str(out), "--layout", "processes", "--no-progress"))
    assert code == 0, err
    assert "layout: 2 processes" in printed
    got, want = rows(out, 0), rows(reference, 0)
    assert len(got) == len(want) == 10 and list(got[0]) == list(want[0])
    for a, b in zip(got, want):  # the same run vmapped with another, on 2 devices: float rounding only
        # The length bucket is the program's, shared by its runs (the longer of the two
        # seeds' episodes), not the run's: padding that changes no number.
        assert float(a.pop("train/sequence_rows")) >= float(b.pop("train/sequence_rows"))
        np.testing.assert_allclose([float(v) for v in a.values()], [float(v) for v in b.values()],
                                   rtol=1e-4, atol=1e-5)
    assert len(rows(out, 1)) == 10 and rows(out, 1) != rows(out, 0)
    assert not (out / "lock").exists()
