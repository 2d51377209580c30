"""Benchmark of the controller step; prints JSON.

Figures:
- ``single_6dof_us``: microseconds per step of one 6-DOF controller;
- ``batch_us_per_env_step``: microseconds per environment-step (one 6-DOF
  controller) when a batch of 1024 x 6 steps in one call;
- ``ruckig_update_us``: where ruckig is installed, its per-update cost in the
  same run (6 DOF, position interface, the same dt, a new target every
  cycle), and the ratio single/ruckig.

Targets (issue 2): single step <= one ruckig update; batched <= 0.2 us per
environment-step. Each figure is the best of ``--repeats`` timed runs, which
is the least noisy estimate on a shared machine.

    python scripts/bench_controller.py [--steps 20000] [--repeats 5]
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import numpy as np

from jerkadm_env.control.admittance import AdmittanceParams, JerkLimitedAdmittance, LimiterParams

DT = 0.002  # s, control period
N_DOF = 6
BATCH = 1024
FORCE_STD = 20.0  # Nm: keeps the limiter active most of the time


def _best_of(repeats: int, fn) -> float:
    return min(fn() for _ in range(repeats))


def bench_single(steps: int, variant: str = "proposed", backend: str = "numpy"):
    ctrl = JerkLimitedAdmittance(AdmittanceParams.table1(), LimiterParams.table1(), DT, N_DOF, variant, backend=backend)
    forces = np.random.default_rng(0).normal(0.0, FORCE_STD, (steps, N_DOF))
    pd = np.zeros(N_DOF)

    def once() -> float:
        ctrl.reset(np.zeros(N_DOF))
        t0 = time.perf_counter()
        for f in forces:
            ctrl.step(f, pd)
        return (time.perf_counter() - t0) / steps * 1e6

    return once


def bench_batch(steps: int):
    ctrl = JerkLimitedAdmittance(AdmittanceParams.table1(), LimiterParams.table1(), DT, N_DOF)
    rng = np.random.default_rng(1)
    forces = [rng.normal(0.0, FORCE_STD, (BATCH, N_DOF)) for _ in range(16)]
    pd = np.zeros((BATCH, N_DOF))

    def once() -> float:
        ctrl.reset(np.zeros((BATCH, N_DOF)))
        t0 = time.perf_counter()
        for k in range(steps):
            ctrl.step(forces[k % 16], pd)
        return (time.perf_counter() - t0) / steps / BATCH * 1e6

    return once


def bench_ruckig(steps: int):
    try:
        from ruckig import InputParameter, OutputParameter, Ruckig
    except ImportError:
        return None
    lim = LimiterParams.table1()
    otg = Ruckig(N_DOF, DT)
    inp, out = InputParameter(N_DOF), OutputParameter(N_DOF)
    inp.max_velocity = [float(lim.V)] * N_DOF
    inp.max_acceleration = [float(lim.A)] * N_DOF
    inp.max_jerk = [float(lim.J)] * N_DOF
    targets = np.random.default_rng(2).uniform(-1.0, 1.0, (steps, N_DOF)).tolist()

    def once() -> float:
        inp.current_position = [0.0] * N_DOF
        inp.current_velocity = [0.0] * N_DOF
        inp.current_acceleration = [0.0] * N_DOF
        t0 = time.perf_counter()
        for target in targets:
            inp.target_position = target  # a new target every cycle
            otg.update(inp, out)
            out.pass_to_input(inp)
        return (time.perf_counter() - t0) / steps * 1e6

    return once


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20000)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    res: dict[str, object] = {"python": platform.python_version(), "numpy": np.__version__}
    for variant in ("proposed", "simple", "linear"):
        res[f"single_6dof_us_{variant}"] = round(_best_of(args.repeats, bench_single(args.steps, variant)), 3)
    for variant in ("proposed", "simple", "linear"):
        res[f"single_6dof_us_{variant}_compiled"] = round(
            _best_of(args.repeats, bench_single(args.steps, variant, "compiled")), 3
        )
    res["single_6dof_us_numpy"] = res["single_6dof_us_proposed"]
    res["single_6dof_us"] = res["single_6dof_us_proposed_compiled"]  # the compiled step is the one targeted
    res["batch_us_per_env_step"] = round(_best_of(args.repeats, bench_batch(max(args.steps // 20, 200))), 4)
    res["batch_target_us"] = 0.2
    ruckig_fn = bench_ruckig(args.steps)
    if ruckig_fn is not None:
        res["ruckig_update_us"] = round(_best_of(args.repeats, ruckig_fn), 3)
        res["single_over_ruckig"] = round(res["single_6dof_us"] / res["ruckig_update_us"], 3)
    else:
        res["ruckig_update_us"] = None
    res["batch_meets_target"] = res["batch_us_per_env_step"] <= 0.2
    res["single_meets_target"] = (
        None if res["ruckig_update_us"] is None else res["single_6dof_us"] <= res["ruckig_update_us"]
    )
    print(json.dumps(res, indent=2))


if __name__ == "__main__":
    main()
