"""A pure-numpy demo of the three controller variants (no robot, no MuJoCo).

A constant push f (Nm) is applied to a joint at rest with Table 1
parameters. The demo prints, for each variant, how far the proxy moved, its
largest commanded velocity, acceleration and jerk, and how often each bound
of L_k was active: the limiter caps |v + P a| <= V, |a| <= A and the jerk to
J(a) of (7c) (cP) or [-J, J] (cN), while ``linear`` is plain admittance (5).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..control.admittance import VARIANTS, AdmittanceParams, JerkLimitedAdmittance, LimiterParams, Variant
from ..control.params import CONTROL_PERIOD

DEMO_DT = CONTROL_PERIOD  # s, control period (UR e-series RTDE)
DEMO_PUSH = 20.0  # Nm, constant push
DEMO_DURATION = 1.0  # s


@dataclasses.dataclass(frozen=True)
class DemoResult:
    """Summary of one push (units: rad, rad/s, rad/s^2, rad/s^3)."""

    variant: str
    displacement: float
    max_velocity: float
    max_acceleration: float
    max_jerk: float
    bound_fraction: dict[str, float]


def run_push(variant: Variant, push: float = DEMO_PUSH, duration: float = DEMO_DURATION) -> DemoResult:
    """Apply ``push`` Nm for ``duration`` s from rest at 0 rad with Table 1 parameters."""
    ctrl = JerkLimitedAdmittance(AdmittanceParams.table1(), LimiterParams.table1(), DEMO_DT, variant=variant)
    n = int(round(duration / DEMO_DT))
    v, a, j, codes = (np.zeros(n) for _ in range(4))
    for k in range(n):
        ctrl.step(push, 0.0)
        v[k], a[k], j[k] = ctrl.velocity[0], ctrl.acceleration[0], ctrl.jerk[0]
        codes[k] = ctrl.active_bound[0]
    kinds = {"velocity": 1, "acceleration": 2, "jerk": 3}
    fraction = {name: float(np.mean(np.abs(codes) == level)) for name, level in kinds.items()}
    return DemoResult(
        variant=variant,
        displacement=float(ctrl.position[0]),
        max_velocity=float(np.max(np.abs(v))),
        max_acceleration=float(np.max(np.abs(a))),
        max_jerk=float(np.max(np.abs(j))),
        bound_fraction=fraction,
    )


def main() -> list[DemoResult]:
    """Print the comparison table; return the results."""
    print(f"Controller demo: {DEMO_PUSH:g} Nm push for {DEMO_DURATION:g} s, Table 1 parameters, T = {DEMO_DT} s")
    header = f"{'variant':<10}{'moved [rad]':>12}{'max|v|':>10}{'max|a|':>10}{'max|j|':>12}   ticks at V / A / J bound"
    print(header)
    results = [run_push(v) for v in VARIANTS]
    for r in results:
        bf = r.bound_fraction
        print(
            f"{r.variant:<10}{r.displacement:>12.3f}{r.max_velocity:>10.3f}{r.max_acceleration:>10.2f}"
            f"{r.max_jerk:>12.1f}   {bf['velocity']:.0%} / {bf['acceleration']:.0%} / {bf['jerk']:.0%}"
        )
    return results
