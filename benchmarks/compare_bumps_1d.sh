#!/usr/bin/env bash
# The Bumps-1D comparison of docs/RESULTS.md: every off-policy algorithm with its config,
# 4 seeds each as one vmapped sweep, 4 envs, 0.25 updates per env step, float32.
# Usage: bash benchmarks/compare_bumps_1d.sh ENV_STEPS OUT_DIR
# Algorithms finished in OUT_DIR are reused and an unfinished one is resumed, so running
# the same command again continues a comparison that was stopped.
set -euo pipefail
steps=${1:-10000}
out=${2:-runs/compare_bumps_1d}
cosil compare bumps_1d --algos cosil,sac,bc,advisor,bc2sac,bc_sac,dagger --seeds 4 --no-progress \
    --set train.num_envs=4 --set train.updates_per_step=0.25 --set train.eval_every=2500 \
    --set train.total_env_steps="$steps" --out "$out"
