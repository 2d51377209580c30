"""Training, baselines and evaluation for jerkadm's tuning envs (stable-baselines3, Optuna)."""
