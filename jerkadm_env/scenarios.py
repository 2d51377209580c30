"""The paper's Experiments I-III on the simulated UR3e.

``run_experiment(name, variant, seed=0, **overrides) -> Trace`` runs one
experiment with one controller variant. Defaults are the paper's Table 1 and
Sec. 4; every field of :class:`ExperimentConfig` can be overridden by keyword
(unknown keywords raise ValueError).

exp1 (Sec. 4.3, Fig. 8)
    Joint 0 only, pd = 0, F = 28 Nm. The other joints hold the pose
    ``HOME_POSE``. The experimenter's hand is a spring-damper between a hand
    trajectory and the "ee" site. Phases: ``rest`` (hand away), ``A`` (the
    hand pushes: its target turns about the base axis by ``push_angle`` on a
    minimum-jerk profile lasting ``push_time``, the robot follows once the
    torque exceeds F, then comes to rest against the hand), ``B``
    (the hand grasps firmly and holds: the stiffness rises to
    ``grasp_stiffness`` with the target placed so that the hand's force does
    not jump), ``release`` (zero force; the robot returns
    to pd).
exp2 (Sec. 4.4, Fig. 9)
    Joint 0 only, F = 6 Nm. pd = -2.67 rad, then d(pd)/dt = -0.01 rad/s from
    t = 1 s. The aluminium pole stands where the tool touches it at joint 0 =
    pd0 - ``contact_offset`` (0.006 rad: about t = 1.6 s). Phases:
    ``approach`` until the first contact, ``contact`` after.
exp3 (Sec. 4.5, Fig. 10)
    All joints, K = 0, F = {4, 6, 3, 1, 0.5, 0.4} Nm. The hand grasps the
    tool (it also holds its orientation, through the scene's grip springs)
    and moves the ee along a horizontal circle of radius ``circle_radius``.
    Phase ``circle``.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from .controller import AdmittanceParams, JerkLimitedAdmittance, LimiterParams
from .loop import LOG_FIELDS, SPEEDJ_ACCELERATION, AdmittanceLoop, LoopLog
from .robot import CONTROL_PERIOD, URPlant
from .sensing import ForceEstimator

__all__ = [
    "EXPERIMENTS",
    "Experiment",
    "ExperimentConfig",
    "Trace",
    "run_experiment",
    "experiment_config",
    "HOME_POSE",
]

#: Pose of all experiments (rad; joint 0 replaced by pd0 in exp2): upper arm
#: raised, forearm level, tool pointing radially outwards. A force on the tool
#: tangent to joint 0's motion then loads joint 0 (lever ~0.49 m) and none of
#: the 9 Nm wrist joints, which with the tool pointing down would see up to
#: 0.16 Nm per N and stop the robot before joint 0 passes its 28 Nm deadzone.
HOME_POSE = (0.0, -1.2, 1.2, -math.pi / 2, 0.0, 0.0)
#: Experiment II's initial joint 0 angle (rad, paper Sec. 4.4).
EXP2_PD0 = -2.67
#: Paper Sec. 4.4: d(pd)/dt = -0.01 rad/s from t = 1 s.
EXP2_PD_RATE = -0.01
EXP2_RAMP_START = 1.0
#: Joint 0 travel from pd0 to first contact (rad): 0.6 s at 0.01 rad/s.
EXP2_CONTACT_OFFSET = 0.006

#: Deadzones F (Nm) of the paper: Exp I 28 Nm, Exp II 6 Nm, Exp III per joint.
EXP1_DEADZONE = 28.0
EXP2_DEADZONE = 6.0
EXP3_DEADZONE = (4.0, 6.0, 3.0, 1.0, 0.5, 0.4)

#: Standard deviation of the simulated current noise, A (a few percent of the
#: rated current of a UR3e joint; with k_t = 18 Nm/A, 0.02 A is 0.36 Nm).
DEFAULT_CURRENT_NOISE = 0.02

EXPERIMENTS = ("exp1", "exp2", "exp3")


@dataclasses.dataclass(frozen=True)
class ExperimentConfig:
    """Everything one experiment run depends on (units in the comments)."""

    name: str
    duration: float  # s
    joints: tuple[int, ...]  # admittance-controlled joints
    q0: tuple[float, ...]  # rad, initial pose of all six joints
    deadzone: float | tuple[float, ...]  # Nm, F of (34) for all six joints
    # Table 1
    M: float = 0.0625  # kg m^2
    B: float = 0.5  # Nm s/rad
    K: float = 1.0  # Nm/rad
    V: float = 1.5  # rad/s
    A: float = 5.0  # rad/s^2
    J: float = 300.0  # rad/s^3
    P: float = 0.015  # s
    H: float = 3000.0  # 1/s
    Js: float = 500.0  # rad/s^3
    Jy: float = 30.0  # rad/s^3
    # robot and sensing
    deadtime: float = 0.006  # s
    speedj_acceleration: float = SPEEDJ_ACCELERATION  # A*, rad/s^2
    current_noise_std: float = DEFAULT_CURRENT_NOISE  # A
    gravity_scale: float = 1.0  # gravity-model calibration factor
    plant_kwargs: dict = dataclasses.field(default_factory=dict)  # URPlant keyword arguments
    # exp1: the hand
    t_push: float = 0.5  # s, start of Period A
    t_grasp: float = 3.5  # s, start of Period B
    t_release: float = 6.0  # s, end of Period B
    push_angle: float = 0.6  # rad, hand travel about the base axis in Period A
    push_time: float = 2.2  # s, duration of that travel; the robot then comes to rest before B
    push_stiffness: float = 800.0  # N/m, a relaxed pushing arm
    push_damping: float = 40.0  # N s/m
    grasp_stiffness: float = 3000.0  # N/m, a firm grip
    grasp_damping: float = 80.0  # N s/m
    # exp2: the pole
    pd0: float = EXP2_PD0  # rad
    pd_rate: float = EXP2_PD_RATE  # rad/s
    ramp_start: float = EXP2_RAMP_START  # s
    contact_offset: float = EXP2_CONTACT_OFFSET  # rad
    pole_stiffness_scale: float = 1.0  # contact stiffness / the scene's 5e4 N/m (damping ratio kept)
    # exp3: the circle
    circle_radius: float = 0.08  # m
    circle_period: float = 4.0  # s
    circle_ramp: float = 1.0  # s, time to reach full angular speed
    hand_stiffness: float = 800.0  # N/m
    hand_damping: float = 40.0  # N s/m
    grip_stiffness: float = 150.0  # N/m of each grip spring: ~6 Nm/rad holding the tool's orientation
    grip_damping: float = 5.0  # N s/m

    def admittance(self) -> AdmittanceParams:
        return AdmittanceParams(M=self.M, B=self.B, K=self.K)

    def limiter(self) -> LimiterParams:
        return LimiterParams(V=self.V, A=self.A, J=self.J, P=self.P, H=self.H, Js=self.Js, Jy=self.Jy)


_DEFAULTS: dict[str, dict[str, Any]] = {
    "exp1": dict(duration=9.0, joints=(0,), q0=HOME_POSE, deadzone=EXP1_DEADZONE),
    "exp2": dict(
        duration=4.0,
        joints=(0,),
        q0=(EXP2_PD0,) + HOME_POSE[1:],
        deadzone=EXP2_DEADZONE,
    ),
    "exp3": dict(duration=9.0, joints=tuple(range(6)), q0=HOME_POSE, deadzone=EXP3_DEADZONE, K=0.0),
}


def experiment_config(name: str, **overrides: Any) -> ExperimentConfig:
    """The configuration of experiment ``name`` with ``overrides`` applied.

    Raises:
        ValueError: for an unknown experiment or an unknown override.
    """
    if name not in _DEFAULTS:
        raise ValueError(f"unknown experiment {name!r}; choose one of {EXPERIMENTS}")
    valid = {f.name for f in dataclasses.fields(ExperimentConfig)} - {"name"}
    unknown = sorted(set(overrides) - valid)
    if unknown:
        raise ValueError(f"unknown override(s) {unknown} for {name}; valid: {sorted(valid)}")
    fields = {**_DEFAULTS[name], **overrides}
    return ExperimentConfig(name=name, **fields)


@dataclasses.dataclass
class Trace:
    """Per-tick record of one experiment run.

    Arrays have shape (ticks,) or (ticks, n), n = number of controlled joints
    (``pd``, ``q_cmd``, ``v_cmd``, ``a_cmd``, ``j_cmd``, ``j_star``, ``f``,
    ``bound``) or 6 (``q``, ``qd``, ``target_qd``, ``tau_motor``). Units: t s;
    pd, q_cmd, q rad; v_cmd, qd, target_qd rad/s; a_cmd rad/s^2; j_cmd, j_star
    rad/s^3; tau_motor (f_hat_c = k_c c) and f Nm. ``contact`` is True while
    the tool touches the pole; ``phase`` names each tick's period.
    """

    name: str
    variant: str
    seed: int
    config: ExperimentConfig
    t: np.ndarray
    pd: np.ndarray
    q_cmd: np.ndarray
    v_cmd: np.ndarray
    a_cmd: np.ndarray
    j_cmd: np.ndarray
    j_star: np.ndarray
    bound: np.ndarray
    f: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    target_qd: np.ndarray
    tau_motor: np.ndarray
    contact: np.ndarray
    phase: np.ndarray
    stop_reason: str | None = None
    hand_force: np.ndarray | None = None  # N, world, exp1/exp3

    @property
    def dt(self) -> float:
        """Control period T, s."""
        return CONTROL_PERIOD

    @property
    def joints(self) -> tuple[int, ...]:
        return self.config.joints

    def mask(self, phase: str) -> np.ndarray:
        """Boolean mask of the ticks in ``phase``."""
        return self.phase == phase


def _min_jerk(s: np.ndarray | float) -> np.ndarray | float:
    """Minimum-jerk profile 10 s^3 - 15 s^4 + 6 s^5 on s in [0, 1] (clipped)."""
    s = np.clip(s, 0.0, 1.0)
    return s**3 * (10.0 - 15.0 * s + 6.0 * s * s)


def _rotate_z(p: np.ndarray, angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([c * p[0] - s * p[1], s * p[0] + c * p[1], p[2]])


def _ee_at(plant: URPlant, q: np.ndarray) -> np.ndarray:
    """The ee site's world position (m) at pose q (rad); leaves the plant reset at q."""
    plant.reset(np.asarray(q, dtype=float))
    return plant.ee_position()


def place_pole_for_contact(plant: URPlant, q_contact: np.ndarray) -> np.ndarray:
    """Put the pole where the tool touches it when joint 0 reaches q_contact[0]
    moving in the negative direction; returns the pole foot position (m)."""
    import mujoco

    ee = _ee_at(plant, q_contact)
    radial = np.array([ee[0], ee[1], 0.0])
    radial /= np.linalg.norm(radial)
    motion = -np.array([-radial[1], radial[0], 0.0])  # d(ee)/d(q0) is z x r; q0 decreases
    m = plant.model
    r_pole = float(m.geom_size[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "pole_geom")][0])
    r_tool = float(m.geom_size[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "ee_geom")][0])
    foot = np.array([ee[0], ee[1], 0.0]) + motion * (r_pole + r_tool)
    plant.set_pole_position(foot)
    return foot


POLE_PAIR = "tool_pole"


class Experiment:
    """One run of an experiment that can be advanced window by window.

    ``run_experiment`` runs it to the end; the tuning environment runs it in
    windows of ``ticks_per_step`` ticks and changes the limiter between them.

    Args:
        cfg: the experiment configuration (see :func:`experiment_config`).
        variant: controller variant.
        seed: seed of the current noise.
        limiter: initial limiter parameters (default: those in ``cfg``).
    """

    def __init__(self, cfg: ExperimentConfig, variant: str, seed: int = 0, limiter: LimiterParams | None = None):
        self.cfg, self.variant, self.seed = cfg, variant, seed
        scene = "pole" if cfg.name == "exp2" else "hand"
        plant = self.plant = URPlant(scene, deadtime=cfg.deadtime, **cfg.plant_kwargs)
        deadzone = np.broadcast_to(np.asarray(cfg.deadzone, dtype=float), (6,))
        estimator = ForceEstimator(
            plant.torque_constants,
            deadzone,
            plant.gravity_torque,
            current_noise_std=cfg.current_noise_std,
            gravity_scale=cfg.gravity_scale,
            rng=np.random.default_rng(seed),
        )
        ctrl = JerkLimitedAdmittance(
            cfg.admittance(), limiter or cfg.limiter(), plant.control_period, n_dof=len(cfg.joints), variant=variant
        )
        self.controller = ctrl
        self.loop = AdmittanceLoop(plant, ctrl, estimator, cfg.joints, speedj_acceleration=cfg.speedj_acceleration)
        self.T = plant.control_period
        self.ticks = int(round(cfg.duration / self.T))
        self.k = 0  # ticks run so far
        self.phase = np.empty(self.ticks, dtype=object)
        self.contact = np.zeros(self.ticks, dtype=bool)
        self.hand_force = np.zeros((self.ticks, 3))
        q0 = np.asarray(cfg.q0, dtype=float)
        self._joints = list(cfg.joints)
        if cfg.name == "exp2":
            self._setup_pole(q0)
        else:
            plant.reset(q0)
            self.loop.reset(pd0=q0[self._joints])
            self._pd_fixed = q0[self._joints]
            self._hand_origin = plant.ee_position()
            if cfg.name == "exp3":
                plant.set_hand_stiffness(cfg.hand_stiffness, cfg.hand_damping)
                plant.set_grip_stiffness(cfg.grip_stiffness, cfg.grip_damping)
        self._touched = False

    # ------------------------------------------------------------ setup
    def _setup_pole(self, q0: np.ndarray) -> None:
        cfg, plant = self.cfg, self.plant
        import mujoco

        pid = mujoco.mj_name2id(plant.model, mujoco.mjtObj.mjOBJ_PAIR, POLE_PAIR)
        scale = cfg.pole_stiffness_scale
        if not (math.isfinite(scale) and scale > 0):
            raise ValueError(f"pole_stiffness_scale must be positive, got {scale!r}")
        # direct solref (-k, -b): K in N/m is proportional to k; b ~ sqrt(k) keeps the damping ratio
        plant.model.pair_solref[pid, 0] *= scale
        plant.model.pair_solref[pid, 1] *= math.sqrt(scale)
        q_contact = q0.copy()
        q_contact[0] = cfg.pd0 + math.copysign(cfg.contact_offset, cfg.pd_rate)
        place_pole_for_contact(plant, q_contact)
        plant.reset(q0)
        self.loop.reset(pd0=cfg.pd0)

    # ------------------------------------------------------------ per tick
    def pd_at(self, k: int):
        """Desired position of the controlled joints at tick k, rad."""
        cfg = self.cfg
        if cfg.name == "exp2":
            return cfg.pd0 + cfg.pd_rate * max(k * self.T - cfg.ramp_start, 0.0)
        return self._pd_fixed

    def before_tick(self, k: int) -> None:
        """Move the hand (or read the contact) before tick k; label its phase."""
        cfg, plant, t = self.cfg, self.plant, k * self.T
        if cfg.name == "exp2":
            self.contact[k] = touching = plant.ee_contact()
            self._touched = self._touched or touching
            self.phase[k] = "contact" if self._touched else "approach"
            return
        if cfg.name == "exp1":
            if t < cfg.t_push:
                self.phase[k] = "rest"
                plant.set_hand_stiffness(0.0, 0.0)
                plant.set_hand_target(plant.ee_position())
            elif t < cfg.t_grasp:
                if k == 0 or self.phase[k - 1] != "A":  # the hand arrives at the ee
                    self._hand_origin = plant.ee_position()
                self.phase[k] = "A"
                s = _min_jerk((t - cfg.t_push) / cfg.push_time)
                plant.set_hand_stiffness(cfg.push_stiffness, cfg.push_damping)
                plant.set_hand_target(_rotate_z(self._hand_origin, cfg.push_angle * float(s)))
            elif t < cfg.t_release:
                if k == 0 or self.phase[k - 1] != "B":
                    # The hand grips the ee where it is and keeps pushing as
                    # hard as it did: the stiffer spring is pre-stretched so
                    # that the force stays continuous.
                    plant.set_hand_target(plant.ee_position() + plant.hand_force() / cfg.grasp_stiffness)
                self.phase[k] = "B"
                plant.set_hand_stiffness(cfg.grasp_stiffness, cfg.grasp_damping)
            else:
                self.phase[k] = "release"
                plant.set_hand_stiffness(0.0, 0.0)
        else:  # exp3: angle with the angular speed ramped in smoothly over circle_ramp
            omega = 2.0 * math.pi / cfg.circle_period
            if t < cfg.circle_ramp:
                angle = omega * t * t / (2.0 * cfg.circle_ramp)
            else:
                angle = omega * (t - cfg.circle_ramp / 2.0)
            self.phase[k] = "circle"
            center = self._hand_origin - np.array([cfg.circle_radius, 0.0, 0.0])
            plant.set_hand_target(center + cfg.circle_radius * np.array([math.cos(angle), math.sin(angle), 0.0]))
        self.hand_force[k] = plant.hand_force()

    # ------------------------------------------------------------ running
    @property
    def done(self) -> bool:
        """True once all ticks have run or the run stopped."""
        return self.k >= self.ticks or self.loop.stop_reason is not None

    def run(self, ticks: int | None = None) -> LoopLog:
        """Run the next ``ticks`` ticks (default: to the end); return their log."""
        k0 = self.k
        n = self.ticks - k0 if ticks is None else min(int(ticks), self.ticks - k0)
        log = self.loop.run(n, lambda k: self.pd_at(k0 + k), before_tick=lambda k: self.before_tick(k0 + k))
        self.k += log.ticks
        return log

    def trace(self, log: LoopLog) -> Trace:
        """The :class:`Trace` of a log that covers the run from tick 0."""
        n = log.ticks
        return Trace(
            name=self.cfg.name,
            variant=self.variant,
            seed=self.seed,
            config=self.cfg,
            t=np.arange(n) * self.T,
            **{name: getattr(log, name) for name in LOG_FIELDS},
            contact=self.contact[:n].copy(),
            phase=self.phase[:n].astype(str),
            stop_reason=log.stop_reason,
            hand_force=self.hand_force[:n].copy() if self.cfg.name != "exp2" else None,
        )


def run_experiment(name: str, variant: str, seed: int = 0, **overrides: Any) -> Trace:
    """Run experiment ``name`` ("exp1", "exp2", "exp3") with ``variant``
    ("proposed", "simple", "linear"); see the module doc and :class:`Trace`."""
    exp = Experiment(experiment_config(name, **overrides), variant, seed)
    return exp.trace(exp.run())
