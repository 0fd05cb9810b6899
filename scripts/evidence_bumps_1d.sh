#!/usr/bin/env bash
# Learning evidence for the results pages (docs/results/): COSIL, SAC-discrete and imitation (COSIL with
# alpha fixed at 100) on Bumps-1D, 4 seeds each as one vmapped sweep, 4 envs, 0.25
# updates per env step, bfloat16 matmul operands.
# Usage: bash scripts/evidence_bumps_1d.sh COSIL_STEPS BASELINE_STEPS OUT_ROOT
set -euo pipefail
cosil_steps=${1:-50000}
baseline_steps=${2:-17500}
root=${3:-runs/bumps1d}
common=(--seeds 4 --no-progress --set train.num_envs=4 --set train.updates_per_step=0.25
        --set network.matmul_dtype=bfloat16)
cosil train configs/bumps_1d/cosil.yaml "${common[@]}" --set train.total_env_steps=$cosil_steps --out "$root/cosil"
cosil train configs/bumps_1d/sac.yaml "${common[@]}" --set train.total_env_steps=$baseline_steps --out "$root/sac"
cosil train configs/bumps_1d/cosil.yaml "${common[@]}" --set train.total_env_steps=$baseline_steps \
    --set algo.autotune_alpha=false --set algo.init_alpha=100.0 --out "$root/imitation"
