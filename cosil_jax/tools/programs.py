"""Compiled train programs, kept for the rest of the process: the same config run again
in one process (a notebook, a run started anew, the tests) is neither traced nor compiled.

A program is kept only where the config alone determines it: a built-in domain inside
XLA (a host env's instances live in its program; a registered factory can change under
the same name). The key is the whole config (seed included), the saved state expert's
digest, the evaluation it starts at, the progress period and the run layout. A kept
program's callbacks go through a Forwarder to the reporter of the run using it; one run
at a time uses it, and a second one started meanwhile gets its own. Why: docs/design.md#why-the-code-is-as-it-is.
"""
import threading
from collections import OrderedDict
from typing import Callable, Optional

import yaml

from cosil_jax import envs
from cosil_jax.core.config import Config
from cosil_jax.tools import launch
from cosil_jax.training import train
from cosil_jax.training.train import Reporter

KEEP = 8  # programs kept, the least recently used dropped first (each holds its executable)


class Forwarder:
    """Host callbacks traced into a kept program, forwarding to `target` (a Reporter)."""

    def __init__(self, progress_every: int):
        self.target: Optional[Reporter] = None
        self.busy = threading.Lock()
        self.reporter = Reporter(progress=self._progress, evaluation=self._evaluation, progress_every=progress_every,
                                 diverged=self._diverged)

    def _progress(self, *args):
        return self.target.progress(*args)

    def _diverged(self, *args):
        if self.target.diverged is not None:
            return self.target.diverged(*args)

    def _evaluation(self, *args):
        return self.target.evaluation(*args)


_kept: "OrderedDict[tuple, tuple[Callable, Forwarder]]" = OrderedDict()
_lock = threading.Lock()


def _key(cfg: Config, start_eval: int, progress_every: int, lay: launch.Layout) -> Optional[tuple]:
    if not envs.is_builtin_in_xla(cfg.env.name):
        return None
    config = yaml.safe_dump(cfg.to_dict(), sort_keys=True)
    return (config, envs.saved_expert_digest(cfg.env), start_eval, progress_every,
            lay.num_runs, lay.padded, lay.mesh is None)


class _Session:
    """The program of one run, and the reporter its callbacks reach while it runs."""

    def __init__(self, run: Callable, reporter: Reporter, key: Optional[tuple] = None,
                 forwarder: Optional[Forwarder] = None):
        self.run, self._reporter, self._key, self._forwarder = run, reporter, key, forwarder

    def __enter__(self) -> Callable:
        if self._forwarder is not None:
            self._forwarder.target = self._reporter
        return self.run

    def __exit__(self, error_type, *_) -> None:
        if self._forwarder is None:
            return
        if error_type is KeyboardInterrupt:
            # A second Ctrl-C: the computation may still run in its thread (cli.py), so its
            # callbacks keep this run's (closed) reporter and the program is not used again.
            with _lock:
                if _kept.get(self._key, (None, None))[1] is self._forwarder:
                    del _kept[self._key]
            return
        self._forwarder.target = None
        self._forwarder.busy.release()


def train_program(cfg: Config, reporter: Reporter, lay: launch.Layout, start_eval: int = 0) -> _Session:
    """`with train_program(cfg, reporter, lay, start_eval) as run: run(keys, states, hyper,
    run_ids)` runs launch.program(make_train(cfg, reporter, start_eval), lay), from the
    kept program of the same key where there is one that is free."""
    key = _key(cfg, start_eval, reporter.progress_every, lay)
    with _lock:
        kept = _kept.get(key) if key is not None else None
        if kept is not None and kept[1].busy.acquire(blocking=False):
            _kept.move_to_end(key)
            return _Session(kept[0], reporter, key, kept[1])
    if key is None or kept is not None:  # not keepable, or the kept one is running
        return _Session(launch.program(train.make_train(cfg, reporter, start_eval=start_eval), lay), reporter)
    forwarder = Forwarder(reporter.progress_every)
    forwarder.busy.acquire()
    run = launch.program(train.make_train(cfg, forwarder.reporter, start_eval=start_eval), lay)
    with _lock:
        _kept[key] = (run, forwarder)
        while len(_kept) > KEEP:
            _kept.popitem(last=False)
    return _Session(run, reporter, key, forwarder)

