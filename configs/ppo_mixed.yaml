# PPO tuner for the randomised mixture of Experiments I-III (one general tuner).
algo: ppo
env_id: jerkadm/Mixed-v0
n_envs: 2
total_timesteps: 40000
seed: 0
policy: MlpPolicy
policy_kwargs: {net_arch: [64, 64], log_std_init: -1.0}
algo_kwargs:
  n_steps: 256
  batch_size: 64
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.95
  learning_rate: 0.0003
  ent_coef: 0.0
normalize: true
eval_freq: 8000
n_eval_episodes: 5
checkpoint_freq: 20000
progress_bar: false
