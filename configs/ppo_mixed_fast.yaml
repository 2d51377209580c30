# PPO tuner for the mixture of Experiments I-III on the native vector env: 16 robots side by side
# (40,000 env steps in a few minutes on 2 cores).
algo: ppo
env_id: jerkadm/Mixed-v0
n_envs: 16
vec_env: native
total_timesteps: 40000
seed: 0
policy: MlpPolicy
policy_kwargs: {net_arch: [64, 64], log_std_init: -1.0}
algo_kwargs:
  n_steps: 64
  batch_size: 128
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.95
  learning_rate: 0.0003
  ent_coef: 0.0
normalize: true
eval_freq: 0
n_eval_episodes: 5
checkpoint_freq: 0
progress_bar: false
