# ADVISOR, off-policy on SAC (appendix eq. 8-9): an auxiliary imitation-only head pi_IL,
# per-step weight w = exp(-advisor_alpha D(mu, pi_IL)) (no gradient through w), actor loss
# w D(mu, pi) + (1 - w) L_SAC. Paper grid (for ADV-On): alpha in {4, 8, 16, 32}; the
# reference's off-policy default 20.
# The shared settings are those of sac.yaml in this folder:
# SAC-discrete on Bumps-1D with the reference settings (docs/method.md#settings): gamma 0.9, lr 3e-4,
# alpha lr 1.0e-3, target entropy beta log|A| with beta 0.7, batch 32 episodes, GRU(128),
# one update per env step.
# The reference budget is 500 episodes of at most 100 steps each, so at most 50000 env steps; an
# algorithm whose episodes end in a few pushes gets there sooner (docs/results/bumps_1d.md).
env:
  name: bumps_1d
network:
  rnn: gru
  rnn_size: 128
  obs_embed: 32
  action_embed: 8
  head_sizes: [128, 128]
algo:
  name: advisor
  gamma: 0.9
  actor_lr: 3.0e-4
  critic_lr: 3.0e-4
  alpha_lr: 1.0e-3
  tau: 0.005
  advisor_alpha: 20.0
  init_alpha: 1.0
  autotune_alpha: true
  target_entropy: null  # beta log|A|
  target_entropy_ratio: 0.7
train:
  total_env_steps: 50000
  num_envs: 1
  steps_per_iteration: 1
  updates_per_step: 1.0
  batch_size: 32
  buffer_size: 1000000
  random_init_episodes: 5
  eval_every: 2500
  num_eval_episodes: 20
  length_buckets: 4
seed: 0
