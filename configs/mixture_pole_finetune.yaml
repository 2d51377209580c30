# The first-stage pole tuner (models/pole_base) fine-tuned on its own training draws mixed with the plants where it is
# below the hindsight oracle (docs/studies.md round 15). Round 14's fine-tune on those plants alone
# (configs/hard_pole_finetune.yaml) shrank the worst loss to the oracle from -20.31 to -3.5 but
# lost on easy plants and on the nominal setting. Here half the episodes are the shipped draws
# (servo 10-40 Hz, Coulomb friction 0.5-3x) and half the hard ones (servo 10-18 Hz, pole 1.2-2.0x):
# init_from models/pole_base, 200,000 env steps at a third of the shipped step size. Evaluated on the
# standard draws.
#   jerkadm train --config configs/mixture_pole_finetune.yaml --seed S
algo: ppo
env_id: jerkadm/PoleContact-v0
env_kwargs:
  randomization: {servo_bandwidth: [10.0, 40.0], coulomb_scale: [0.5, 3.0]}
  randomization_mix:
    - {weight: 1.0, randomization: {}}
    - {weight: 1.0, randomization: {servo_bandwidth: [10.0, 18.0], pole_stiffness_scale: [1.2, 2.0]}}
n_envs: 16
vec_env: native
total_timesteps: 200000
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
