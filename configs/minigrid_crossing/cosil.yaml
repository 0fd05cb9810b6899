# COSIL on Minigrid-Crossing (S9N1, as MiniGrid-SimpleCrossingS9N1-v0) with the
# discrete-domain settings of this project (Bumps-2D's, docs/method.md#settings) but gamma 0.99, lr 3e-4,
# alpha lr 3.0e-4, Dbar 1.0 (cross-entropy to the one-hot expert action), batch 32
# episodes, GRU(128), one update per env step.
# gamma 0.99, not Bumps' 0.9: the reward comes 15-30 steps after the look that earns it
# (0.9^25 = 0.07 would leave little of it). The view goes through the CNN of appendix
# table 3 (cosil_jax/nets/encoders.py). Budget: 100k env steps (1000 episodes of at most 100).
env:
  name: minigrid_crossing
  kwargs:
    num_crossings: 1
network:
  rnn: gru
  rnn_size: 128
  obs_embed: 32  # unused by the CNN, which gives 64 features
  obs_encoder: minigrid_cnn
  action_embed: 8
  head_sizes: [128, 128]
algo:
  name: cosil
  gamma: 0.99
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
