"""The command line: run directory, metrics, checkpoints, interruption, divergence."""
import csv
import json
import threading
import time

import jax
import numpy as np
import pytest

from cosil_jax import cli
from cosil_jax.storage import checkpoint
from cosil_jax.tools.reporting import CheckpointFailed, RunReporter, TrainingDiverged
from tests.conftest import TINY

SETS = [f"--set={k}={v}" for k, v in TINY.items()]


def _rows(path):
    with open(path) as handle:
        return list(csv.DictReader(handle))


def test_checkpoint_round_trip(tmp_path, tiny_out):
    writer = checkpoint.CheckpointWriter(tmp_path / "ck")
    writer.save(10, tiny_out.params)
    writer.save(20, jax.tree.map(lambda x: x * 0, tiny_out.params))
    writer.close()
    assert checkpoint.latest_step(tmp_path / "ck") == 20
    restored = checkpoint.restore(tmp_path / "ck", tiny_out.params, step=10)
    for a, b in zip(jax.tree.leaves(restored), jax.tree.leaves(tiny_out.params)):
        np.testing.assert_array_equal(a, b)
    # Trees as a TrainState has them: empty nodes, and zero-size arrays orbax cannot store.
    tree = {"w": np.arange(3.0), "none": None, "empty": np.zeros((0, 4), np.int32)}
    writer = checkpoint.CheckpointWriter(tmp_path / "odd")
    writer.save(1, tree)
    writer.close()
    template = {"w": jax.ShapeDtypeStruct((3,), np.float64), "none": None, "empty": np.zeros((0, 4), np.int32)}
    restored = checkpoint.restore(tmp_path / "odd", template)
    assert restored["none"] is None and restored["empty"].shape == (0, 4) and restored["empty"].dtype == np.int32
    np.testing.assert_array_equal(restored["w"], tree["w"])
    # A checkpoint of other shapes (another config) is refused, not handed back as saved.
    with pytest.raises(ValueError, match=r"does not fit this config: an array of shape \(3,\) where \(4,\)"):
        checkpoint.restore(tmp_path / "odd", dict(template, w=jax.ShapeDtypeStruct((4,), np.float64)))
    # A tree of another layout (a resume state saved by other code) is refused with the
    # path where it differs, not with orbax's dump of every differing subtree.
    writer = checkpoint.CheckpointWriter(tmp_path / "layout")
    writer.save(1, {"w": np.arange(3.0), "dropped": {"a": np.arange(2.0)}})
    writer.close()
    with pytest.raises(ValueError, match=r"differs at dropped\.a; was it saved by another version"):
        checkpoint.restore(tmp_path / "layout", {"w": jax.ShapeDtypeStruct((3,), np.float64), "dropped": {}})
    # ...and the other way round: the code expects a field the saved tree lacks (an env
    # whose state gained a field, as Bumps-1D's withheld_step on 2026-12-16).
    added = {"w": jax.ShapeDtypeStruct((3,), np.float64), "dropped": {"a": jax.ShapeDtypeStruct((2,), np.float64)},
             "info": {"withheld_step": jax.ShapeDtypeStruct((), np.int32)}}
    with pytest.raises(ValueError, match=r"differs at info\.withheld_step; was it saved by another version"):
        checkpoint.restore(tmp_path / "layout", added)


@pytest.mark.slow
def test_train_interrupt_then_eval(tmp_path, monkeypatch, capsys):
    # Ctrl-C arrives during the first evaluation: training stops at once, and what was
    # written (config, first metrics row, first checkpoint) stays readable.
    original = RunReporter._evaluation

    def evaluation_then_ctrl_c(self, *args):
        self.stop_requested = True
        original(self, *args)

    monkeypatch.setattr(RunReporter, "_evaluation", evaluation_then_ctrl_c)
    out = tmp_path / "run"
    code = cli.main(["train", "configs/car_flag/cosil.yaml", "--out", str(out), "--no-progress", *SETS])
    assert code == 130
    rows = _rows(out / "seed_0" / "metrics.csv")
    assert len(rows) == 1 and float(rows[0]["env_steps"]) == 320 + 160  # warm-up + one period
    assert checkpoint.latest_step(out / "seed_0" / "checkpoints") == 480
    assert json.loads((out / "run.json").read_text())["seeds"] == [0]
    capsys.readouterr()
    assert cli.main(["eval", str(out), "--episodes", "8"]) == 0
    printed = capsys.readouterr().out
    assert "seed 0 (checkpoint at 480 env steps): success" in printed and "over 8 episodes" in printed
    # The checkpoint renders; one that was never saved is refused by name.
    assert cli.main(["render", str(out), "--out", str(tmp_path / "ep.gif")]) == 0
    assert (tmp_path / "ep.gif").stat().st_size > 0
    assert cli.main(["render", str(out), "--checkpoint", "999", "--out", str(tmp_path / "x.gif")]) == 2
    assert "--checkpoint 999: seed 0 has checkpoints at [480] env steps" in capsys.readouterr().err
    # A second run into the same directory is refused rather than overwriting it.
    assert cli.main(["train", "configs/car_flag/cosil.yaml", "--out", str(out), *SETS]) == 2
    assert checkpoint.latest_step(out / "seed_0" / "checkpoints") == 480


@pytest.mark.slow
def test_a_second_run_of_the_same_program_reuses_its_compile(tmp_path, monkeypatch):
    # The run above (Ctrl-C in its first evaluation) has left this program compiled.
    from cosil_jax.training import train

    args = ["train", "configs/car_flag/cosil.yaml", "--no-progress", *SETS]
    assert cli.main([*args, "--out", str(tmp_path / "a")]) == 0
    built = []
    make_train = train.make_train
    monkeypatch.setattr(train, "make_train", lambda *a, **k: built.append(a) or make_train(*a, **k))
    assert cli.main([*args, "--out", str(tmp_path / "b")]) == 0
    assert built == []  # neither traced nor compiled again
    # The kept program's callbacks reached the second run's reporter, with the same numbers.
    a, b = (_rows(tmp_path / run / "seed_0" / "metrics.csv") for run in "ab")
    assert len(a) == len(b) == 2
    for row_a, row_b in zip(a, b):
        assert {k: v for k, v in row_a.items() if k != "wall_seconds"} == {
            k: v for k, v in row_b.items() if k != "wall_seconds"}
    assert checkpoint.latest_step(tmp_path / "b" / "seed_0" / "checkpoints") == 640


def test_only_programs_that_the_config_determines_are_kept(tmp_path):
    import cosil_jax as cj
    from cosil_jax.tools import launch, programs

    cfg = cj.load_config("configs/car_flag/cosil.yaml", TINY)
    one = launch.layout(1)
    key = programs._key(cfg, 0, 1, one)
    assert key is not None
    # Another setting, start, progress period or run count: another program.
    other = cj.load_config("configs/car_flag/cosil.yaml", dict(TINY, **{"train.batch_size": 8}))
    assert len({key, programs._key(other, 0, 1, one), programs._key(cfg, 1, 1, one), programs._key(cfg, 0, 2, one),
                programs._key(cfg, 0, 1, launch.layout(2))}) == 5
    # A host env's instances live in its program; a registered factory can change.
    assert programs._key(cj.load_config("configs/lunarlander_p/cosil.yaml"), 0, 1, one) is None
    cj.envs.register_env("car_flag_copy", lambda: cj.make_env("car_flag"))
    try:
        copy = cj.load_config("configs/car_flag/cosil.yaml", dict(TINY, **{"env.name": "car_flag_copy"}))
        assert programs._key(copy, 0, 1, one) is None
    finally:
        cj.envs._REGISTRY.pop("car_flag_copy")


def test_a_program_left_running_by_a_second_ctrl_c_is_not_used_again():
    from cosil_jax.tools import programs
    from cosil_jax.training.train import Reporter

    forwarder = programs.Forwarder(progress_every=1)
    forwarder.busy.acquire()
    programs._kept[("test",)] = ("run", forwarder)
    closed = Reporter(progress=None, evaluation=None, progress_every=1)
    try:
        with pytest.raises(KeyboardInterrupt):
            with programs._Session("run", closed, ("test",), forwarder):
                raise KeyboardInterrupt
        # Dropped, still busy, and its callbacks still reach the closed run's reporter.
        assert ("test",) not in programs._kept and forwarder.target is closed and forwarder.busy.locked()
        programs._kept[("test",)] = ("run", forwarder)
        forwarder.busy.release()
        forwarder.busy.acquire()
        with programs._Session("run", closed, ("test",), forwarder):
            pass  # a normal end frees it for the next run
        assert programs._kept[("test",)][1] is forwarder and forwarder.target is None and not forwarder.busy.locked()
    finally:
        programs._kept.pop(("test",), None)


def test_nan_metrics_stop_training_and_keep_the_last_checkpoint(tmp_path, tiny_state):
    key = jax.random.PRNGKey(0)
    reporter = RunReporter(tmp_path, [key], [0], total_env_steps=100, progress_every=1, show_progress=False)
    good = {"env_steps": 50, "eval/success": 0.5, "train/critic_loss": 1.0}
    reporter._evaluation(key, 0, good, tiny_state)
    with pytest.raises(TrainingDiverged, match=r"train/critic_loss became NaN or infinite at env step 100"):
        reporter._evaluation(key, 1, dict(good, env_steps=100, **{"train/critic_loss": float("nan")}), tiny_state)
    reporter.close()
    assert checkpoint.latest_step(tmp_path / "seed_0" / "checkpoints") == 50
    assert len(_rows(tmp_path / "seed_0" / "metrics.csv")) == 1


def test_a_resumed_run_refuses_a_metrics_file_with_other_columns(tmp_path, tiny_state):
    (tmp_path / "seed_0").mkdir()
    (tmp_path / "seed_0" / "metrics.csv").write_text("env_steps,eval/success\n50,0.5\n")
    key = jax.random.PRNGKey(0)
    reporter = RunReporter(tmp_path, [key], [0], total_env_steps=100, progress_every=1, show_progress=False,
                           resumed_at_steps=50)
    with pytest.raises(ValueError, match="has the columns"):
        reporter._evaluation(key, 1, {"env_steps": 100, "eval/success": 0.5, "train/q": 1.0}, tiny_state)
    reporter.close()
    assert reporter.error is not None
    assert (tmp_path / "seed_0" / "metrics.csv").read_text() == "env_steps,eval/success\n50,0.5\n"


def test_a_diverged_run_is_not_resumed(tmp_path, capsys):
    import shutil

    shutil.copy("configs/car_flag/cosil.yaml", tmp_path / "config.yaml")
    (tmp_path / "run.json").write_text(json.dumps({"seeds": [0]}))
    (tmp_path / "diverged.txt").write_text("seed 0: train/critic_loss became NaN or infinite at env step 100\n")
    assert cli.main(["resume", str(tmp_path)]) == 2
    assert "training diverged (seed 0: train/critic_loss became NaN" in capsys.readouterr().err


def test_a_failing_checkpoint_stops_training_with_its_cause(tmp_path, tiny_state, monkeypatch):
    def disk_full(self, step, tree):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(checkpoint.CheckpointWriter, "save", disk_full)
    key = jax.random.PRNGKey(0)
    reporter = RunReporter(tmp_path, [key], [0], total_env_steps=100, progress_every=1, show_progress=False)
    reporter._evaluation(key, 0, {"env_steps": 50, "eval/success": 0.5}, tiny_state)
    reporter._thread.join(timeout=30)  # the writer stops at its first failure
    with pytest.raises(CheckpointFailed, match="env step 50 .*No space left on device"):
        reporter._evaluation(key, 1, {"env_steps": 100, "eval/success": 0.5}, tiny_state)
    reporter.close()
    assert len(_rows(tmp_path / "seed_0" / "metrics.csv")) == 1


def test_a_stuck_checkpoint_stops_training_and_close_does_not_wait_for_it(tmp_path, tiny_state, monkeypatch):
    release = threading.Event()

    def stuck(self, step, tree):
        release.wait()

    monkeypatch.setattr(checkpoint.CheckpointWriter, "save", stuck)
    key = jax.random.PRNGKey(0)
    reporter = RunReporter(tmp_path, [key], [0], total_env_steps=100, progress_every=1, show_progress=False,
                           save_timeout=1.5)
    reporter._evaluation(key, 0, {"env_steps": 50, "eval/success": 0.5}, tiny_state)
    time.sleep(1.0)  # a pause (as kill -STOP) uses no CPU time: not taken for stuck
    reporter._evaluation(key, 1, {"env_steps": 100, "eval/success": 0.5}, tiny_state)
    busy = time.process_time()
    while time.process_time() - busy < 1.6:  # training goes on, the save does not end
        pass
    with pytest.raises(CheckpointFailed, match=r"env step 50 .* has not finished in 1.5 s.*cosil resume"):
        reporter._evaluation(key, 2, {"env_steps": 150, "eval/success": 0.5}, tiny_state)
    assert "in stuck" in (tmp_path / "stuck_checkpoint.txt").read_text()  # where the writer waits
    started = time.time()
    reporter.close()  # found stuck already: not waited for again
    assert time.time() - started < 1.0
    reporter.close()
    assert isinstance(reporter.error, CheckpointFailed)
    assert len(_rows(tmp_path / "seed_0" / "metrics.csv")) == 2
    release.set()


def test_close_gives_up_on_a_save_that_hangs_after_the_last_evaluation(tmp_path, tiny_state, monkeypatch):
    release = threading.Event()
    monkeypatch.setattr(checkpoint.CheckpointWriter, "save", lambda self, step, tree: release.wait())
    key = jax.random.PRNGKey(0)
    reporter = RunReporter(tmp_path, [key], [0], total_env_steps=100, progress_every=1, show_progress=False,
                           save_timeout=0.5)
    reporter._evaluation(key, 0, {"env_steps": 50, "eval/success": 0.5}, tiny_state)
    started = time.time()
    reporter.close()  # waits save_timeout wall seconds, then reports the hang
    assert 0.5 <= time.time() - started < 3.0
    assert isinstance(reporter.error, CheckpointFailed) and "env step 50" in str(reporter.error)
    release.set()


def test_bad_config_is_reported_before_anything_is_written(tmp_path, capsys):
    out = tmp_path / "run"
    assert cli.main(["train", "configs/car_flag/cosil.yaml", "--out", str(out), "--set", "train.batch_size=-1"]) == 2
    assert "train.batch_size must be positive" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.slow
def test_real_ctrl_c_stops_a_running_train(tmp_path):
    # SIGINT to the process, as a terminal's Ctrl-C sends it, while the jitted run is busy.
    import os
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "run"
    sets = dict(TINY, **{"train.total_env_steps": 160 * 400})  # far longer than the test waits
    command = [sys.executable, "-m", "cosil_jax.cli", "train", "configs/car_flag/cosil.yaml", "--out", str(out),
               "--no-progress"] + [f"--set={k}={v}" for k, v in sets.items()]
    process = subprocess.Popen(command, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.time() + 240
        while checkpoint.latest_step(out / "seed_0" / "checkpoints") is None:
            assert process.poll() is None and time.time() < deadline, process.stderr.read()
            time.sleep(0.5)
        os.kill(process.pid, signal.SIGINT)
        assert process.wait(timeout=120) == 130
    finally:
        process.kill()
    assert "interrupted (SIGINT); last checkpoints" in process.stderr.read()
    step = checkpoint.latest_step(out / "seed_0" / "checkpoints")
    assert step is not None and step < 160 * 400
    rows = _rows(out / "seed_0" / "metrics.csv")
    assert float(rows[-1]["env_steps"]) >= step


def _tensorboard_scalars(directory):
    """{tag: [(step, value)]} read back from the event files (TFRecord framing: an 8-byte
    length, its 4-byte CRC, the Event proto, its 4-byte CRC)."""
    import struct

    from tensorboardX.proto import event_pb2

    scalars = {}
    for path in sorted(directory.glob("events.out.tfevents.*")):
        data = path.read_bytes()
        offset = 0
        while offset < len(data):
            (length,) = struct.unpack("<Q", data[offset:offset + 8])
            event = event_pb2.Event.FromString(data[offset + 12: offset + 12 + length])
            offset += 12 + length + 4
            for value in event.summary.value:
                scalars.setdefault(value.tag, []).append((event.step, value.simple_value))
    return scalars


def test_tensorboard_events_hold_the_metrics_rows_per_seed(tmp_path, tiny_state):
    keys = [jax.random.PRNGKey(0), jax.random.PRNGKey(1)]
    reporter = RunReporter(tmp_path, keys, [0, 1], total_env_steps=100, progress_every=1, show_progress=False)
    for step, success in ((50, 0.25), (100, 0.75)):
        for i, key in enumerate(keys):
            reporter._evaluation(key, step // 50 - 1, {"env_steps": step, "eval/success": success + i / 10}, tiny_state)
    reporter.close()
    for i in (0, 1):
        scalars = _tensorboard_scalars(tmp_path / f"seed_{i}" / "tensorboard")
        assert scalars["eval/success"] == [(50, pytest.approx(0.25 + i / 10)), (100, pytest.approx(0.75 + i / 10))]
        assert [step for step, _ in scalars["wall_seconds"]] == [50, 100]
        assert "env_steps" not in scalars  # it is the step axis
