# COSIL on Bumps-2D with the reference settings (docs/method.md#settings): gamma 0.9, lr 3e-4,
# alpha lr 3.0e-4, Dbar 1.0 (cross-entropy to the one-hot expert action), batch 32
# episodes, GRU(128), one update per env step.
# The reference budget is 1000 episodes (at most 100 steps each); this budget is about 100000 env steps.
env:
  name: bumps_2d
network:
  rnn: gru
  rnn_size: 128
  obs_embed: 32
  action_embed: 8
  head_sizes: [128, 128]
algo:
  name: cosil
  gamma: 0.9
  actor_lr: 3.0e-4
  critic_lr: 3.0e-4
  alpha_lr: 3.0e-4
  tau: 0.005
  init_alpha: 1.0
  autotune_alpha: true
  Dbar: 1.0
train:
  total_env_steps: 100000
  num_envs: 1
  steps_per_iteration: 1
  updates_per_step: 1.0
  batch_size: 32
  buffer_size: 1000000
  random_init_episodes: 5
  eval_every: 5000
  num_eval_episodes: 20
  length_buckets: 4
seed: 0
