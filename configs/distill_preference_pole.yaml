# The preference-conditioned pole tuner (docs/studies.md, results/preference_distill_pole.json):
# jerkadm distill (DAgger) from seven pole tuners, each trained at one trade-off w (reward
# w * vibration + (1 - w) * responsiveness; configs/preference_teachers/wW.yaml, the shipped pole
# recipe started at the BestFixed searched at that w). The student observes w (PoleContact with
# preference: random) and answers each w as that w's teacher does.
# The teachers are kept in results/preference_runs/ (scripts/preference_distill.sh trains them anew).
#   jerkadm distill --config configs/distill_preference_pole.yaml --seed S --out runs/preference_sS
teachers:
  jerkadm/PoleContact-v0@0: results/preference_runs/pt_w0
  jerkadm/PoleContact-v0@0.25: results/preference_runs/pt_w0.25
  jerkadm/PoleContact-v0@0.4: results/preference_runs/pt_w0.4
  jerkadm/PoleContact-v0@0.5: results/preference_runs/pt_w0.5
  jerkadm/PoleContact-v0@0.6: results/preference_runs/pt_w0.6
  jerkadm/PoleContact-v0@0.75: results/preference_runs/pt_w0.75
  jerkadm/PoleContact-v0@1: results/preference_runs/pt_w1
iterations: 6
episodes: 24
epochs: 30
batch_size: 256
learning_rate: 0.001
