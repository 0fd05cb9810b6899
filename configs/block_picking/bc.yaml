# BC: the COIL objective D(mu(s), pi(h)) (appendix eq. 10) on the agent's own replayed
# histories; no critic, no alpha. The learner acts with its deterministic policy.
# Block-Picking (docs/method.md#block-picking) with the reference settings (docs/method.md#settings): gamma 0.99, lr 3e-4,
# alpha lr 1e-3, batch 32 episodes, GRU(128), action embedding FC(4, 16), 0.2 updates
# per env step, buffer 1e5 transitions, 10 evaluation episodes; 2000 episodes of at most
# 50 steps (100k env steps). The observation (84x84 height map, holding flag, last
# reward; uint8) goes through the table-3 CNN (network.obs_encoder: nature_cnn).
env:
  name: block_picking
  kwargs:
    movable: random  # or alternate (the reference)
    num_workers: 0
network:
  rnn: gru
  rnn_size: 128
  obs_embed: 32  # unused by the CNN, which gives 128 features
  obs_encoder: nature_cnn
  action_embed: 16  # FC(4, 16), the reference's
  head_sizes: [128, 128]
algo:
  name: bc
  gamma: 0.99
  actor_lr: 3.0e-4
  critic_lr: 3.0e-4
  tau: 0.005
train:
  total_env_steps: 100000  # 2000 episodes of at most 50 steps
  num_envs: 1
  steps_per_iteration: 5  # five env steps per iteration make 0.2 a whole update
  updates_per_step: 0.2
  batch_size: 32
  buffer_size: 100000
  random_init_episodes: 5
  eval_every: 5000
  num_eval_episodes: 10
  length_buckets: 4
seed: 0
