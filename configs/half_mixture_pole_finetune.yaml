# Round 15's shipped pole tuner, superseded in round 16 by configs/shipped_pole_finetune.yaml (which
# adds a third of its episodes on stiff poles at any servo): the first stage (models/pole_base,
# configs/shipped_pole.yaml seed 0) fine-tuned for 400,000 env steps on its own training draws mixed
# half and half with the plants where it was below the hindsight oracle (servo 10-18 Hz, pole
# 1.2-2.0x), at a third of the first stage's step size. Its seeds 0-3 are
# results/mixture_pole_finetune_400k_s{0,1,2,3}.json (docs/studies.md round 15); below the oracle by
# 12.10-36.57 on the stiffest pole of the EVAL draws on three seeds of four.
algo: ppo
env_id: jerkadm/PoleContact-v0
env_kwargs:
  randomization: {servo_bandwidth: [10.0, 40.0], coulomb_scale: [0.5, 3.0]}
  randomization_mix:
    - {weight: 1.0, randomization: {}}
    - {weight: 1.0, randomization: {servo_bandwidth: [10.0, 18.0], pole_stiffness_scale: [1.2, 2.0]}}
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
