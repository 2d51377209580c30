# The shipped pole tuner (models/pole/): the first stage (models/pole_base, configs/shipped_pole.yaml
# seed 0) fine-tuned for 400,000 env steps, at a third of the first stage's step size, on three
# kinds of episode in equal shares: the first stage's own training draws; slow servos with stiff
# poles (servo 10-18 Hz, pole 1.2-2.0x), where the first stage was below the hindsight oracle; and
# stiff poles at any servo (pole 1.6-2.0x, servo 15-40 Hz), where round 15's fine-tune
# (configs/half_mixture_pole_finetune.yaml, the first two only) still was (docs/studies.md round 16).
# Evaluated on the standard draws. Its budget: BestFixed's search (400,000 env steps), the first
# stage's 400,000 and these 400,000.
# Retrain one: jerkadm train --config configs/shipped_pole_finetune.yaml --seed S
algo: ppo
env_id: jerkadm/PoleContact-v0
env_kwargs:
  randomization: {servo_bandwidth: [10.0, 40.0], coulomb_scale: [0.5, 3.0]}
  randomization_mix:
    - {weight: 1.0, randomization: {}}
    - {weight: 1.0, randomization: {servo_bandwidth: [10.0, 18.0], pole_stiffness_scale: [1.2, 2.0]}}
    - {weight: 1.0, randomization: {servo_bandwidth: [15.0, 40.0], pole_stiffness_scale: [1.6, 2.0]}}
n_envs: 16
vec_env: native
total_timesteps: 400000
seed: 0
policy: MlpPolicy
policy_kwargs: {net_arch: [64, 64]}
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
init_from: models/pole_base
