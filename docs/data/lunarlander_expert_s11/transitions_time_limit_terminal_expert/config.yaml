env:
  name: lunarlander_p
  kwargs:
    expert: none
  observe_state: true
  time_limit_terminal: true
network:
  rnn: none
  rnn_size: 128
  obs_embed: 64
  action_embed: 8
  head_sizes:
  - 128
  - 128
  matmul_dtype: float32
algo:
  name: sac
  gamma: 0.99
  actor_lr: 0.0003
  critic_lr: 0.0003
  alpha_lr: 0.0003
  tau: 0.005
  init_alpha: 1.0
  autotune_alpha: true
  Dbar: 1.0
  target_entropy: null
  target_entropy_ratio: 0.7
  p_bc: 0.1
  w_bc: 0.5
  advisor_alpha: 20.0
  dagger_decay_fraction: 0.5
  exploration_noise: 0.1
  target_noise: 0.2
  target_noise_clip: 0.5
  policy_delay: 2
train:
  total_env_steps: 300000
  num_envs: 8
  steps_per_iteration: 1
  updates_per_step: 1.0
  batch_size: 256
  sample: transitions
  buffer_size: 1000000
  random_init_episodes: 8
  eval_every: 10000
  num_eval_episodes: 16
  length_buckets: 4
seed: 0
