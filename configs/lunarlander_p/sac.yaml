# Recurrent SAC on LunarLander-P (docs/method.md#lunarlander-p-and-lunarlander-v): observes the positions (x, y, angle, leg contacts);
# the privileged state is the full 8-dim observation, the expert the packaged SAC policy.
# Reference settings (docs/method.md#settings): gamma 0.99, lr 3e-4, alpha lr 3e-4, batch 32
# episodes, GRU(128), 0.2 updates per env step; 500 iterations of one 160-step episode
# (80k env steps). Five env steps per iteration make 0.2 a whole update.
env:
  name: lunarlander_p
network:
  rnn: gru
  rnn_size: 128
  obs_embed: 32
  action_embed: 8
  head_sizes: [128, 128]
algo:
  name: sac
  gamma: 0.99
  actor_lr: 3.0e-4
  critic_lr: 3.0e-4
  alpha_lr: 3.0e-4
  tau: 0.005
  init_alpha: 1.0
  autotune_alpha: true
  target_entropy: null  # -|A|
train:
  total_env_steps: 80000
  num_envs: 1
  steps_per_iteration: 5
  updates_per_step: 0.2
  batch_size: 32
  buffer_size: 1000000
  random_init_episodes: 5
  eval_every: 4000
  num_eval_episodes: 10
  length_buckets: 4
seed: 0
