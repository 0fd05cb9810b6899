"""SIGKILL a real `cosil train` at random points, resume it, and check what survived.

    python scripts/fault_injection.py [--kills 20] [--seed 0] [--out runs/faults]

One uninterrupted run of the tiny Car-Flag config (ten evaluations) is the reference.
Then, for each of --kills trials: start the same run, kill -9 it at a uniformly random
time in the first 80% of the span from its first saved checkpoint to the reference's
end (so kills land in training, in evaluations and in saves alike), note what was on disk (metrics rows, saved
training states, unfinished orbax directories), `cosil resume` it, and compare every
metrics row with the reference's. A trial survives when the resumed run finishes, keeps
every row written before the kill, and equals the reference bit for bit. Prints a table
and writes it, one JSON line per trial, to OUT/trials.jsonl.
"""
import argparse
import json
import os
import random
import signal
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from cosil_jax.storage import checkpoint  # noqa: E402
from tests.test_faults import CONFIG, SETS, cosil, rows  # noqa: E402


def first_checkpoint_then_end(out: Path) -> tuple:
    """(seconds from start to the first checkpoint, seconds from start to the end) of one run."""
    start = time.time()
    process = cosil("train", CONFIG, "--out", str(out), "--no-progress", *SETS)
    first = None
    while process.poll() is None:
        if first is None and checkpoint.latest_step(out / "seed_0" / "checkpoints") is not None:
            first = time.time() - start
        time.sleep(0.02)
    _, err = process.communicate()
    if process.returncode != 0:
        raise SystemExit(f"the reference run failed:\n{err}")
    return first, time.time() - start


def trial(out: Path, first: float, end: float, rng: random.Random, reference: list) -> dict:
    start = time.time()
    process = cosil("train", CONFIG, "--out", str(out), "--no-progress", *SETS)
    while checkpoint.latest_step(out / "seed_0" / "checkpoints") is None and process.poll() is None:
        time.sleep(0.02)
    # From the first checkpoint on (compile times vary, so the delay counts from there), over
    # the first 80% of what the reference took from there to its end: later kills find a
    # finished run.
    delay = rng.uniform(0.0, max(0.5, 0.8 * (end - first)))
    time.sleep(delay)
    killed_at = time.time() - start
    finished_first = process.poll() is not None
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    before = rows(out)
    unfinished = sorted(p.parent.name + "/" + p.name for p in (out / "seed_0").glob("*/*orbax-checkpoint-tmp*"))
    states = checkpoint.all_steps(out / "seed_0" / "resume")
    record = {"kill_after_first_checkpoint_s": round(delay, 2), "killed_at_s": round(killed_at, 2),
              "rows_before": len(before), "states_before": states, "unfinished_saves": unfinished,
              "finished_before_kill": finished_first}
    if (out / "summary.json").is_file():  # it had finished: nothing to resume
        record.update(resumed=False, survived=rows(out) == reference, lost_rows=0)
        return record
    resumed = cosil("resume", str(out), "--no-progress")
    _, err = resumed.communicate()
    after = rows(out) if (out / "seed_0" / "metrics.csv").is_file() else []
    record.update(resumed=True, resume_code=resumed.returncode,
                  lost_rows=sum(1 for i, row in enumerate(before) if i >= len(after) or after[i] != row),
                  equal_to_reference=after == reference)
    record["survived"] = resumed.returncode == 0 and record["lost_rows"] == 0 and record["equal_to_reference"]
    if resumed.returncode != 0:
        record["resume_error"] = err.strip().splitlines()[-1:]
    return record


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--kills", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="runs/faults")
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    reference_dir = out / "reference"
    first, end = first_checkpoint_then_end(reference_dir)
    reference = rows(reference_dir)
    print(f"reference: first checkpoint after {first:.1f} s, done after {end:.1f} s, {len(reference)} rows")
    rng = random.Random(args.seed)
    with open(out / "trials.jsonl", "w") as log:
        for i in range(args.kills):
            record = trial(out / f"trial_{i}", first, end, rng, reference)
            log.write(json.dumps(record) + "\n")
            log.flush()
            print(json.dumps(record), flush=True)
    trials = [json.loads(line) for line in open(out / "trials.jsonl")]
    in_save = sum(1 for t in trials if t["unfinished_saves"])
    print(f"\n{sum(t['survived'] for t in trials)} of {len(trials)} survived; {in_save} killed in a save "
          f"(an unfinished orbax directory left); rows lost: {sum(t['lost_rows'] for t in trials)}")


if __name__ == "__main__":
    main()
