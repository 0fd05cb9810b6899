env:
  name: bumps_1d
  kwargs: {}
  observe_state: false
  time_limit_terminal: false
network:
  rnn: gru
  rnn_size: 128
  obs_embed: 32
  obs_encoder: mlp
  action_embed: 8
  head_sizes:
  - 128
  - 128
  matmul_dtype: float32
algo:
  name: bc
  gamma: 0.9
  actor_lr: 0.0003
  critic_lr: 0.0003
  alpha_lr: 0.001
  tau: 0.005
  init_alpha: 1.0
  autotune_alpha: true
  Dbar: 1.0
  divergence: pre_tanh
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
  gae_lambda: 0.95
  clip_eps: 0.2
  ppo_epochs: 4
  num_minibatches: 4
  value_coef: 0.5
  entropy_coef: 0.01
  max_grad_norm: 0.5
train:
  total_env_steps: 9600
  num_envs: 1
  steps_per_iteration: 1
  updates_per_step: 1.0
  batch_size: 32
  sample: episodes
  buffer_size: 1000000
  random_init_episodes: 5
  eval_every: 2400
  num_eval_episodes: 20
  length_buckets: 4
  pack_buckets: 1
seed: 0
