env_id: jerkadm/PoleContact-v0
algo: ppo
env_kwargs:
  randomization:
    servo_bandwidth:
    - 10.0
    - 40.0
    coulomb_scale:
    - 0.5
    - 3.0
  randomization_mix:
  - weight: 1.0
    randomization: {}
  - weight: 1.0
    randomization:
      servo_bandwidth:
      - 10.0
      - 18.0
      pole_stiffness_scale:
      - 1.2
      - 2.0
  - weight: 1.0
    randomization:
      servo_bandwidth:
      - 15.0
      - 40.0
      pole_stiffness_scale:
      - 1.6
      - 2.0
n_envs: 16
vec_env: native
total_timesteps: 400000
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
runs_dir: /tmp/r16
name: stiff_s0
init_from: models/pole_base
plant_config: null
init_action: null
constraint: null
obs_layout:
  version: 1
  size: 89
  preference: false
  decision_delay: 10
