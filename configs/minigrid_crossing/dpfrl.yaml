# DPFRL on minigrid_crossing: A2C on a discriminative particle-filter belief (cosil_jax/training/dpfrl.py,
# cosil_jax/nets/particle_belief.py) with the settings of its authors' code and the COSIL
# appendix: K = 30 particles of 128 units, MGF aggregation to 256 features, soft
# resampling alpha 0.9, observation and action embeddings of 64, the domain's CNN (minigrid_cnn);
# 16 envs, 5-step returns, gamma 0.99, RMSprop lr 3e-4, gradient norm 0.5, value
# coefficient 0.5, entropy 0.01. Budget: ppo.yaml's in this folder, to compare at equal env steps.
env:
  name: minigrid_crossing
  kwargs:
    num_crossings: 1
network:
  rnn_size: 128
  particles: 30
  mgf_features: 256
  resample_alpha: 0.9
  obs_encoder: minigrid_cnn
algo:
  name: dpfrl
  gamma: 0.99
  actor_lr: 3.0e-4
  value_coef: 0.5
  entropy_coef: 0.01
  max_grad_norm: 0.5
train:
  total_env_steps: 99200
  num_envs: 16
  steps_per_iteration: 5
  eval_every: 3200
  num_eval_episodes: 20
seed: 0
