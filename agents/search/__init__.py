"""Searches with Optuna.

The BestFixed search over constant parameters and its distributed storage (:mod:`.best_fixed`),
hyperparameter sweeps of the learner (:mod:`.sweep`), and the per-episode oracle against
BestFixed (:mod:`.headroom`).
"""
