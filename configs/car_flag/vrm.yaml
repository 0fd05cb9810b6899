# VRM on Car-Flag (docs/method.md#vrm, docs/method.md#car-flag), with its authors' own defaults:
# two variational recurrent models (LSTM 256, latent 64, features 128; Adam 8e-4) under a
# Markovian SAC controller on their stopped states (MLPs of 256; Adam 3e-4, gamma 0.99,
# learned temperature from 1, target entropy -|A|), batches of 4 episodes trained on
# windows of 64 steps after up to 64 steps of burn-in. One env; the warm-up (7 episodes of 160 steps, 1120 env steps:
# about the authors' 1000) fills the buffer, then the first-impression model gets 5000
# updates and stays frozen; from then on one SAC update per env step, and the keep-learning
# model one update every 5 (0.2 per env step). Budget: sac.yaml's in this folder.
env:
  name: car_flag
network:
  rnn: none  # the controller: the models hold the history
  rnn_size: 256
  obs_embed: 256
  head_sizes: [256]
  vrm_rnn_size: 256
  vrm_latent: 64
  vrm_features: 128
algo:
  name: vrm
  gamma: 0.99
  actor_lr: 3.0e-4
  critic_lr: 3.0e-4
  alpha_lr: 3.0e-4
  tau: 0.005
  init_alpha: 1.0
  autotune_alpha: true
  target_entropy: null  # -|A|
  model_lr: 8.0e-4
  model_window: 64
  model_burn_in: 64
  klm_update_period: 5
  fim_pretrain_updates: 5000
train:
  total_env_steps: 160000
  num_envs: 1
  steps_per_iteration: 5
  updates_per_step: 1.0
  batch_size: 4
  buffer_size: 1000000
  random_init_episodes: 7
  eval_every: 4000
  num_eval_episodes: 20
  length_buckets: 4
seed: 0
