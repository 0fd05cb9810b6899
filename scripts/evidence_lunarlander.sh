#!/usr/bin/env bash
# LunarLander evidence for the results pages (docs/results/): COSIL and recurrent SAC on LunarLander-P and
# -V with the packaged expert, 4 seeds each as one vmapped sweep, the reference settings
# (0.2 updates per env step) with a shorter budget.
# Usage: bash scripts/evidence_lunarlander.sh ENV_STEPS OUT_ROOT [DOMAINS]
set -euo pipefail
steps=${1:-80000}
root=${2:-runs/lunarlander}
domains=${3:-"lunarlander_p lunarlander_v"}
for domain in $domains; do
    cosil compare "$domain" --algos cosil,sac --seeds 4 --no-progress \
        --set train.total_env_steps="$steps" --set train.eval_every=2000 --out "$root/$domain"
done
