"""``jerkadm identify``: the command line over :func:`agents.deploy.identify.identify`.

    jerkadm identify (--host IP | --sim) [--joint 0] [--out out/plant.json] [--sim-* values to recover]

It measures the robot's deadtime, current noise, gravity-model error, servo bandwidth and friction
and writes a plant config (``jerkadm train --plant-config``). Units: s, A, Nm, Hz.
"""

from __future__ import annotations

import math
from typing import Any

from jerkadm_env.control.params import CONTROL_FREQUENCY
from jerkadm_env.robots.gravity import GravityModel
from jerkadm_env.robots.rtde.plant import RTDEPlant
from jerkadm_env.robots.ur3e import N_JOINTS

from ..common.parsing import floats
from ..deploy.identify import IdentifyError, identify, sim_plant
from ..training.plant_config import write_plant_config

__all__ = [
    "SIM_DEADTIME",
    "SIM_CURRENT_NOISE",
    "SIM_ROBOT_FLAGS",
    "add_parser",
    "add_sim_robot_arguments",
    "sim_robot_overrides",
    "dynamics_summary",
    "run",
]

#: --sim defaults: the deadtime (s) and current noise (A) of the simulated robot to recover.
SIM_DEADTIME = 0.008
SIM_CURRENT_NOISE = 0.02


def add_parser(sub) -> None:
    """Register ``jerkadm identify`` on the subcommands ``sub``."""
    p = sub.add_parser(
        "identify",
        help="measure deadtime, current noise, gravity-model error, servo bandwidth and friction; write a plant config",
    )
    where = p.add_mutually_exclusive_group(required=True)
    where.add_argument("--host", help="the robot's IP address (needs the [robot] extra)")
    where.add_argument("--sim", action="store_true", help="on the MuJoCo UR3e (with the --sim-* values to recover)")
    p.add_argument("--joint", type=int, default=0, help="joint of the deadtime step (default 0)")
    p.add_argument("--out", default="out/plant.json", help="the plant config to write (default out/plant.json)")
    p.add_argument("--frequency", type=float, default=CONTROL_FREQUENCY, help="RTDE rate, Hz")
    p.add_argument("--payload-mass", type=float, default=0.0, help="kg on the flange (the tool), for the gravity model")
    p.add_argument("--payload-com", default="0,0,0", help="its centre of mass in the flange frame, m (x,y,z)")
    p.add_argument("--sim-deadtime", type=float, default=SIM_DEADTIME, help="--sim: the simulated deadtime, s")
    p.add_argument("--sim-noise", type=float, default=SIM_CURRENT_NOISE, help="--sim: the simulated current noise, A")
    p.add_argument("--seed", type=int, default=0, help="--sim: seed of the current noise")
    add_sim_robot_arguments(p)
    p.set_defaults(func=run)


#: --sim: the simulated robot's servo and friction (flag -> ExperimentConfig field, help); defaults: the model's.
SIM_ROBOT_FLAGS = {
    "--sim-servo-bandwidth": ("servo_bandwidth", "the servo's closed-loop bandwidth, Hz"),
    "--sim-coulomb-scale": ("coulomb_scale", "Coulomb friction over the model's"),
    "--sim-viscous-scale": ("viscous_scale", "viscous friction over the model's"),
}


def add_sim_robot_arguments(p) -> None:
    """The --sim-* flags of the simulated robot's servo and friction (SIM_ROBOT_FLAGS)."""
    for flag, (field, text) in SIM_ROBOT_FLAGS.items():
        p.add_argument(flag, dest=f"sim_{field}", type=float, default=None, help=f"--sim: {text}")


def sim_robot_overrides(args) -> dict[str, float]:
    """The ExperimentConfig fields of the --sim-* flags given; UsageError for a value <= 0."""
    from ..common.errors import UsageError

    out = {}
    for flag, (field, _) in SIM_ROBOT_FLAGS.items():
        value = getattr(args, f"sim_{field}", None)
        if value is None:
            continue
        if not (math.isfinite(value) and value > 0):
            raise UsageError(f"{flag} must be a finite number > 0, got {value}")
        out[field] = value
    return out


def dynamics_summary(doc: dict[str, Any]) -> str:
    """One line of the servo bandwidth and friction of a plant config, each with its standard error."""
    m, sigma = doc["measured"], doc["uncertainty"]
    servo, friction = m["servo"], m["friction"]
    return (
        f"identify: servo bandwidth {servo['bandwidth_hz']:.2f} +- {servo['bandwidth_std_error_hz']:.2f} Hz; "
        f"joint {friction['joint']} friction: Coulomb {friction['coulomb_Nm']:.3f} +- "
        f"{friction['coulomb_std_error_Nm']:.3f} Nm (scale {doc['env_kwargs']['overrides']['coulomb_scale']:.3f} +- "
        f"{sigma['coulomb_scale']:.3f}), viscous {friction['viscous_Nm_s_per_rad']:.3f} +- "
        f"{friction['viscous_std_error_Nm_s_per_rad']:.3f} Nm s/rad (scale "
        f"{doc['env_kwargs']['overrides']['viscous_scale']:.3f} +- {sigma['viscous_scale']:.3f})"
    )


def run(args) -> int:
    """``jerkadm identify``: exit code 0, or EXIT_STOPPED when the robot stopped."""
    from jerkadm_env.robots.rtde.plant import MissingRobotExtra, RobotConnectionError

    from ..common.errors import UsageError
    from ..deploy.run import EXIT_STOPPED

    if not 0 <= args.joint < N_JOINTS:
        raise UsageError(f"--joint must be 0..{N_JOINTS - 1}, got {args.joint}")

    try:
        gravity = GravityModel(args.payload_mass, floats(args.payload_com, "--payload-com", (3,)))
    except ValueError as exc:
        raise UsageError(str(exc)) from exc
    try:
        plant = (
            sim_plant(args.sim_deadtime, args.sim_noise, args.seed, **sim_robot_overrides(args))
            if args.sim
            else RTDEPlant(args.host, args.frequency)
        )
    except (MissingRobotExtra, RobotConnectionError, ValueError) as exc:
        raise UsageError(str(exc)) from exc
    try:
        doc = identify(plant, args.joint, gravity)
    except IdentifyError as exc:
        print(f"identify: stopped: {exc}")
        return EXIT_STOPPED
    doc["source"] = "sim" if args.sim else args.host
    path = write_plant_config(args.out, doc)
    m, kw = doc["measured"], doc["env_kwargs"]
    print(
        f"identify: deadtime {kw['deadtime'] * 1e3:.1f} ms (steps: {[round(d * 1e3, 1) for d in m['deadtime_s']]} ms); "
        f"current noise {[round(x, 4) for x in m['current_noise_std_A']]} A; gravity scale {m['gravity']['scale']:.4f}, "
        f"model error RMS {[round(x, 3) for x in m['gravity']['model_error_rms_Nm']]} Nm"
    )
    print(dynamics_summary(doc))
    print(f"identify: wrote {path} (jerkadm train --plant-config {path}; jerkadm reproduce --plant-config {path})")
    return 0
