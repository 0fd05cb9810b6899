# BC+SAC: w_BC * BC + (1 - w_BC) * SAC actor loss at every update. Paper grid
# (appendix G.2): w_BC in {0.1, 0.2, ..., 0.9}; the reference's default 0.5.
# The shared settings are those of sac.yaml in this folder:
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
  name: bc_sac
  gamma: 0.99
  actor_lr: 3.0e-4
  critic_lr: 3.0e-4
  alpha_lr: 3.0e-4
  tau: 0.005
  w_bc: 0.5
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
