# DAgger: the BC loss on the states the learner visits; while collecting, each step is the
# expert's with probability beta, which falls linearly from 1 to 0 over the first
# dagger_decay_fraction of the env steps (then the learner acts alone).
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
  name: dagger
  gamma: 0.9
  actor_lr: 3.0e-4
  critic_lr: 3.0e-4
  tau: 0.005
  dagger_decay_fraction: 0.5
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
