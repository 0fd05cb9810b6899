# A LunarLander state expert trained on gymnasium's own task (env lunarlander: the full
# state, 1000-step episodes, no expert) instead of the 160-step -P/-V episodes, so that it
# sees the landings and the +100 for coming to rest that end after step 160; it acts in
# the 160-step -P/-V episodes all the same (the state is the same 8 fields). Otherwise
# configs/lunarlander_expert.yaml, with 2 episodes per batch (up to about 2000
# transitions, against at most 1280 in 8 episodes of 160 steps). Result (docs/results/lunarlander.md): 216.0
# over 100 episodes on this 1000-step task at 158k env steps, but 106.5 within 160 steps
# (it lands slowly), below the packaged expert's 120.4 there.
env:
  name: lunarlander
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
  batch_size: 2
  buffer_size: 1000000
  random_init_episodes: 8
  eval_every: 10000
  num_eval_episodes: 16
  length_buckets: 4
seed: 0
