# The general tuner distilled (jerkadm distill, DAgger) from each task's tuner: the shipped pole
# tuner on PoleContact, the shipped PPO general tuner (Mixed-v0) on HandGuide and Circle6D.
# Distil one: jerkadm distill --config configs/distill_mixedcircle.yaml --seed S --out runs/NAME
teachers:
  jerkadm/PoleContact-v0: models/pole_base
  jerkadm/HandGuide-v0: models/mixed
  jerkadm/Circle6D-v0: models/mixed
iterations: 6
episodes: 24
epochs: 30
batch_size: 256
learning_rate: 0.001
