#!/usr/bin/env bash
# A multi-host run shown on one machine: two processes ("hosts") with one CPU device each,
# joined by jax.distributed over localhost (gloo collectives). Both run the same command
# but for --process-id; the 4 seeds are split 2 and 2 over the two devices, and process 0
# writes the run directory. Then the same run in one process, and the two are compared.
# Usage: bash scripts/two_hosts_on_one_machine.sh [OUT_DIR]   (a tiny config, ~3 min)
set -euo pipefail
out=${1:-runs/two_hosts}
port=${PORT:-12355}
tiny=(--set network.rnn_size=16 --set network.head_sizes=[16,16] --set network.obs_embed=8
      --set network.action_embed=4 --set train.total_env_steps=320 --set train.eval_every=160
      --set train.num_envs=2 --set train.steps_per_iteration=2 --set train.updates_per_step=0.25
      --set train.batch_size=4 --set train.random_init_episodes=2 --set train.num_eval_episodes=4
      --set train.length_buckets=2)
run=(cosil train configs/car_flag/cosil.yaml --seeds 4 "${tiny[@]}" --no-progress)
mkdir -p "$(dirname "$out")"
"${run[@]}" --out "$out/two_processes" --coordinator "localhost:$port" --num-processes 2 --process-id 1 \
    > "$out.process_1.log" 2>&1 &
process_1=$!
"${run[@]}" --out "$out/two_processes" --coordinator "localhost:$port" --num-processes 2 --process-id 0
wait "$process_1"  # fails the script if process 1 failed
echo "process 1 said: $(tail -n 1 "$out.process_1.log")"
"${run[@]}" --out "$out/one_process" > /dev/null
python - "$out" <<'PY'
import csv, json, sys
from pathlib import Path
out = Path(sys.argv[1])
print("layout:", json.loads((out / "two_processes" / "run.json").read_text())["layout"])
worst = 0.0
for seed in range(4):
    rows = [list(csv.DictReader(open(out / run / f"seed_{seed}" / "metrics.csv"))) for run in ("two_processes", "one_process")]
    for a, b in zip(*rows):
        for name in a:
            if name != "wall_seconds":
                worst = max(worst, abs(float(a[name]) - float(b[name])) / max(1.0, abs(float(b[name]))))
print(f"largest difference between the two-process and the one-process metrics, 4 seeds: {worst:.2e}")
PY
