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
  preference: random
seed: 1
policy: MlpPolicy
policy_kwargs:
  net_arch:
  - 64
  - 64
  log_std_init: -1.0
normalize: true
name: preference_cstack_s1
obs_layout:
  version: 1
  size: 90
  preference: true
  decision_delay: 10
