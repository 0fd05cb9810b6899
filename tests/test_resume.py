"""Resuming an unfinished run: from the TrainState saved after an evaluation, the rest of
the run is the same, bit for bit, as if it had never stopped."""
import csv
import json
from pathlib import Path

import jax
import numpy as np
import pytest
import yaml

import cosil_jax as cj
from cosil_jax import cli
from cosil_jax.cli import run_dirs
from cosil_jax.storage import checkpoint
from cosil_jax.tools import resume
from cosil_jax.tools.reporting import TrainingInterrupted
from cosil_jax.training.train import Reporter, TrainState, train_state_template
from tests.conftest import TINY, ctrl_c_at_first_evaluation, ctrl_c_at_second_evaluation

THREE_EVALS = {**TINY, "train.total_env_steps": 480}


def _assert_trees_equal(a, b):
    assert jax.tree.structure(a) == jax.tree.structure(b)
    for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


def _recorder():
    """A reporter that keeps the TrainState of every evaluation, by index."""
    states = {}

    def keep(key, index, record, state):
        states[int(index)] = jax.tree.map(np.asarray, state)

    return Reporter(progress=lambda key, steps: None, evaluation=keep), states


@pytest.mark.slow
def test_train_from_a_saved_state_equals_the_uninterrupted_run():
    cfg = cj.load_config("configs/car_flag/cosil.yaml", THREE_EVALS)
    recorder, states = _recorder()
    key = jax.random.PRNGKey(5)
    full = jax.device_get(jax.jit(cj.make_train(cfg, recorder))(key))
    assert sorted(states) == [0, 1, 2]
    saved = states[0]  # as a resumed process restores it: numpy arrays
    resumed = jax.device_get(jax.jit(cj.make_train(cfg, start_eval=1))(key, saved))
    _assert_trees_equal(resumed.params, full.params)
    _assert_trees_equal(resumed.metrics, jax.tree.map(lambda x: x[1:], full.metrics))
    # The template a restore uses has the saved state's exact shapes and dtypes.
    template = train_state_template(cfg)
    assert isinstance(template, TrainState)
    assert [(x.shape, x.dtype) for x in jax.tree.leaves(template)] == \
        [(x.shape, x.dtype) for x in jax.tree.leaves(saved)]
    with pytest.raises(ValueError, match="continues one"):
        cj.make_train(cfg, start_eval=1)(key)
    with pytest.raises(cj.ConfigError, match="start_eval 3 is outside this run's 3 evaluations"):
        cj.make_train(cfg, start_eval=3)


@pytest.mark.slow
def test_a_host_env_resumes_with_fresh_instances_and_the_buffer_kept():
    # LunarLander's Box2D worlds cannot be saved: the resumed run restarts every env, so
    # each running episode is dropped and its slot refilled from a fresh reset.
    cfg = cj.load_config("configs/lunarlander_p/sac.yaml", dict(TINY, **{"env.kwargs": {"expert": "none"}}))
    key = jax.random.PRNGKey(2)
    recorder, states = _recorder()
    full = jax.device_get(jax.jit(cj.make_train(cfg, recorder))(key))
    saved = states[0]
    recorder, resumed_states = _recorder()
    resumed = jax.device_get(jax.jit(cj.make_train(cfg, recorder, start_eval=1))(key, saved))
    np.testing.assert_array_equal(resumed.metrics["env_steps"], full.metrics["env_steps"][1:])
    assert np.isfinite(resumed.metrics["train/critic_loss"]).all() and (resumed.metrics["eval/return"] != 0).all()
    before, after = saved.collector.buffer, resumed_states[1].collector.buffer
    finished = np.flatnonzero(before.length)
    assert finished.size > 0
    np.testing.assert_array_equal(after.length[finished], before.length[finished])
    np.testing.assert_array_equal(after.obs[finished], before.obs[finished])
    running = saved.collector.slot
    assert not np.allclose(after.obs[running, 0], before.obs[running, 0])  # new episodes from a new reset


def _rows(path):
    with open(path) as handle:
        return [{k: v for k, v in row.items() if k != "wall_seconds"} for row in csv.DictReader(handle)]


@pytest.mark.slow
def test_cli_resume_after_ctrl_c_equals_an_uninterrupted_run(tmp_path, monkeypatch, capsys):
    sets = [f"--set={k}={v}" for k, v in THREE_EVALS.items()]
    common = ["train", "configs/car_flag/cosil.yaml", "--seeds", "2", "--no-progress", *sets]
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    assert cli.main([*common, "--out", str(whole)]) == 0
    # A finished run keeps its params checkpoints but not the states kept for resuming.
    assert not (whole / "seed_0" / "resume").exists()
    assert checkpoint.latest_step(whole / "seed_1" / "checkpoints") == 320 + 480  # warm-up + three periods

    # Ctrl-C in the second evaluation of whichever seed's callback runs first: that seed
    # has written its second row, checkpoint and state, the other not. The resume must
    # start after evaluation 0 and recompute what the first seed wrote after it.
    ctrl_c_at_second_evaluation(monkeypatch)
    assert cli.main([*common, "--out", str(cut)]) == 130
    monkeypatch.undo()
    assert "`cosil resume" in capsys.readouterr().err
    rows = {seed: len(_rows(cut / f"seed_{seed}" / "metrics.csv")) for seed in (0, 1)}
    ahead = max(rows, key=rows.get)
    assert sorted(rows.values()) == [1, 2]
    assert checkpoint.all_steps(cut / f"seed_{ahead}" / "resume") == [0, 1]
    assert checkpoint.all_steps(cut / f"seed_{1 - ahead}" / "resume") == [0]

    assert cli.main(["resume", str(cut), "--no-progress"]) == 0
    assert "1 of 3 evaluations done" in capsys.readouterr().out
    for seed in (0, 1):
        assert _rows(cut / f"seed_{seed}" / "metrics.csv") == _rows(whole / f"seed_{seed}" / "metrics.csv")
        assert checkpoint.all_steps(cut / f"seed_{seed}" / "checkpoints") == \
            checkpoint.all_steps(whole / f"seed_{seed}" / "checkpoints")
    summary = {k: v for k, v in json.loads((cut / "summary.json").read_text()).items() if k != "wall_seconds"}
    assert summary == {k: v for k, v in json.loads((whole / "summary.json").read_text()).items()
                       if k != "wall_seconds"}
    with open(cut / "seed_0" / "metrics.csv") as handle:
        walls = [float(row["wall_seconds"]) for row in csv.DictReader(handle)]
    assert walls == sorted(walls) and walls[0] > 0

    # Stopped before the first evaluation (during the compile, say): nothing was saved, and
    # the resume starts the run from the beginning, to the uninterrupted run's numbers.
    early = tmp_path / "early"
    ctrl_c_at_first_evaluation(monkeypatch)
    assert cli.main([*common, "--out", str(early)]) == 130
    monkeypatch.undo()
    assert "before the first evaluation, so nothing was saved" in capsys.readouterr().err
    assert not any((early / f"seed_{seed}" / "metrics.csv").exists() for seed in (0, 1))
    assert cli.main(["resume", str(early), "--no-progress"]) == 0
    assert "starts from the beginning" in capsys.readouterr().out
    for seed in (0, 1):
        assert _rows(early / f"seed_{seed}" / "metrics.csv") == _rows(whole / f"seed_{seed}" / "metrics.csv")

    # Nothing left to resume: a clear error, and the finished run is untouched.
    assert cli.main(["resume", str(cut)]) == 2
    assert "holds a finished run" in capsys.readouterr().err
    assert cli.main(["resume", str(tmp_path / "nothing")]) == 2
    assert "is not a run directory" in capsys.readouterr().err


def _expert_copy(tmp_path, name):
    import shutil

    from cosil_jax.envs.state_expert import packaged_expert_dir

    # shutil.copy gives the copies new modification times: the digest must not read them.
    return Path(shutil.copytree(packaged_expert_dir("lunarlander"), tmp_path / name, copy_function=shutil.copy))


def test_the_expert_digest_follows_the_saved_weights_and_config_not_their_place(tmp_path):
    from cosil_jax.envs.state_expert import expert_digest, packaged_expert_dir

    packaged = expert_digest(packaged_expert_dir("lunarlander"))
    copy = _expert_copy(tmp_path, "copy")
    (copy / "expert.json").write_text("{}")  # the evaluation report is not part of the expert
    assert expert_digest(copy) == packaged
    weights = max((p for p in (copy / "checkpoints").rglob("*") if p.is_file()), key=lambda p: p.stat().st_size)
    data = bytearray(weights.read_bytes())
    data[len(data) // 2] ^= 1
    weights.write_bytes(bytes(data))
    assert expert_digest(copy) != packaged
    other_config = _expert_copy(tmp_path, "config")
    (other_config / "config.yaml").write_text((other_config / "config.yaml").read_text() + "\n# edited\n")
    assert expert_digest(other_config) != packaged


def test_a_run_of_another_saved_expert_is_neither_resumed_nor_reused(tmp_path, capsys):
    """Replacing the packaged expert mid-run must not silently train the rest with the
    new one (it happened by hand once, docs/reliability.md)."""
    cfg = cj.load_config("configs/lunarlander_p/cosil.yaml")
    run_dir = tmp_path / "cosil"
    run_dir.mkdir()
    (run_dir / "config.yaml").write_text(yaml.safe_dump(cfg.to_dict(), sort_keys=False))
    (run_dir / "seed_0").mkdir()
    (run_dir / "seed_0" / "metrics.csv").write_text("env_steps,eval/return\n2800,28.0\n")
    written = {p: p.read_bytes() for p in run_dir.rglob("*") if p.is_file()}

    (run_dir / "run.json").write_text(json.dumps({"seeds": [0], "expert_sha256": "0" * 64}))
    written[run_dir / "run.json"] = (run_dir / "run.json").read_bytes()
    assert cli.main(["resume", str(run_dir)]) == 2
    assert "was trained with another state expert (sha256 000000000000 in run.json" in capsys.readouterr().err
    with pytest.raises(cj.ConfigError, match="another state expert"):
        run_dirs.run_status(run_dir, cfg, 1)  # what compare and train-expert ask before reusing a run
    assert {p: p.read_bytes() for p in run_dir.rglob("*") if p.is_file()} == written

    # The expert it was trained with, or a run written before digests were kept: accepted.
    current = cj.envs.saved_expert_digest(cfg.env)
    for record in ({"seeds": [0], "expert_sha256": current}, {"seeds": [0]}):
        (run_dir / "run.json").write_text(json.dumps({**record, "rules": resume.RULES}))
        assert run_dirs.run_status(run_dir, cfg, 1) == "unfinished"
    # Recurrent SAC never reads mu(s): its runs record no expert, and no expert change stops
    # them, not even one whose run.json has a digest (written before SAC stopped recording one).
    assert resume.expert_digest_of_run(cfg) == current
    sac = cj.load_config("configs/lunarlander_p/sac.yaml")
    assert resume.expert_digest_of_run(sac) is None
    (run_dir / "config.yaml").write_text(yaml.safe_dump(sac.to_dict(), sort_keys=False))
    (run_dir / "run.json").write_text(json.dumps({"seeds": [0], "expert_sha256": "0" * 64}))
    assert run_dirs.run_status(run_dir, sac, 1) == "unfinished"


@pytest.mark.parametrize("config,refused", [
    ("car_flag/sac", "Car-Flag's zone rule"),  # the task changed, whatever the algorithm
    ("bumps_1d/cosil", "Bumps-1D's withheld-reward rule"),
    ("lunarlander_p/cosil", "the continuous D"),  # imitates with a continuous D
    ("lunarlander_p/sac", None),  # reads no D, on a task that did not change
    ("bumps_2d/cosil", None),  # the discrete D (cross entropy) did not change
])
def test_a_run_under_older_task_rules_is_neither_resumed_nor_reused(tmp_path, capsys, config, refused):
    # config.yaml does not show a changed default or task rule: run.json's "rules" does.
    cfg = cj.load_config(f"configs/{config}.yaml")
    run_dir = tmp_path / "run"
    (run_dir / "seed_0").mkdir(parents=True)
    (run_dir / "config.yaml").write_text(yaml.safe_dump(cfg.to_dict(), sort_keys=False))
    (run_dir / "seed_0" / "metrics.csv").write_text("env_steps,eval/return\n2800,28.0\n")
    digest = resume.expert_digest_of_run(cfg)
    old = {"seeds": [0], **({"expert_sha256": digest} if digest else {})}
    (run_dir / "run.json").write_text(json.dumps(old))  # written before "rules" was kept
    written = {p: p.read_bytes() for p in run_dir.rglob("*") if p.is_file()}
    if refused is None:
        assert run_dirs.run_status(run_dir, cfg, 1) == "unfinished"
    else:
        assert cli.main(["resume", str(run_dir)]) == 2
        err = capsys.readouterr().err
        assert "was trained under the rules before 2026-12-16" in err and refused in err
        with pytest.raises(cj.ConfigError, match=refused):
            run_dirs.run_status(run_dir, cfg, 1)  # what compare asks before reusing a run
        assert {p: p.read_bytes() for p in run_dir.rglob("*") if p.is_file()} == written
    # Recorded under today's rules: accepted.
    (run_dir / "run.json").write_text(json.dumps({**old, "rules": resume.RULES}))
    assert run_dirs.run_status(run_dir, cfg, 1) == "unfinished"


def test_a_missing_expert_directory_is_named_before_anything_is_written(tmp_path, capsys):
    out = tmp_path / "run"
    assert cli.main(["train", "configs/lunarlander_p/cosil.yaml", "--out", str(out),
                     "--set", f"env.kwargs={{expert: {tmp_path / 'nowhere'}}}"]) == 2
    assert "nowhere is not an expert directory (no config.yaml); train one with" in capsys.readouterr().err
    assert not (out / "run.json").exists()


@pytest.mark.parametrize("error,logged", [(TrainingInterrupted("stop"), False), (ValueError("a bug"), True)])
def test_a_deliberate_stop_prints_no_callback_traceback(error, logged, caplog):
    # JAX logs the traceback of an exception raised in a debug callback; a Ctrl-C stop
    # (raised on purpose, reported by the CLI in one line) must not flood the terminal,
    # while a real error in a callback keeps its traceback.
    def raise_it(_):
        raise error

    with pytest.raises(Exception):
        jax.block_until_ready(jax.jit(lambda x: jax.debug.callback(raise_it, x) or x)(1.0))
    failed = [r for r in caplog.records if "jax.debug.callback failed" in r.getMessage()]
    assert bool(failed) == logged


@pytest.mark.slow
def test_a_run_directory_written_before_the_layer_folders_still_resumes(tmp_path, capsys):
    """tests/data/run_before_the_layer_folders: a tiny Car-Flag COSIL run (TINY, 480 env
    steps, 3 evaluations) written by the package when its modules were flat (commit
    e297403), stopped by Ctrl-C in its second evaluation."""
    import shutil

    run = Path(shutil.copytree(Path(__file__).parent / "data" / "run_before_the_layer_folders", tmp_path / "run"))
    before = _rows(run / "seed_0" / "metrics.csv")
    assert cli.main(["resume", str(run), "--no-progress"]) == 0
    assert "2 of 3 evaluations done" in capsys.readouterr().out
    after = _rows(run / "seed_0" / "metrics.csv")
    assert len(after) == 3 and after[:2] == before
    assert float(after[2]["env_steps"]) == 800 and np.isfinite(float(after[2]["train/critic_loss"]))
    assert checkpoint.all_steps(run / "seed_0" / "checkpoints") == [480, 640, 800]
    assert (run / "summary.json").is_file() and not (run / "seed_0" / "resume").exists()
