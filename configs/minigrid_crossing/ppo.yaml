# Recurrent PPO on minigrid_crossing (appendix table 2): 16 envs, rollouts of the maximum episode
# length (100 steps), GAE lambda 0.95, GRU(128), the obs/action encoders of docs/method.md#settings.
# Ours (the table leaves them open): clip 0.2, 4 epochs of 4 minibatches of whole env
# sequences, lr 3e-4, value coefficient 0.5, entropy coefficient 0.01, gradient norm
# 0.5; gamma as this folder's sac.yaml. 99200 env steps, near sac.yaml's budget.
env:
  name: minigrid_crossing
  kwargs:
    num_crossings: 1
network:
  rnn: gru
  rnn_size: 128
  obs_embed: 32
  obs_encoder: minigrid_cnn
  action_embed: 8
  head_sizes: [128, 128]
algo:
  name: ppo
  gamma: 0.99
  actor_lr: 0.0003
  critic_lr: 0.0003
  gae_lambda: 0.95
  clip_eps: 0.2
  ppo_epochs: 4
  num_minibatches: 4
  value_coef: 0.5
  entropy_coef: 0.01
  max_grad_norm: 0.5
train:
  total_env_steps: 99200
  num_envs: 16
  steps_per_iteration: 100
  eval_every: 3200
  num_eval_episodes: 20
seed: 0
