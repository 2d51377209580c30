"""On a robot: ``jerkadm deploy`` (pre-flight, the safety envelope, the tuner in the cycles' slack,
the log; :mod:`.run`), ``jerkadm identify`` (:mod:`.identify`) and the plant config it writes
(:mod:`.plant_config`)."""
