"""Shared, compiled-once fixtures: jit compile time dominates the suite on the CPU."""
import jax
import pytest

import cosil_jax as cj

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
    import numpy as np

    from cosil_jax.train import train_state_template

    return jax.tree.map(lambda x: np.zeros(x.shape, x.dtype), train_state_template(tiny_cfg))


def ctrl_c_at_second_evaluation(monkeypatch) -> None:
    """Makes the next run stop as Ctrl-C would, in the second evaluation of whichever
    run's callback comes first: that run has written its second row, checkpoint and
    state, the others not. On busy cores XLA may still call another run's callback
    before the stop takes effect; that run then stops without writing, as if the process
    had been killed there. monkeypatch.undo() ends it."""
    import threading

    from cosil_jax.reporting import RunReporter, TrainingInterrupted

    original = RunReporter._evaluation
    first = threading.Lock()  # held by the first run's second evaluation, in case callbacks run concurrently

    def evaluation(self, key, eval_index, record, state):
        if int(eval_index) == 1:
            if not first.acquire(blocking=False):
                raise TrainingInterrupted("training interrupted")
            self.stop_requested = True
        original(self, key, eval_index, record, state)

    monkeypatch.setattr(RunReporter, "_evaluation", evaluation)
