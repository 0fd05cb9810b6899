"""Shared, compiled-once fixtures: jit compile time dominates the suite on the CPU.

The tests come in two tiers: `python -m pytest -q` runs the fast one (pyproject.toml
deselects the tests marked slow), `python -m pytest -q -m slow` the slow one (CLI runs end
to end in their own processes, learning, multi-device, fault injection).

Both xdist workers share one JAX persistent compilation cache for the session, so a
program that two test files compile (the same config's pure make_train, whatever jit
wraps it) is compiled once. JAX keeps only programs without host callbacks there, which
is every pure make_train of an env inside XLA.
"""
import os
import shutil
import tempfile

import jax
import numpy as np
import pytest

import cosil_jax as cj

CACHE_VARIABLE = "COSIL_TEST_COMPILATION_CACHE"


def pytest_configure(config):
    if not hasattr(config, "workerinput") and CACHE_VARIABLE not in os.environ:
        # The controller makes the folder; the workers it starts inherit the variable.
        os.environ[CACHE_VARIABLE] = tempfile.mkdtemp(prefix="cosil-jax-compile-cache-")
        config._cosil_cache_owner = True
    jax.config.update("jax_compilation_cache_dir", os.environ[CACHE_VARIABLE])
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
    # Each `cosil` command of a test runs in one process (cosil_jax/tools/local_processes.py),
    # unless the test is about the layout of several.
    os.environ["COSIL_LAYOUT"] = "one"


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items):
    """Under `--dist loadgroup` (the slow tier's command), the tests that share a module-scoped
    fixture (a compiled program, a finished run) run on one worker, so it is built once,
    and every other test is scheduled on its own, which keeps the two workers equally busy.
    Under loadfile (the fast tier) the groups are unused. (pytest keeps an item's fixture
    definitions in the private `_fixtureinfo`; pytest 8 and 9 have it.)"""
    for item in items:
        shared = sorted(name for name, defs in item._fixtureinfo.name2fixturedefs.items()
                        if defs and defs[-1].scope == "module")
        if shared:
            item.add_marker(pytest.mark.xdist_group(f"{item.module.__name__}:{'+'.join(shared)}"))


def pytest_unconfigure(config):
    if getattr(config, "_cosil_cache_owner", False):
        shutil.rmtree(os.environ.pop(CACHE_VARIABLE), ignore_errors=True)

# A run small enough to compile and finish in seconds, with every part of the loop
# exercised: 2 vmapped envs, warm-up, updates every iteration, 2 evaluations.
TINY = {
    "network.rnn_size": 16,
    "network.head_sizes": [16, 16],
    "network.obs_embed": 8,
    "network.action_embed": 4,
    "train.total_env_steps": 320,
    "train.eval_every": 160,
    "train.num_envs": 2,
    "train.steps_per_iteration": 2,
    "train.updates_per_step": 0.25,
    "train.batch_size": 4,
    "train.random_init_episodes": 2,
    "train.num_eval_episodes": 4,
    "train.length_buckets": 2,
}


@pytest.fixture(scope="session")
def tiny_cfg():
    return cj.load_config("configs/car_flag/cosil.yaml", TINY)


@pytest.fixture(scope="session")
def tiny_train(tiny_cfg):
    return jax.jit(cj.make_train(tiny_cfg))


@pytest.fixture(scope="session")
def tiny_out(tiny_train):
    return jax.device_get(tiny_train(jax.random.PRNGKey(3)))


@pytest.fixture(scope="session")
def car_flag():
    return cj.make_env("car_flag")


@pytest.fixture(scope="session")
def tiny_state(tiny_cfg):
    """A TrainState of tiny_cfg's shapes (zeros), for host-side code that receives one."""
    from cosil_jax.training.train import train_state_template

    return jax.tree.map(lambda x: np.zeros(x.shape, x.dtype), train_state_template(tiny_cfg))


def ctrl_c_at_second_evaluation(monkeypatch) -> None:
    """Makes the next run stop as Ctrl-C would, in the second evaluation of whichever
    run's callback comes first: that run has written its second row, checkpoint and
    state, the others not. On busy cores XLA may still call another run's callback
    before the stop takes effect; that run then stops without writing, as if the process
    had been killed there. monkeypatch.undo() ends it."""
    import threading

    from cosil_jax.tools.reporting import RunReporter, TrainingInterrupted

    original = RunReporter._evaluation
    first = threading.Lock()  # held by the first run's second evaluation, in case callbacks run concurrently

    def evaluation(self, key, eval_index, record, state):
        if int(eval_index) == 1:
            if not first.acquire(blocking=False):
                raise TrainingInterrupted("training interrupted")
            self.stop_requested = True
        original(self, key, eval_index, record, state)

    monkeypatch.setattr(RunReporter, "_evaluation", evaluation)


def ctrl_c_at_first_evaluation(monkeypatch) -> None:
    """Makes the next run stop as Ctrl-C during its compile would: at the first evaluation,
    before any run writes a row, checkpoint or state. monkeypatch.undo() ends it."""
    from cosil_jax.tools.reporting import RunReporter, TrainingInterrupted

    def evaluation(self, key, eval_index, record, state):
        self.stop_requested = True
        raise TrainingInterrupted("training interrupted")

    monkeypatch.setattr(RunReporter, "_evaluation", evaluation)


def assert_rows_close(path_a, path_b):
    """Two metrics.csv files of three evaluations hold the same rows to float tolerance
    (wall_seconds aside)."""
    a = np.genfromtxt(path_a, delimiter=",", names=True)
    b = np.genfromtxt(path_b, delimiter=",", names=True)
    assert a.dtype.names == b.dtype.names and a.shape == b.shape == (3,)
    for name in a.dtype.names:
        if name != "wall_seconds":
            np.testing.assert_allclose(a[name], b[name], rtol=1e-3, atol=1e-5, err_msg=name)


def stop_and_continue(command: list, algo: str, monkeypatch, capsys) -> None:
    """Runs a `cosil compare` command that Ctrl-C stops in its second evaluation, then the
    same command, which continues the unfinished run of `algo`."""
    from cosil_jax import cli

    ctrl_c_at_second_evaluation(monkeypatch)
    assert cli.main(command) == 130
    monkeypatch.undo()
    capsys.readouterr()
    assert cli.main(command) == 0
    assert f"{algo}: continuing the unfinished run" in capsys.readouterr().out
