"""Grids of shape-free hyper-parameters as one program, and runs sharded over devices.

The 2-device case runs in a subprocess: XLA's CPU device count is fixed when jax starts
(XLA_FLAGS=--xla_force_host_platform_device_count=2).
"""
import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import cosil_jax as cj
from cosil_jax.core.hyper import TRACEABLE, check_traceable
from cosil_jax.tools import grid as grid_lib
from tests.conftest import TINY, ctrl_c_at_first_evaluation, ctrl_c_at_second_evaluation

ROOT = Path(__file__).resolve().parents[1]
DBARS = (1.0, 0.3)  # the config's own Dbar first
# One length bucket: every update of a vmapped program runs the bucket of the longest
# episode sampled by any of its runs, so with several buckets a run's float rounding
# depends on which other runs share its program (seeds alike); with one it cannot.
GRID_TINY = dict(TINY, **{"train.length_buckets": 1})


@pytest.fixture(scope="module")
def grid_cfg():
    cfg = cj.load_config("configs/car_flag/cosil.yaml", GRID_TINY)
    assert cfg.algo.Dbar == DBARS[0]
    return cfg


@pytest.fixture(scope="module")
def tiny_grid(grid_cfg):
    """Dbar in DBARS x seeds 3 and 4, as one vmapped program with Dbar traced."""
    keys = jnp.stack([jax.random.PRNGKey(s) for _ in DBARS for s in (3, 4)])
    hyper = {"Dbar": jnp.repeat(jnp.asarray(DBARS, jnp.float32), 2)}
    return jax.device_get(jax.jit(jax.vmap(cj.make_train(grid_cfg)))(keys, None, hyper))


@pytest.mark.slow
def test_a_grid_point_equals_the_standalone_run_bit_for_bit(grid_cfg, tiny_grid):
    # The grid's first point has the config's own Dbar: the same numbers as the plain
    # vmapped run of the same seeds, in which Dbar is a constant of the program.
    keys = jnp.stack([jax.random.PRNGKey(3), jax.random.PRNGKey(4)])
    alone = jax.device_get(jax.jit(jax.vmap(cj.make_train(grid_cfg)))(keys))
    for name, values in alone.metrics.items():
        np.testing.assert_array_equal(tiny_grid.metrics[name][:2], values, err_msg=name)
    for a, b in zip(jax.tree.leaves(tiny_grid.params), jax.tree.leaves(alone.params)):
        np.testing.assert_array_equal(a[:2], b)
    # The second point trained with its own Dbar: alpha's target moved, so alpha differs.
    assert not np.allclose(tiny_grid.metrics["train/alpha"][2:], alone.metrics["train/alpha"])


def _tiny_sets() -> list:
    return [arg for key, value in GRID_TINY.items() for arg in ("--set", f"{key}={json.dumps(value)}")]


@pytest.mark.slow
def test_an_interrupted_sweep_resumes_to_the_same_numbers(tmp_path, tiny_grid, monkeypatch, capsys):
    from cosil_jax import cli

    out = tmp_path / "sweep"
    command = ["sweep", "configs/car_flag/cosil.yaml", "--grid", "algo.Dbar=1.0,0.3", "--seeds", "2",
               "--set", "seed=3", *_tiny_sets(), "--out", str(out), "--no-progress"]
    ctrl_c_at_first_evaluation(monkeypatch)  # stopped before any point saved anything
    assert cli.main(command) == 130
    monkeypatch.undo()
    ctrl_c_at_second_evaluation(monkeypatch)  # the resume starts anew; its runs then stand at one or two
    assert cli.main(["resume", str(out), "--no-progress"]) == 130
    monkeypatch.undo()
    assert "0 evaluations done" in capsys.readouterr().out
    assert not (out / "sweep.md").exists()
    assert cli.main(["resume", str(out), "--no-progress"]) == 0
    assert "1 evaluations done" in capsys.readouterr().out
    for p, point in enumerate(("Dbar=1", "Dbar=0.3")):
        for s, seed in enumerate((3, 4)):
            recorded = _metrics_csv(out / point / f"seed_{seed}" / "metrics.csv")
            for name, values in tiny_grid.metrics.items():
                np.testing.assert_allclose(recorded[name], values[2 * p + s], rtol=1e-6, err_msg=f"{point} {seed} {name}")
    rows = (out / "sweep.md").read_text().splitlines()
    assert [row.split(" | ")[0] for row in rows[2:]] == ["| Dbar=1", "| Dbar=0.3"]
    assert cli.main(["resume", str(out)]) == 0  # finished: the table is rebuilt, nothing runs


def _metrics_csv(path: Path) -> dict:
    with open(path) as handle:
        rows = list(csv.DictReader(handle))
    return {name: np.array([float(row[name]) for row in rows]) for name in rows[0]}


@pytest.mark.slow
def test_cosil_sweep_on_two_devices_pads_and_matches_one_device(tmp_path, tiny_grid):
    # 3 grid points x 1 seed = 3 runs on 2 devices: one padding run, dropped.
    out = tmp_path / "sweep"
    sets = _tiny_sets()
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2")
    result = subprocess.run(
        [sys.executable, "-m", "cosil_jax.cli", "sweep", "configs/car_flag/cosil.yaml", "--grid", "algo.Dbar=1.0,0.3,0.6",
         "--seeds", "1", "--set", "seed=3", *sets, "--out", str(out), "--no-progress"],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=900)
    assert result.returncode == 0, result.stderr[-3000:]
    assert "3 runs on 2 devices" in result.stdout and "1 padding run(s)" in result.stdout
    for point, row in (("Dbar=1", 0), ("Dbar=0.3", 2)):  # tiny_grid's rows of seed 3
        layout = json.loads((out / point / "run.json").read_text())["layout"]
        assert layout == {"devices": 2, "processes": 1, "mesh": {"runs": 2}, "padded_runs": 1}
        recorded = _metrics_csv(out / point / "seed_3" / "metrics.csv")
        for name, values in tiny_grid.metrics.items():
            # Each device multiplies its own share of the runs: float rounding only.
            np.testing.assert_allclose(recorded[name], values[row], rtol=1e-4, atol=1e-5, err_msg=f"{point} {name}")
    assert sorted(p.name for p in out.iterdir() if p.is_dir()) == ["Dbar=0.3", "Dbar=0.6", "Dbar=1"]
    table = (out / "sweep.md").read_text().splitlines()
    assert table[0].startswith("| grid point |") and len(table) == 2 + 3
    assert (out / "curves.png").stat().st_size > 5_000
    assert json.loads((out / "Dbar=0.6" / "summary.json").read_text())["seeds"] == [3]


def test_grid_parsing_and_names():
    grid = grid_lib.parse_grid(["algo.Dbar=0,0.5", "algo.actor_lr=1e-3,3e-4"])
    assert grid == {"algo.Dbar": [0.0, 0.5], "algo.actor_lr": [1e-3, 3e-4]}
    points = grid_lib.points(grid)
    assert len(points) == 4 and points[1] == {"algo.Dbar": 0.0, "algo.actor_lr": 3e-4}
    assert grid_lib.point_name(points[1]) == "Dbar=0,actor_lr=0.0003"


@pytest.mark.parametrize("texts, message", [
    (["network.rnn_size=16,32"], "change no shape"),
    (["algo.dbar=0,1"], "unknown setting"),
    (["algo.name=sac,cosil"], "Sweepable: algo.gamma"),
    (["algo.Dbar=0,abc"], "is not a number"),
    (["algo.Dbar=0,0"], "listed twice"),
    (["algo.Dbar=0", "algo.Dbar=1"], "given twice"),
    (["algo.Dbar"], "must look like KEY=v1,v2"),
    ([], "at least one --grid"),
])
def test_grid_refuses_what_one_program_cannot_sweep(texts, message):
    with pytest.raises(cj.ConfigError, match=message):
        grid_lib.parse_grid(texts)


def test_every_traceable_setting_is_a_float_field_of_algo():
    import dataclasses
    import typing

    hints = typing.get_type_hints(cj.core.config.AlgoConfig)
    assert {f.name for f in dataclasses.fields(cj.core.config.AlgoConfig)} >= set(TRACEABLE)
    assert all(hints[name] is float for name in TRACEABLE)
    check_traceable([f"algo.{name}" for name in TRACEABLE])
