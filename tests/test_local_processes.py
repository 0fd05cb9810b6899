"""The local layout: one pinned process per core for several runs on a CPU
(cosil_jax/tools/local_processes.py). Here the choice and the supervisor, with stand-in
processes, and two real jax processes of which one reaches the program late;
tests/test_faults.py runs `cosil train` itself in this layout."""
import os
import signal
import subprocess
import sys
import time

import pytest

from cosil_jax.tools import local_processes as lp


def test_the_choice_one_process_per_core_on_a_cpu_for_several_runs(monkeypatch):
    monkeypatch.setattr(lp, "cores", lambda: [0, 1])
    assert lp.choose("auto", 4, "cpu") == (2, "one process per CPU core")
    assert lp.choose("auto", 3, "cpu")[0] == 2  # 2 runs and 1: launch.py pads the second device
    assert lp.choose("auto", 1, "cpu") == (1, "one run")
    assert lp.choose("auto", 4, "gpu") == (1, "one GPU takes every run")
    assert lp.choose("one", 4, "cpu") == (1, "--layout one")
    assert lp.choose("processes", 4, "gpu")[0] == 2
    monkeypatch.setattr(lp, "cores", lambda: [0, 1, 2, 3, 4, 5, 6, 7])
    assert lp.choose("auto", 3, "cpu")[0] == 3  # never more processes than runs
    monkeypatch.setattr(lp, "cores", lambda: [3])  # taskset -c 3
    assert lp.choose("processes", 4, "cpu") == (1, "one CPU core")
    with pytest.raises(ValueError, match="unknown layout 'many'; valid: auto, one, processes"):
        lp.choose("many", 4, "cpu")
    assert lp.describe(2, 5, "") == ("layout: 2 processes, one pinned to each CPU core, of 3, 2 vmapped runs "
                                     "(--layout one: a single process)")


# A stand-in for `cosil`: records its arguments and core, then waits; SIGINT makes process
# 0 exit 130 as a stopped run does, and process 1 ignores it (it would wait in a collective).
# (It loads the module by its path: the package's imports would take most of the test.)
LOAD = (f"import importlib.util; spec = importlib.util.spec_from_file_location('lp', {lp.__file__!r}); "
        "local_processes = importlib.util.module_from_spec(spec); spec.loader.exec_module(local_processes)")
STAND_IN = LOAD + r"""
import json, os, signal, sys, time
local_processes.pin()
i = int(sys.argv[sys.argv.index("--process-id") + 1])
out = sys.argv[1]
signal.signal(signal.SIGINT, (lambda *a: sys.exit(130)) if i == 0 else signal.SIG_IGN)
with open(f"{out}/{i}.json", "w") as f:
    json.dump({"argv": sys.argv[1:], "cores": sorted(os.sched_getaffinity(0)),
               "started": os.environ[local_processes.STARTED_VARIABLE]}, f)
if sys.argv[2] == "fail" and i == 1:
    print("process 1 says: the env exploded")
    sys.exit(3)
if sys.argv[2] == "finish":
    sys.exit(0)
time.sleep(60)
"""


def _supervise(tmp_path, mode, processes=2):
    script = tmp_path / "stand_in.py"
    script.write_text(STAND_IN)
    return lp.supervise([str(tmp_path), mode], processes, command=[sys.executable, str(script)], grace_seconds=5)


def _records(tmp_path, processes=2):
    import json

    return [json.loads((tmp_path / f"{i}.json").read_text()) for i in range(processes)]


@pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2, reason="needs 2 cores")
def test_each_process_gets_the_multi_host_flags_and_its_own_core(tmp_path):
    assert _supervise(tmp_path, "finish") == 0
    first, second = _records(tmp_path)
    port = first["argv"][first["argv"].index("--coordinator") + 1]
    assert port.startswith("localhost:") and port in second["argv"]
    assert first["argv"][-4:] == ["--num-processes", "2", "--process-id", "0"]
    assert second["argv"][-4:] == ["--num-processes", "2", "--process-id", "1"]
    cores = sorted(os.sched_getaffinity(0))
    assert (first["cores"], second["cores"]) == ([cores[0]], [cores[1]])
    assert first["started"] == second["started"]  # one default run directory name


def test_a_failing_process_ends_the_others_and_its_output_is_shown(tmp_path, capsys):
    start = time.monotonic()
    assert _supervise(tmp_path, "fail") == 3
    assert time.monotonic() - start < 30  # process 0 did not sleep its 60 s
    assert "process 1 of the run failed" in capsys.readouterr().err


def test_ctrl_c_goes_to_process_0_and_the_others_are_ended(tmp_path):
    # The supervisor in its own process, as a user's terminal runs it.
    script = tmp_path / "stand_in.py"
    script.write_text(STAND_IN)
    supervisor = subprocess.Popen([sys.executable, "-c", (
        f"import sys; {LOAD}; lp = local_processes; "
        f"sys.exit(lp.supervise([{str(tmp_path)!r}, 'wait'], 2, command=[sys.executable, {str(script)!r}], "
        "grace_seconds=5))")])
    deadline = time.monotonic() + 60
    while not all((tmp_path / f"{i}.json").exists() for i in (0, 1)):
        assert time.monotonic() < deadline and supervisor.poll() is None
        time.sleep(0.1)
    supervisor.send_signal(signal.SIGINT)
    assert supervisor.wait(timeout=30) == 130
    # Process 1 ignored SIGINT and was ended: nothing of the stand-in is left.
    left = subprocess.run(["pgrep", "-f", str(script)], capture_output=True, text=True).stdout
    assert left == ""


# Two real jax processes of one program, process 1 reaching it 40 s after process 0 (as a
# compile that runs longer on a busy core): gloo gives the first collective only 30 s.
LATE_PROCESS = r"""
import json, sys, time
from cosil_jax.tools import launch, local_processes
local_processes.pin()
flag = lambda name: sys.argv[sys.argv.index(name) + 1]
i = int(flag("--process-id"))
launch.initialize_distributed(flag("--coordinator"), int(flag("--num-processes")), i)
import jax
seen = []
def train(key, state, hyper, run_id):
    x = jax.random.uniform(key)
    jax.debug.callback(lambda v, r: seen.append((int(r), float(v))), x, run_id)
    return x
if i == 1:
    time.sleep(40)
keys = jax.random.split(jax.random.PRNGKey(0), 4)
launch.program(train, launch.layout(4))(keys, None, None, jax.numpy.arange(4))
if i == 0:
    with open(sys.argv[1], "w") as f:
        json.dump(sorted(seen), f)
"""


@pytest.mark.slow
@pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2, reason="needs 2 cores")
def test_a_process_that_reaches_the_program_40_s_late_is_waited_for(tmp_path):
    import json

    import jax

    script = tmp_path / "late.py"
    script.write_text(LATE_PROCESS)
    out = tmp_path / "seen.json"
    assert lp.supervise([str(out)], 2, command=[sys.executable, str(script)]) == 0
    # Every run's callback reached process 0, with the value one process computes.
    seen = json.loads(out.read_text())
    assert [r for r, _ in seen] == [0, 1, 2, 3]
    expected = [float(jax.random.uniform(k)) for k in jax.random.split(jax.random.PRNGKey(0), 4)]
    assert [v for _, v in seen] == pytest.approx(expected)
