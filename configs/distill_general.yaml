# The distilled general tuner (models/general), the one deploy uses: jerkadm distill (DAgger) from
# each task's own tuner: the first-stage pole tuner (models/pole_base) on PoleContact, the shipped PPO
# general tuner (models/mixed) on HandGuide, where it beats HandGuide's BestFixed on every training
# seed, and Circle6D's own tuner (models/circle, configs/shipped_circle.yaml) on the circle.
# Chosen on the VALIDATION seeds (results/distill_validation.json): with models/mixed as the circle's
# teacher too (configs/distill_mixedcircle.yaml) the student stayed within the noise of Circle6D's
# BestFixed, as its teacher does.
# Distil one: jerkadm distill --config configs/distill_general.yaml --seed S --out runs/general_sS
teachers:
  jerkadm/PoleContact-v0: models/pole_base
  jerkadm/HandGuide-v0: models/mixed
  jerkadm/Circle6D-v0: models/circle
iterations: 6
episodes: 24
epochs: 30
batch_size: 256
learning_rate: 0.001
