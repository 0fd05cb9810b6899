# BC: the COIL objective D(mu(s), pi(h)) (appendix eq. 10) on the agent's own replayed
# histories; no critic, no alpha. The learner acts with its deterministic policy.
# The shared settings are those of sac.yaml in this folder:
# Recurrent SAC on Car-Flag with the reference settings (docs/method.md#settings): gamma 0.9, lr 1e-3,
# alpha lr 1e-3, target entropy -|A|, batch 32 episodes, GRU(128), one update per env step.
# The reference budget is 1000 episodes of at most 160 steps; here 160k env steps.
env:
  name: car_flag
network:
  rnn: gru
  rnn_size: 128
  obs_embed: 32
  action_embed: 8
  head_sizes: [128, 128]
algo:
  name: bc
  gamma: 0.9
  actor_lr: 1.0e-3
  critic_lr: 1.0e-3
  tau: 0.005
train:
  total_env_steps: 160000
  num_envs: 1
  steps_per_iteration: 1
  updates_per_step: 1.0
  batch_size: 32
  buffer_size: 1000000
  random_init_episodes: 5
  eval_every: 4000
  num_eval_episodes: 20
  length_buckets: 4
seed: 0
