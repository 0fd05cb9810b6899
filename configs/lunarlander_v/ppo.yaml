# Recurrent PPO on lunarlander_v (appendix table 2): 16 envs, rollouts of the maximum episode
# length (160 steps), GAE lambda 0.95, GRU(128), the obs/action encoders of docs/method.md#settings.
# Ours (the table leaves them open): clip 0.2, 4 epochs of 4 minibatches of whole env
# sequences, lr 3e-4, value coefficient 0.5, entropy coefficient 0.01, gradient norm
# 0.5; gamma as this folder's sac.yaml. 81920 env steps, near sac.yaml's budget.
env:
  name: lunarlander_v
network:
  rnn: gru
  rnn_size: 128
  obs_embed: 32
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
  total_env_steps: 81920
  num_envs: 16
  steps_per_iteration: 160
  eval_every: 5120
  num_eval_episodes: 10
seed: 0
