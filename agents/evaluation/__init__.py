"""Playing policies on the held-out seeds.

The fixed baselines (:mod:`.policies`), trained runs and their statistics and reports
(:mod:`.evaluate`), the SHA-256 checks of shipped model files (:mod:`.integrity`), and one
episode as a video (:mod:`.video`).
"""
