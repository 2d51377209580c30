"""On a robot: the deployment behind ``jerkadm deploy`` and ``jerkadm identify``.

- :mod:`.config`: :class:`~.config.DeployConfig` (validated on construction) and the defaults;
- :mod:`.safety`: the safety envelope and the pre-flight at rest;
- :mod:`.tuner`: the policy in the loop, its warm-up, and its start in its own process
  (:mod:`.tuner_process`);
- :mod:`.run`: the 500 Hz run loop and its exit codes;
- :mod:`.logs`: the ``.npz`` log, its figure and the timing report;
- :mod:`.identify` (with :mod:`.identify_dynamics`): ``jerkadm identify`` and the plant config it writes.

The ``jerkadm deploy`` command line is :mod:`agents.cli.deploy`.
"""
