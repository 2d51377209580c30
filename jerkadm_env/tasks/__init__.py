"""What the robot is asked to do.

The tasks and their randomised families (:mod:`.task`), and the
:class:`~jerkadm_env.tasks.experiment.Experiment` that joins a task, the plant and the loop
(:mod:`.experiment`).
"""
