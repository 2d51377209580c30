"""The controller, alone: eq. (24) of Mae & Kikuuwe, batched, numpy only (numba when used).

Nothing here imports the rest of jerkadm_env, Gymnasium, MuJoCo or torch:

- :mod:`.admittance`: :class:`JerkLimitedAdmittance` (cP, cN, linear), :class:`IdealAdmittance`,
  the parameters and Table 1, the kernel's array layout, the numpy reference step;
- :mod:`.compiled`: the step's numba twin (imported when a controller uses it);
- :mod:`.analysis`: the describing function (30) and harmonic balance (33);
- :mod:`.status`: :class:`Status`, why a tick, a window or an episode ended.
"""

from .admittance import (
    VARIANTS,
    AdmittanceParams,
    Bound,
    IdealAdmittance,
    JerkLimitedAdmittance,
    LimiterParams,
    Variant,
    check_condition_28,
)
from .status import Status

__all__ = [
    "AdmittanceParams",
    "LimiterParams",
    "Bound",
    "VARIANTS",
    "Variant",
    "check_condition_28",
    "JerkLimitedAdmittance",
    "IdealAdmittance",
    "Status",
]
