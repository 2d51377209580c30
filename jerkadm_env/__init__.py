"""jerkadm: jerk-limited admittance control (Mae & Kikuuwe) on a simulated UR3e.

The library is layered; each module knows only the ones below it:

- :mod:`jerkadm_env.controller`: eq. (24) of the paper, pure numpy.
- :mod:`jerkadm_env.analysis`: describing function (30), harmonic balance (33).
- :mod:`jerkadm_env.robot`: the UR e-series speedJ plant in MuJoCo.
- :mod:`jerkadm_env.sensing`: the force estimate (34).
- :mod:`jerkadm_env.loop`: one 2 ms control tick.
- :mod:`jerkadm_env.scenarios`: Experiments I-III.
"""

__version__ = "0.1.0"

from .envs import register_envs as _register_envs

_register_envs()
