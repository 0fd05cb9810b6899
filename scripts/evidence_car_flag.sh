#!/usr/bin/env bash
# Learning evidence for the results pages (docs/results/): COSIL, recurrent SAC and pure imitation on
# Car-Flag, 4 seeds each as one vmapped sweep, at 0.25 updates per env step with 4 envs.
# Usage: bash scripts/evidence_car_flag.sh STEPS OUT_ROOT
set -euo pipefail
steps=${1:-12000}
root=${2:-runs/evidence}
common=(--seeds 4 --no-progress --set train.total_env_steps=$steps --set train.eval_every=2000
        --set train.num_envs=4 --set train.updates_per_step=0.25)
cosil train configs/car_flag/cosil.yaml "${common[@]}" --out "$root/cosil"
cosil train configs/car_flag/sac.yaml "${common[@]}" --out "$root/sac"
# Pure imitation: COSIL with alpha fixed large, so the actor loss is dominated by alpha * D.
cosil train configs/car_flag/cosil.yaml "${common[@]}" --set algo.autotune_alpha=false \
    --set algo.init_alpha=100.0 --out "$root/imitation"
