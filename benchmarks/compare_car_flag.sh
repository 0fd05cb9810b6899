#!/usr/bin/env bash
# The Car-Flag comparison of docs/RESULTS.md: every off-policy algorithm with its config,
# 4 seeds each as one vmapped sweep, 4 envs, 0.25 updates per env step, float32.
# Usage: bash benchmarks/compare_car_flag.sh ENV_STEPS OUT_DIR
# Algorithms finished in OUT_DIR are reused and an unfinished one is resumed, so running
# the same command again continues a comparison that was stopped.
set -euo pipefail
steps=${1:-6000}
out=${2:-runs/compare_car_flag}
cosil compare car_flag --algos cosil,sac,bc,dagger,bc2sac,bc_sac,advisor --seeds 4 --no-progress \
    --set train.num_envs=4 --set train.updates_per_step=0.25 --set train.eval_every=1500 \
    --set train.total_env_steps="$steps" --out "$out"
