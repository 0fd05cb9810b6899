#!/usr/bin/env bash
# The side-by-side comparisons of the results pages: every off-policy algorithm
# with its config, 4 seeds each as one vmapped sweep, 4 envs, 0.25 updates per env step,
# float32. Evaluation every 2500 env steps on Bumps-1D and every 1000 on Car-Flag.
# Minigrid-Memory compares COSIL with BC and SAC (its evidence), evaluated every 2500.
# Usage: bash scripts/compare.sh DOMAIN ENV_STEPS OUT_DIR   (DOMAIN: bumps_1d | car_flag | minigrid_memory)
# Algorithms finished in OUT_DIR are reused and an unfinished one is resumed, so running
# the same command again continues a comparison that was stopped.
set -euo pipefail
domain=${1:?usage: bash scripts/compare.sh DOMAIN ENV_STEPS OUT_DIR}
case "$domain" in
    bumps_1d) algos=cosil,sac,bc,advisor,bc2sac,bc_sac,dagger; eval_every=2500 ;;
    car_flag) algos=cosil,bc,sac,dagger,bc_sac,advisor,bc2sac,td3; eval_every=1000 ;;
    minigrid_memory) algos=cosil,bc,sac; eval_every=2500 ;;
    *) echo "compare.sh: unknown domain '$domain' (choose bumps_1d, car_flag or minigrid_memory)" >&2; exit 2 ;;
esac
steps=${2:?usage: bash scripts/compare.sh DOMAIN ENV_STEPS OUT_DIR}
out=${3:-runs/compare_$domain}
cosil compare "$domain" --algos "$algos" --seeds 4 --no-progress \
    --set train.num_envs=4 --set train.updates_per_step=0.25 --set train.eval_every="$eval_every" \
    --set train.total_env_steps="$steps" --out "$out"
