#!/usr/bin/env bash
# Car-Flag at the reference's own settings (docs/method.md#settings, the configs as they are): one env,
# one update per env step, B=32 episodes, GRU(128); COSIL, BC and SAC, 4 seeds each as
# one vmapped sweep, evaluated (20 deterministic episodes) every 1000 env steps.
# Usage: bash scripts/car_flag_reference.sh [ENV_STEPS] [OUT_DIR]
# Each update is a whole one (about 0.5-0.6 s for 4 vmapped seeds on 2 cores), so 10k env
# steps take about 1.5 h per algorithm; the comparison resumes where it was stopped.
set -euo pipefail
steps=${1:-10000}
out=${2:-runs/car_flag_reference}
cosil compare car_flag --algos cosil,bc,sac --seeds 4 --no-progress \
    --set train.total_env_steps="$steps" --set train.eval_every=1000 --out "$out"
