"""``jerkadm deploy``: the command line over :func:`agents.deploy.run.run_deploy`.

    jerkadm deploy (--host IP | --sim) --joints 0 (--policy runs/NAME | --params table1 | --params FILE.json)
                   [--duration 30] [--log out/run.npz] [safety and controller flags]

It makes the tuner (before it connects: the watchdog starts with the pacing), the robot (ur_rtde, or
with ``--sim`` the MuJoCo UR3e behind a double of ur_rtde), runs, and writes the log and its figure in
every case; the exit code says how the run ended (:func:`agents.deploy.run.exit_code_of`).
"""

from __future__ import annotations

import dataclasses
import math
import os
from typing import TYPE_CHECKING, cast

import numpy as np

from jerkadm_env.control.params import CONTROL_FREQUENCY
from jerkadm_env.robots.rtde.double import ROBOT_FAULTS
from jerkadm_env.robots.rtde.plant import DEFAULT_MAX_LATENESS, DEFAULT_OVERRUN_STREAK, MonotonicClock, RTDEPlant
from jerkadm_env.robots.ur3e import N_JOINTS
from jerkadm_env.tasks.task import EXP1_DEADZONE

from ..common.parsing import floats
from ..deploy.config import (
    DEFAULT_DURATION,
    DEFAULT_MAX_MISSES,
    DEFAULT_PREFLIGHT_TICKS,
    DEFAULT_SPEED_LIMIT,
    DEFAULT_TORQUE_LIMITS,
    DEFAULT_WINDOW_HALFWIDTH,
    MS,
    PERIOD_TOLERANCE,
    TORQUE_LIMIT_FRACTION,
    VIRTUAL_DECISION_WAIT,
    DeployConfig,
)
from ..deploy.logs import format_timing, plot_log, timing_summary, write_log
from ..deploy.run import EXIT_REFUSED, StopSignals, run_deploy
from ..deploy.tuner import make_tuner, start_tuner

if TYPE_CHECKING:
    from jerkadm_env.control.params import Variant

__all__ = [
    "SIM_HOST",
    "SIM_FREQUENCY",
    "SIM_EXPERIMENT",
    "DEFAULT_LOG",
    "INJECT_KINDS",
    "parse_injections",
    "add_parser",
    "config_from_args",
    "sim_robot",
    "run",
]


#: Host name the --sim robot answers to (nothing is contacted).
SIM_HOST = "sim"


#: RTDE rate of the simulated UR3e, Hz (its control period is 2 ms).
SIM_FREQUENCY = CONTROL_FREQUENCY


#: The world of a --sim run: the hand of the paper's Exp I pushes and grasps the tool.
SIM_EXPERIMENT = "exp1"


#: Log written when --log is not given.
DEFAULT_LOG = "out/deploy.npz"


#: What --inject can rehearse on --sim: the robot's own stops, and the tuner's process that stops answering.
INJECT_KINDS = (*ROBOT_FAULTS, "tuner-stall")


def parse_injections(texts: list[str], sim: bool) -> list[tuple[str, float]]:
    """``--inject KIND@SECONDS`` values as (kind, s); UsageError for a bad one or without --sim."""
    from ..common.errors import UsageError

    out = []
    for text in texts:
        kind, sep, when = text.partition("@")
        if not sep or kind not in INJECT_KINDS:
            raise UsageError(f"--inject takes KIND@SECONDS with KIND one of {', '.join(INJECT_KINDS)}, got {text!r}")
        try:
            seconds = float(when)
        except ValueError:
            raise UsageError(f"--inject {text!r}: SECONDS must be a number") from None
        if not (math.isfinite(seconds) and seconds >= 0):
            raise UsageError(f"--inject {text!r}: SECONDS must be finite and >= 0")
        out.append((kind, seconds))
    if out and not sim:
        raise UsageError("--inject rehearses faults on the simulated robot: give --sim, not --host")
    return out


def add_parser(sub) -> None:
    """Register ``jerkadm deploy`` on the subcommands ``sub``."""
    p = sub.add_parser("deploy", help="run the controller with a tuner on a UR e-series arm over RTDE (or --sim)")
    where = p.add_mutually_exclusive_group(required=True)
    where.add_argument("--host", help='the robot\'s IP address (needs the [robot] extra: pip install "jerkadm[robot]")')
    where.add_argument(
        "--sim",
        action="store_true",
        help="the same path on the MuJoCo UR3e with real-time pacing (Exp I's hand pushes): a dry run",
    )
    who = p.add_mutually_exclusive_group(required=True)
    who.add_argument("--policy", help="a training run directory (it holds pickles: only runs you trust)")
    who.add_argument("--params", help="constant parameters: table1, simplejerk, linear or a tune-fixed result JSON")
    p.add_argument("--joints", default="0", help="admittance-controlled joints, e.g. 0 or 0,1,2 (default 0)")
    p.add_argument("--duration", type=float, default=DEFAULT_DURATION, help="s (default %(default)s)")
    p.add_argument("--log", default=DEFAULT_LOG, help="the log to write (.npz; a .png figure beside it)")
    p.add_argument("--frequency", type=float, default=CONTROL_FREQUENCY, help="RTDE rate, Hz (default %(default)s)")
    p.add_argument(
        "--deadzone", default=str(EXP1_DEADZONE), help="F of (34), Nm: one number or six (default Exp I's 28)"
    )
    p.add_argument("--pd", default=None, help="desired position of the controlled joints, rad (default the start pose)")
    p.add_argument(
        "--window-center", default=None, help="centre of the joint window, six angles in rad (default the start pose)"
    )
    p.add_argument("--window-halfwidth", type=float, default=DEFAULT_WINDOW_HALFWIDTH, help="rad (default %(default)s)")
    p.add_argument(
        "--speed-limit",
        type=float,
        default=DEFAULT_SPEED_LIMIT,
        help="largest joint speed, measured or commanded, rad/s (default %(default)s)",
    )
    p.add_argument(
        "--torque-limit",
        default=None,
        help="largest |f_g - k_c c| of a controlled joint, Nm: one number or six "
        f"(default {TORQUE_LIMIT_FRACTION:g} x the UR3e's joint torque limits)",
    )
    p.add_argument(
        "--overrun-streak",
        type=int,
        default=DEFAULT_OVERRUN_STREAK,
        help="ticks in a row over T that stop the run (default %(default)s)",
    )
    p.add_argument(
        "--payload-mass", type=float, default=0.0, help="kg on the flange, for the gravity model (default 0)"
    )
    p.add_argument("--payload-com", default="0,0,0", help="its centre of mass in the flange frame, m (x,y,z)")
    p.add_argument(
        "--gravity-scale", type=float, default=1.0, help="gravity-model calibration factor (jerkadm identify)"
    )
    p.add_argument(
        "--preflight-ticks", type=int, default=DEFAULT_PREFLIGHT_TICKS, help="cycles the pre-flight averages at rest"
    )
    p.add_argument(
        "--controller", choices=("compiled", "numpy"), default="compiled", help="controller backend (default compiled)"
    )
    p.add_argument(
        "--max-misses",
        type=int,
        default=DEFAULT_MAX_MISSES,
        help="late tuner decisions in a row that stop the robot (default %(default)s)",
    )
    p.add_argument(
        "--max-lateness",
        type=float,
        default=DEFAULT_MAX_LATENESS,
        help="total lateness of the cycles (time beyond T, summed) that stops the run, s (default %(default)s)",
    )
    p.add_argument(
        "--rt-priority",
        type=int,
        default=None,
        help="ur_rtde's real-time priority for its threads (needs the rights: see the README; default ur_rtde's)",
    )
    p.add_argument(
        "--inject",
        action="append",
        default=[],
        metavar="KIND@SECONDS",
        help=f"--sim only, repeatable: a fault at SECONDS after the pre-flight; KIND one of {', '.join(INJECT_KINDS)}",
    )
    p.add_argument(
        "--plant-config",
        default=None,
        help="a plant config from jerkadm identify: its gravity_scale enters the "
        "force estimate; a tuner trained with observe_plant sees its servo bandwidth and friction; "
        "with --sim its deadtime and current noise make the simulated robot",
    )
    p.add_argument("--seed", type=int, default=0, help="--sim: seed of the current noise (default 0)")
    p.set_defaults(func=run)


def config_from_args(args) -> DeployConfig:
    """The :class:`DeployConfig` of parsed arguments (UsageError for a bad value)."""
    from ..common.errors import UsageError

    joints = tuple(float(x) for x in floats(args.joints, "--joints", tuple(range(1, 7))))
    joints = tuple(int(j) if float(j).is_integer() else j for j in joints)  # 0.5 stays, and is refused below
    if not (math.isfinite(args.frequency) and args.frequency > 0):
        raise UsageError(f"--frequency must be positive, got {args.frequency!r}")
    if args.rt_priority is not None and args.rt_priority < 0:
        raise UsageError(f"--rt-priority must be >= 0, got {args.rt_priority!r}")
    try:
        return _config_from_args(args, joints)
    except ValueError as err:  # DeployConfig refuses a field: say it as a usage error
        raise UsageError(str(err)) from None


def _config_from_args(args, joints: tuple) -> DeployConfig:
    """The DeployConfig of parsed arguments; ValueError (from DeployConfig) for a bad value."""
    deadzone = floats(args.deadzone, "--deadzone", (1, N_JOINTS))
    pd = floats(args.pd, "--pd", (len(joints),)) if args.pd is not None else None
    center = floats(args.window_center, "--window-center", (N_JOINTS,)) if args.window_center is not None else None
    torque = (
        floats(args.torque_limit, "--torque-limit", (1, N_JOINTS))
        if args.torque_limit is not None
        else DEFAULT_TORQUE_LIMITS
    )
    return DeployConfig(
        joints=joints,
        duration=args.duration,
        deadzone=deadzone if len(deadzone) > 1 else deadzone[0],
        pd=pd,
        window_center=center,
        window_halfwidth=args.window_halfwidth,
        speed_limit=args.speed_limit,
        torque_limits=tuple(np.broadcast_to(torque, (N_JOINTS,)).tolist()),
        overrun_streak=args.overrun_streak,
        payload_mass=args.payload_mass,
        # floats() checked the count: three numbers
        payload_com=cast("tuple[float, float, float]", floats(args.payload_com, "--payload-com", (3,))),
        gravity_scale=args.gravity_scale,
        preflight_ticks=args.preflight_ticks,
        controller_backend=args.controller,
        max_misses=args.max_misses,
        max_lateness=args.max_lateness,
    )


def sim_robot(cfg: DeployConfig, variant: str, *, clock, seed: int = 0, plant_config: dict | None = None):
    """The --sim robot: the MuJoCo UR3e in Exp I's world for ``cfg.duration``, with current noise."""
    from jerkadm_env.robots.rtde.double import SimRobot
    from jerkadm_env.tasks.experiment import Experiment, experiment_config

    plant = dict(plant_config or {})
    overrides = {**plant.get("overrides", {}), **({"deadtime": plant["deadtime"]} if "deadtime" in plant else {})}
    exp_cfg = experiment_config(SIM_EXPERIMENT, duration=cfg.duration, **overrides)
    exp = Experiment(exp_cfg, cast("Variant", variant), seed=seed, compiled=False)  # it takes a name too (a StrEnum)
    return SimRobot(
        exp,
        clock=clock,
        current_noise_std=exp_cfg.current_noise_std,
        seed=seed,
        payload_mass=cfg.payload_mass,  # the simulated robot is set up as the command line says
        payload_cog=cfg.payload_com,
    )


def run(args, clock=None, decision_wait: float | None = None) -> int:
    """``jerkadm deploy``: returns the exit code (0, EXIT_REFUSED, or the stop's own code).

    ``clock`` replaces the real clock (tests pace --sim on a virtual one); ``decision_wait``: see run_deploy.
    SIGINT, SIGTERM and SIGHUP stop the robot; a second one during the stop is ignored.
    """
    from jerkadm_env.robots.rtde.plant import MissingRobotExtra, RobotConnectionError, probe

    from ..common.errors import UsageError

    cfg = config_from_args(args)
    injections = parse_injections(args.inject, bool(args.sim))
    if not args.sim:
        try:  # before the policy loads and the tuner warms up: a wrong address fails at once
            probe(args.host)
        except RobotConnectionError as exc:
            raise UsageError(str(exc)) from exc
    plant_config = None
    if args.plant_config:
        from ..training.plant_config import read_plant_config

        plant_config = read_plant_config(args.plant_config)
        scale = plant_config.get("overrides", {}).get("gravity_scale")
        if scale is not None and args.gravity_scale == 1.0:  # the flag, when given, wins
            cfg = dataclasses.replace(cfg, gravity_scale=float(scale))
    try:  # before connecting: the watchdog starts with pacing
        tuner = make_tuner(args.policy, args.params, cfg.joints, (plant_config or {}).get("overrides"))
    except ValueError as exc:  # a plant-aware tuner without its plant config, or a config without its values
        raise UsageError(str(exc)) from exc
    if abs(1.0 / args.frequency - tuner.control_period) > PERIOD_TOLERANCE * tuner.control_period:
        raise UsageError(
            f"--frequency {args.frequency:g} Hz: the policy runs at T = {tuner.control_period * MS:g} ms "
            f"({1.0 / tuner.control_period:g} Hz), the RTDE rate of an e-series; give that or leave it out"
        )
    clock = clock or MonotonicClock()
    if decision_wait is None:
        decision_wait = 0.0 if isinstance(clock, MonotonicClock) else VIRTUAL_DECISION_WAIT
    from ..deploy.tuner_process import TunerDied

    try:  # forked before ur_rtde starts its threads (a fork copies none of them, and none of their locks)
        started = start_tuner(cfg, tuner, decision_wait)
    except TunerDied as exc:
        print(f"deploy: refused to move: the tuner did not start: {exc}")
        return EXIT_REFUSED
    factories = {}
    stalls: list[tuple[int, float]] = []
    if args.sim:
        robot = sim_robot(cfg, tuner.variant, clock=clock, seed=args.seed, plant_config=plant_config)
        factories = {"control_factory": robot.control, "receive_factory": robot.receive}
        lead = cfg.preflight_ticks - 1  # the robot's cycles before the run's first tick
        for kind, seconds in injections:
            tick = int(round(seconds / tuner.control_period))
            if kind == "tuner-stall":
                stalls.append((tick, math.inf))
            else:
                robot.schedule(kind, lead + tick)
    host = SIM_HOST if args.sim else args.host
    try:
        plant = RTDEPlant(
            host,
            args.frequency,
            clock=clock,
            overrun_streak=cfg.overrun_streak,
            max_lateness=cfg.max_lateness,
            rt_priority=args.rt_priority,
            **factories,
        )
    except (MissingRobotExtra, RobotConnectionError) as exc:
        started.process.close()
        raise UsageError(str(exc)) from exc
    where = "the simulated UR3e (real-time pacing)" if args.sim else f"the robot at {host}"
    print(f"deploy: {where}, joints {list(cfg.joints)}, {cfg.duration:g} s; Ctrl-C stops it")
    with StopSignals() as signals:
        result = run_deploy(plant, cfg, tuner, tuner_stalls=tuple(stalls), decision_wait=decision_wait, started=started)
        extra = {
            "host": host,
            "sim": bool(args.sim),
            "policy": args.policy,
            "params": args.params,
            "inject": [f"{k}@{t:g}" for k, t in injections],
            "signal": signals.first,
        }
        path = write_log(args.log, result, cfg, extra)
        png = plot_log(os.path.splitext(path)[0] + ".png", result)
    if result.refused:
        print(f"deploy: refused to move: {result.reason}")
    elif result.reason:
        print(
            f"deploy: stopped after {result.ticks * result.dt:.3f} s ({result.status.name}, exit "
            f"{result.exit_code}): {result.reason}"
        )
    else:
        print(f"deploy: completed {result.ticks * result.dt:.3f} s")
    for err in result.stop_errors:
        print(f"deploy: while stopping: {err}")
    print(f"deploy: timing: {format_timing(timing_summary(result))}")
    print(f"deploy: wrote {path} and {png}")
    return result.exit_code
