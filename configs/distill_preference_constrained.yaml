# The preference-conditioned pole tuner from constrained teachers (docs/studies.md round 13,
# results/preference_constrained_pole.json): jerkadm distill (DAgger) from five pole tuners, each
# trained at one trade-off w. Those at w = 0, 0.25, 0.5 and 0.75 are constrained
# (configs/preference_teachers/cW.yaml: one cost kept at a fraction of BestFixed(w)'s while the other
# is lowered), since a linear reward sends every tuner in the middle of the front to one of its ends;
# the one at w = 1 is the linear one (configs/preference_teachers/w1.yaml). The student observes w
# (PoleContact with preference: random) and answers each w as that w's teacher does.
# Each w's teacher is the one that results/preference_constrained_calibration.json chose on the VALIDATION
# seeds: at w = 0.25 the tuner trained at 0 (below BestFixed(0.25) on both costs there, which the one
# trained at 0.25 is not), asked as at its own w (retarget: true).
# The teachers are kept in results/preference_runs/ (scripts/preference_constrained.sh trains them anew).
#   jerkadm distill --config configs/distill_preference_constrained.yaml --seed S --out runs/preference_cS
teachers:
  jerkadm/PoleContact-v0@0: results/preference_runs/pc_w0
  jerkadm/PoleContact-v0@0.25: results/preference_runs/pc_w0
  jerkadm/PoleContact-v0@0.5: results/preference_runs/pc_w0.5
  jerkadm/PoleContact-v0@0.75: results/preference_runs/pc_w0.75
  jerkadm/PoleContact-v0@1: results/preference_runs/pt_w1
retarget: true
iterations: 6
episodes: 24
epochs: 30
batch_size: 256
learning_rate: 0.001
