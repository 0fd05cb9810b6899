# ADV-On on minigrid_crossing (appendix table 2, eq. 8-9): PPO with ADVISOR's auxiliary head pi_IL
# trained on D(mu, pi_IL) alone, and each step's policy loss w D(mu, pi) + (1 - w) L_PPO
# with w = exp(-advisor_alpha D(mu, pi_IL)). Table 2: GAE lambda 1.0, gamma 0.99, value
# coefficient 0.5, LSTM(128); advisor_alpha 8 from the paper's grid {4, 8, 16, 32}.
# The rest as ppo.yaml in this folder. Discrete actions only.
env:
  name: minigrid_crossing
  kwargs:
    num_crossings: 1
network:
  rnn: lstm
  rnn_size: 128
  obs_embed: 32
  obs_encoder: minigrid_cnn
  action_embed: 8
  head_sizes: [128, 128]
algo:
  name: adv_on
  gamma: 0.99
  actor_lr: 0.0003
  critic_lr: 0.0003
  gae_lambda: 1.0
  clip_eps: 0.2
  ppo_epochs: 4
  num_minibatches: 4
  value_coef: 0.5
  entropy_coef: 0.01
  max_grad_norm: 0.5
  advisor_alpha: 8.0
train:
  total_env_steps: 99200
  num_envs: 16
  steps_per_iteration: 100
  eval_every: 3200
  num_eval_episodes: 20
seed: 0
