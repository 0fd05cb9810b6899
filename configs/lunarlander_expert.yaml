# The LunarLander state expert (docs/method.md#lunarlander-p-and-lunarlander-v): Markovian SAC (an MLP on the full 8-dim state,
# no memory) trained by `cosil train-expert configs/lunarlander_expert.yaml`. The
# reference trained one for 500k steps with Stable-Baselines3. The env carries no
# expert while the expert is trained (expert: none). One update per env step on 8
# episodes: 0.25 updates on 32 episodes (the same data per env step) hovered above the
# pad at 84.9 (docs/results/lunarlander.md).
env:
  name: lunarlander_p
  kwargs: {expert: none}
  observe_state: true
network:
  rnn: none
  rnn_size: 128
  obs_embed: 64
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
  total_env_steps: 300000
  num_envs: 8
  steps_per_iteration: 1
  updates_per_step: 1.0
  batch_size: 8
  buffer_size: 1000000
  random_init_episodes: 8
  eval_every: 10000
  num_eval_episodes: 16
  length_buckets: 4
seed: 0
