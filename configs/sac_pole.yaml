# The algorithm study (docs/studies.md, results/sac_pole.json): SAC instead of PPO on the shipped
# recipe's env (PoleContact, 16 robots in the native vector env, 400,000 env steps, started at the
# shipped BestFixed through init_action), the PPO recipe's 64x64 networks, automatic entropy,
# 2 gradient steps of 256 transitions per vector step (one update per 8 env steps; 256x256 with 4 steps
# ran at 63 env steps/s beside a PPO run, 1.8 h for the budget).
#   jerkadm train --config configs/sac_pole.yaml --seed S
algo: sac
env_id: jerkadm/PoleContact-v0
n_envs: 16
vec_env: native
total_timesteps: 400000
seed: 0
policy: MlpPolicy
policy_kwargs: {net_arch: [64, 64]}
algo_kwargs:
  learning_starts: 2000
  batch_size: 256
  gamma: 0.98
  train_freq: 1
  gradient_steps: 2
  learning_rate: 0.0003
normalize: true
eval_freq: 0
n_eval_episodes: 5
checkpoint_freq: 50000
progress_bar: false
init_action: models/pole/best_fixed_PoleContact-v0.json
