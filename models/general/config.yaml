env_id: jerkadm/Mixed-v0
algo: ppo
env_kwargs: {}
seed: 0
policy: MlpPolicy
policy_kwargs:
  net_arch:
  - 64
  - 64
  log_std_init: -1.0
normalize: true
name: general_s0
obs_layout:
  version: 1
  size: 89
  preference: false
  decision_delay: 10
