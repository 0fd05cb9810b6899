# DAgger: the BC loss on the states the learner visits; while collecting, each step is the
# expert's with probability beta, which falls linearly from 1 to 0 over the first
# dagger_decay_fraction of the env steps (then the learner acts alone).
# The shared settings are those of sac.yaml in this folder:
# Recurrent SAC on LunarLander-V (docs/method.md#lunarlander-p-and-lunarlander-v): observes the velocities (vx, vy, angular velocity, leg contacts);
# the privileged state is the full 8-dim observation, the expert the packaged SAC policy.
# Reference settings (docs/method.md#settings): gamma 0.99, lr 3e-4, alpha lr 3e-4, batch 32
# episodes, GRU(128), 0.2 updates per env step; 500 iterations of one 160-step episode
# (80k env steps). Five env steps per iteration make 0.2 a whole update.
env:
  name: lunarlander_v
network:
  rnn: gru
  rnn_size: 128
  obs_embed: 32
  action_embed: 8
  head_sizes: [128, 128]
algo:
  name: dagger
  gamma: 0.99
  actor_lr: 3.0e-4
  critic_lr: 3.0e-4
  tau: 0.005
  dagger_decay_fraction: 0.5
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
