"""Training with stable-baselines3.

The run config (:mod:`.config`), its checks (:mod:`.validate`), the native vector env as SB3's
VecEnv (:mod:`.sb3_adapter`), and the run itself with its callbacks and checkpoints (:mod:`.train`).
"""
