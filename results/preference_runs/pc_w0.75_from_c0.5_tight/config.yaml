env_id: jerkadm/PoleContact-v0
algo: ppo
env_kwargs:
  preference: 0.75
  randomization:
    servo_bandwidth:
    - 10.0
    - 40.0
    coulomb_scale:
    - 0.5
    - 3.0
n_envs: 16
vec_env: native
total_timesteps: 200000
seed: 0
policy: MlpPolicy
policy_kwargs:
  net_arch:
  - 64
  - 64
algo_kwargs:
  n_steps: 64
  batch_size: 128
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.95
  learning_rate: 0.0001
  ent_coef: 0.0
normalize: true
eval_freq: 0
n_eval_episodes: 5
checkpoint_freq: 50000
progress_bar: false
runs_dir: runs
name: pc_w0.75_from_c0.5_tight
init_from: results/preference_runs/pc_w0.5
plant_config: null
init_action: null
constraint:
  cost: responsiveness
  reference: results/preference_bf/best_fixed_w0.75.json
  ratio: 0.85
  rate: 0.1
  measure: deterministic
  every: 4
  episodes: 32
obs_layout:
  version: 1
  size: 90
  preference: true
  decision_delay: 10
