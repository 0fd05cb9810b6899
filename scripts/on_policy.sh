#!/usr/bin/env bash
# Recurrent PPO (and ADV-On where the actions are discrete) with their own configs (16
# envs, rollouts of the maximum episode length; configs/DOMAIN/ppo.yaml, adv_on.yaml), 4
# seeds each as one vmapped sweep, then one table and figure beside the off-policy runs
# named after them.
# Usage: bash scripts/on_policy.sh DOMAIN ENV_STEPS EVAL_EVERY OUT_DIR [OFF_POLICY_RUN_DIR ...]
# ENV_STEPS and EVAL_EVERY must be multiples of 16 x the episode length (Car-Flag 2560,
# Bumps-1D 1600). Finished algorithms in OUT_DIR are reused, unfinished ones resumed.
set -euo pipefail
domain=${1:?usage: bash scripts/on_policy.sh DOMAIN ENV_STEPS EVAL_EVERY OUT_DIR [RUN_DIR ...]}
steps=${2:?ENV_STEPS}; every=${3:?EVAL_EVERY}; out=${4:?OUT_DIR}; shift 4
algos=ppo
[ -f "configs/$domain/adv_on.yaml" ] && algos=ppo,adv_on
cosil compare "$domain" --algos "$algos" --seeds 4 --no-progress \
    --set train.total_env_steps="$steps" --set train.eval_every="$every" --out "$out"
runs=()
for a in ${algos//,/ }; do runs+=("$out/$a"); done
python scripts/combine_runs.py "$out/combined" "$@" "${runs[@]}"
