"""Tasks: what an episode asks of the robot, shared by the simulator and a real arm.

A task is the part of an experiment that does not depend on the plant:
its duration, the desired position p_d(k) as an array, the phase labels,
the schedule of events at which the world changes (the hand arrives,
grasps, lets go), the hand's trajectory between them, and the randomised
family an environment draws episodes from (:data:`RANDOMIZATION`,
:func:`draw_config`). The world the task acts on (hand, pole, contact) is
a set of named :class:`jerkadm_env.robots.sim.plant.URPlant` methods; Experiment
(:mod:`jerkadm_env.tasks.experiment`) joins the two with the loop.

Units: s, rad, m, N/m, N s/m, Nm.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Any, ClassVar

import numpy as np

from ..control.admittance import AdmittanceParams, LimiterParams
from ..control.params import (
    TABLE1_A,
    TABLE1_B,
    TABLE1_H,
    TABLE1_J,
    TABLE1_JS,
    TABLE1_JY,
    TABLE1_K,
    TABLE1_M,
    TABLE1_P,
    TABLE1_V,
)
from ..loop.admittance_loop import SPEEDJ_ACCELERATION
from ..robots.sim.plant import SERVO_BANDWIDTH_HZ
from ..robots.ur3e import DEFAULT_DEADTIME, N_JOINTS

__all__ = [
    "EXPERIMENTS",
    "ExperimentConfig",
    "experiment_config",
    "Task",
    "HandGuideTask",
    "PoleContactTask",
    "CircleTask",
    "TASKS",
    "make_task",
    "place_pole_for_contact",
    "RANDOMIZATION",
    "DEADTIME_STEP",
    "draw_config",
    "drawn_fields",
    "check_ranges",
    "check_mixture",
    "pick_component",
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
    M: float = TABLE1_M  # kg m^2
    B: float = TABLE1_B  # Nm s/rad
    K: float = TABLE1_K  # Nm/rad
    V: float = TABLE1_V  # rad/s
    A: float = TABLE1_A  # rad/s^2
    J: float = TABLE1_J  # rad/s^3
    P: float = TABLE1_P  # s
    H: float = TABLE1_H  # 1/s
    Js: float = TABLE1_JS  # rad/s^3
    Jy: float = TABLE1_JY  # rad/s^3
    # robot and sensing
    deadtime: float = DEFAULT_DEADTIME  # s
    speedj_acceleration: float = SPEEDJ_ACCELERATION  # A*, rad/s^2
    current_noise_std: float = DEFAULT_CURRENT_NOISE  # A
    gravity_scale: float = 1.0  # gravity-model calibration factor (the real f_g / the model's)
    # the robot itself: what identify cannot pin down (URPlant.set_servo_bandwidth, set_friction, ...)
    servo_bandwidth: float = SERVO_BANDWIDTH_HZ  # Hz, the servo's closed-loop triple pole
    coulomb_scale: float = 1.0  # x the model's Coulomb friction (UR3E_COULOMB_FRICTION, Nm)
    viscous_scale: float = 1.0  # x the model's viscous friction (UR3E_VISCOUS_FRICTION, Nm s/rad)
    armature_scale: float = 1.0  # x the model's rotor inertia (UR3E_ARMATURE, kg m^2)
    payload_mass: float = 0.0  # kg, a point mass on the flange z axis (the force estimate knows it)
    payload_com_z: float = 0.0  # m, its distance from the flange along z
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
        """The admittance of this configuration: M (kg m^2), B (Nm s/rad), K (Nm/rad)."""
        return AdmittanceParams(M=self.M, B=self.B, K=self.K)

    def limiter(self) -> LimiterParams:
        """The limiter of this configuration (checked by :class:`LimiterParams`).

        V (rad/s), A (rad/s^2), J, Js, Jy (rad/s^3), P (s), H (1/s).
        """
        return LimiterParams(V=self.V, A=self.A, J=self.J, P=self.P, H=self.H, Js=self.Js, Jy=self.Jy)


_DEFAULTS: dict[str, dict[str, Any]] = {
    "exp1": dict(duration=9.0, joints=(0,), q0=HOME_POSE, deadzone=EXP1_DEADZONE),
    "exp2": dict(
        duration=4.0,
        joints=(0,),
        q0=(EXP2_PD0,) + HOME_POSE[1:],
        deadzone=EXP2_DEADZONE,
    ),
    "exp3": dict(duration=9.0, joints=tuple(range(N_JOINTS)), q0=HOME_POSE, deadzone=EXP3_DEADZONE, K=0.0),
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


#: The randomised family of each experiment: field -> (low, high), drawn
#: uniformly (deadtime on a DEADTIME_STEP grid, the fields of LOG_UNIFORM
#: log-uniformly) by :func:`draw_config`, group by group in this order:
#: "common", the experiment's, then "robot".
#:
#: "robot" is what ``jerkadm identify`` cannot pin down on a real UR3e (UR publishes none
#: of it), so a tuner trained on these draws does not rely on the model's guesses:
#:
#: - ``servo_bandwidth`` 15-40 Hz: the model's 25 Hz is a design choice, not a measurement;
#:   a factor 1.6 either way spans a softer servo (at 15 Hz its stiffness at a 0.4 m lever,
#:   ~1e5 N/m, nears the pole's 5e4 N/m) and a stiffer one than any UR documents.
#: - ``coulomb_scale``, ``viscous_scale`` 0.5-2: the model's friction is an estimate of 2-4 %
#:   of rated torque; strain-wave gear friction varies about twofold with temperature and load.
#: - ``armature_scale`` 0.75-1.33: the rotor inertias are estimated from the motor class
#:   (1e-6..2e-5 kg m^2 at the rotor), a third either way.
#: - ``gravity_scale`` 0.95-1.05: what is left after identify's calibration, the spread of
#:   UR's published link masses against a real arm (a few percent).
#: - ``payload_mass`` 0-0.5 kg at ``payload_com_z`` 0-0.06 m: the light tools of force-control
#:   tasks (a rod, a probe, a small gripper), well inside the UR3e's rated 3 kg.
RANDOMIZATION: dict[str, dict[str, tuple[float, float]]] = {
    "common": {"deadtime": (0.004, 0.008), "current_noise_std": (0.01, 0.04)},
    "exp1": {
        "push_stiffness": (500.0, 1200.0),
        "push_damping": (25.0, 60.0),
        "grasp_stiffness": (2000.0, 4000.0),
        "grasp_damping": (60.0, 120.0),
        "push_angle": (0.4, 0.7),
        "push_time": (1.8, 2.6),
    },
    "exp2": {"pole_stiffness_scale": (0.4, 2.0), "contact_offset": (0.003, 0.012)},
    "exp3": {"hand_stiffness": (500.0, 1200.0), "circle_radius": (0.05, 0.1), "circle_period": (3.5, 5.0)},
    "robot": {
        "servo_bandwidth": (15.0, 40.0),
        "coulomb_scale": (0.5, 2.0),
        "viscous_scale": (0.5, 2.0),
        "armature_scale": (0.75, 1.33),
        "gravity_scale": (0.95, 1.05),
        "payload_mass": (0.0, 0.5),
        "payload_com_z": (0.0, 0.06),
    },
}
#: The physics timestep (s): deadtimes are drawn as multiples of it.
DEADTIME_STEP = 0.0005
#: Fields drawn on a log scale.
LOG_UNIFORM = ("pole_stiffness_scale", "servo_bandwidth", "coulomb_scale", "viscous_scale")
#: The order in which the groups of RANDOMIZATION are drawn (after the experiment's own).
DRAW_GROUPS = ("common", None, "robot")


def drawn_fields(name: str) -> dict[str, tuple[float, float]]:
    """Every field experiment ``name`` draws, with its (low, high) range, in drawing order."""
    out: dict[str, tuple[float, float]] = {}
    for group in DRAW_GROUPS:
        out.update(RANDOMIZATION[group or name])
    return out


def check_ranges(ranges: dict[str, Any] | None) -> dict[str, tuple[float, float]]:
    """``ranges`` (field -> (low, high)) checked against the drawn fields of every experiment.

    Raises:
        ValueError: an unknown field, a range that is not two finite numbers, or low > high.
    """
    known = {key for name in EXPERIMENTS for key in drawn_fields(name)}
    out: dict[str, tuple[float, float]] = {}
    for key, value in (ranges or {}).items():
        if key not in known:
            raise ValueError(f"randomization: {key!r} is not a drawn field; drawn: {sorted(known)}")
        try:
            lo, hi = (float(x) for x in value)
        except (TypeError, ValueError):
            raise ValueError(f"randomization[{key!r}] must be (low, high), got {value!r}") from None
        if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
            raise ValueError(f"randomization[{key!r}] must be finite with low <= high, got {value!r}")
        if key in LOG_UNIFORM and lo <= 0.0:
            raise ValueError(f"randomization[{key!r}] is drawn log-uniformly and needs low > 0, got {value!r}")
        out[key] = (lo, hi)
    return out


def check_mixture(mixture: Any) -> tuple[tuple[float, dict[str, tuple[float, float]]], ...]:
    """A mixture of draws checked: ``[{"weight": w, "randomization": ranges}, ...]``.

    Each episode takes one component, with probability its weight over the weights' sum, and
    draws with that component's ranges (:func:`check_ranges`) in place of the others'. Returns
    ((probability, ranges), ...); an empty tuple for None.

    Raises:
        ValueError: not a non-empty list of such dicts, an unknown key, a weight that is not a
            finite number > 0, or a range :func:`check_ranges` refuses (named with its component).
    """
    if mixture is None:
        return ()
    if isinstance(mixture, dict) or not isinstance(mixture, (list, tuple)) or not mixture:
        raise ValueError(f"randomization_mix must be a non-empty list of {{weight, randomization}}, got {mixture!r}")
    weights: list[float] = []
    parts: list[dict[str, tuple[float, float]]] = []
    for i, part in enumerate(mixture):
        if not isinstance(part, dict) or not set(part) <= {"weight", "randomization"} or "weight" not in part:
            raise ValueError(f"randomization_mix[{i}] must be {{weight, randomization}}, got {part!r}")
        raw = part["weight"]
        if isinstance(raw, bool) or not isinstance(raw, (int, float)):
            raise ValueError(f"randomization_mix[{i}].weight must be a number > 0, got {raw!r}")
        weight = float(raw)
        if not (math.isfinite(weight) and weight > 0.0):
            raise ValueError(f"randomization_mix[{i}].weight must be a finite number > 0, got {raw!r}")
        ranges = part.get("randomization", {})
        if not isinstance(ranges, dict):
            raise ValueError(
                f"randomization_mix[{i}].randomization must be a mapping field -> (low, high), got {ranges!r}"
            )
        try:
            parts.append(check_ranges(ranges))
        except ValueError as err:
            raise ValueError(f"randomization_mix[{i}]: {err}") from None
        weights.append(weight)
    total = math.fsum(w / len(weights) for w in weights)  # a mean: no overflow for finite weights
    return tuple((w / len(weights) / total, ranges) for w, ranges in zip(weights, parts, strict=True))


def pick_component(
    mixture: tuple[tuple[float, dict[str, tuple[float, float]]], ...], rng: np.random.Generator
) -> dict[str, tuple[float, float]]:
    """The ranges of one component of a checked mixture (:func:`check_mixture`), drawn from ``rng``.

    One uniform draw, compared with the cumulative probabilities; {} for an empty mixture (no draw).
    """
    if not mixture:
        return {}
    u = float(rng.uniform(0.0, 1.0))
    cumulative = 0.0
    for probability, ranges in mixture:
        cumulative += probability
        if u < cumulative:
            return ranges
    return mixture[-1][1]  # u within the last bits of 1


def draw_config(
    name: str,
    rng: np.random.Generator,
    *,
    randomize: bool = True,
    ranges: dict[str, tuple[float, float]] | None = None,
    **overrides: Any,
) -> ExperimentConfig:
    """The configuration of one episode of experiment ``name``.

    Its randomised fields drawn from ``rng`` (when ``randomize``; ``ranges`` replaces the (low, high) of any field, see
    :func:`check_ranges`), then ``overrides`` applied (they win).
    """
    draws: dict[str, Any] = {}
    if randomize:
        fields = drawn_fields(name)  # a new dict: the ranges of this experiment's fields replace its own
        fields.update((k, v) for k, v in (ranges or {}).items() if k in fields)
        for key, (lo, hi) in fields.items():
            if key == "deadtime":
                steps = rng.integers(round(lo / DEADTIME_STEP), round(hi / DEADTIME_STEP) + 1)
                draws[key] = float(steps) * DEADTIME_STEP
            elif key in LOG_UNIFORM:
                draws[key] = float(math.exp(rng.uniform(math.log(lo), math.log(hi))))
            else:
                draws[key] = float(rng.uniform(lo, hi))
    return experiment_config(name, **{**draws, **overrides})


def _min_jerk(s: np.ndarray | float) -> np.ndarray | float:
    """Minimum-jerk profile 10 s^3 - 15 s^4 + 6 s^5 on s in [0, 1] (clipped)."""
    s = np.clip(s, 0.0, 1.0)
    return s**3 * (10.0 - 15.0 * s + 6.0 * s * s)


def rotate_z(p: np.ndarray, angles) -> np.ndarray:
    """Point p (m, (3,)) turned about the base z axis by each of ``angles`` (rad); (n, 3).

    Scalar math per angle, as the hand's path has always been computed (numpy's vectorised
    cos/sin may differ in the last bit, and contact amplifies such differences).
    """
    out = np.empty((len(angles), 3))
    for i, angle in enumerate(angles):
        c, s = math.cos(angle), math.sin(angle)
        out[i] = (c * p[0] - s * p[1], s * p[0] + c * p[1], p[2])
    return out


@functools.lru_cache(maxsize=16)
def _one_phase(name: str, ticks: int) -> np.ndarray:
    """``ticks`` labels ``name`` (object array; copy it before writing)."""
    return np.full(ticks, name, dtype=object)


class Task:
    """What an experiment asks, tick by tick (T = ``dt`` s).

    One subclass per task, as in dm_control's suite (:data:`TASKS`; :func:`make_task` picks the class of ``cfg.name``).

    A task owns its phases, its desired position p_d, its world events (the hand's stiffness and
    target), the hand's path, the world set up before tick 0, and how a run's ticks get their
    phase labels. The :class:`~jerkadm_env.tasks.experiment.Experiment` joins it to the plant and
    the loop.

    Attributes:
        ticks: episode length in control ticks (derived once from the duration).
        phase_names: the phase label of every tick that does not depend on
            the robot (the pole's approach/contact comes from the contact itself).
        events: sorted ticks before which the world changes (see :meth:`apply_event`).
    """

    #: The experiment's name (``ExperimentConfig.name``).
    name: ClassVar[str]
    #: The MuJoCo scene it runs in (``URPlant(scene)``).
    scene: ClassVar[str]
    #: Whether the hand spring acts (the trace then records its force).
    has_hand: ClassVar[bool]
    #: Whether the task is about keeping contact (its evaluation counts the bounces).
    contact_task: ClassVar[bool] = False
    #: The one phase label of a task without scripted phases.
    phase: ClassVar[str] = ""

    def __init__(self, cfg: ExperimentConfig, dt: float) -> None:
        if cfg.name != self.name:
            raise ValueError(f"{type(self).__name__} runs {self.name!r}, got a config of {cfg.name!r}")
        self.cfg, self.dt = cfg, float(dt)
        self.ticks = int(round(cfg.duration / self.dt))
        self.joints = tuple(cfg.joints)
        self.phase_names, self.events = self._phases()
        self._origin = np.zeros(3)
        self._pd_all: np.ndarray | None = None

    def _phases(self) -> tuple[np.ndarray, tuple[int, ...]]:
        """The phase labels and the event ticks: one phase throughout, one event at tick 0."""
        return _one_phase(self.phase, self.ticks).copy(), (0,)

    def pd(self, k0: int, n: int) -> np.ndarray:
        """Desired positions of the controlled joints for ticks k0..k0+n-1, rad, (n, n_c).

        For ticks inside the episode, rows of the episode's p_d (computed on first use; do not write them).
        """
        if k0 >= 0 and k0 + n <= self.ticks:
            if self._pd_all is None:
                self._pd_all = np.ascontiguousarray(self._pd_rows(0, self.ticks))
            return self._pd_all[k0 : k0 + n]
        return self._pd_rows(k0, n)

    def _pd_rows(self, k0: int, n: int) -> np.ndarray:
        """:meth:`pd`, computed (elementwise: each row as for any other k0): hold the start pose."""
        q0 = np.asarray(self.cfg.q0, dtype=float)[list(self.joints)]
        return np.broadcast_to(q0, (n, len(self.joints)))

    def pd_at(self, k: int) -> np.ndarray:
        """p_d at tick k, rad, (n_c,)."""
        return self.pd(k, 1)[0]

    def prepare_world(self, plant, q0: np.ndarray) -> None:
        """Set up the world before tick 0, the robot about to be put at ``q0`` (rad)."""

    def apply_event(self, k: int, plant) -> None:
        """Change the world before tick k, through named plant methods."""

    def hand_targets(self, k0: int, n: int) -> np.ndarray:
        """Hand positions (m, world) for ticks k0..k0+n-1, (n, 3); (0, 3) where the hand stays put.

        A segment never crosses an event.
        """
        return np.zeros((0, 3))

    def moves_hand(self, k0: int) -> bool:
        """Whether the hand moves in a segment that starts at tick ``k0`` (:meth:`hand_targets` has rows)."""
        return False

    def label_run(self, phase: np.ndarray, contact: np.ndarray, done: int) -> None:
        """Write the phase labels (``phase``) of ticks 0..done-1 that depend on the run.

        They depend on ``contact`` of each tick; the scripted ones are already there.
        """


class HandGuideTask(Task):
    """Exp I (Sec. 4.3, Fig. 8): the hand pushes joint 0, grasps, holds and lets go."""

    name, scene, has_hand = "exp1", "hand", True

    def _phases(self) -> tuple[np.ndarray, tuple[int, ...]]:
        cfg = self.cfg
        t = np.arange(self.ticks) * self.dt
        names = np.select([t < cfg.t_push, t < cfg.t_grasp, t < cfg.t_release], ["rest", "A", "B"], "release").astype(
            object
        )
        changes = [0] + (np.flatnonzero(names[1:] != names[:-1]) + 1).tolist()
        return names, tuple(changes)

    def apply_event(self, k: int, plant) -> None:
        """Set the hand for the phase that starts at tick k.

        "rest": no force, the target at the ee; "A": the hand arrives at the ee (the start of its
        path) and pushes through a relaxed spring (``push_stiffness`` N/m, ``push_damping`` N s/m);
        "B": it grips the ee where it is with the stiffer spring (``grasp_stiffness`` N/m,
        ``grasp_damping`` N s/m), pre-stretched so that its force stays continuous; "release": it
        lets go (zero force).
        """
        cfg, phase = self.cfg, self.phase_names[k]
        if phase == "rest":
            plant.set_hand_stiffness(0.0, 0.0)
            plant.set_hand_target(plant.ee_position())
        elif phase == "A":  # the hand arrives at the ee
            self._origin = plant.ee_position()
            plant.set_hand_stiffness(cfg.push_stiffness, cfg.push_damping)
        elif phase == "B":
            # The hand grips the ee where it is and keeps pushing as hard as
            # it did: the stiffer spring is pre-stretched so that the force
            # stays continuous.
            plant.set_hand_target(plant.ee_position() + plant.hand_force() / cfg.grasp_stiffness)
            plant.set_hand_stiffness(cfg.grasp_stiffness, cfg.grasp_damping)
        else:
            plant.set_hand_stiffness(0.0, 0.0)

    def moves_hand(self, k0: int) -> bool:
        """True in Period A, where the hand pushes."""
        return bool(self.phase_names[k0] == "A")

    def hand_targets(self, k0: int, n: int) -> np.ndarray:
        """Hand positions (m, world) for ticks k0..k0+n-1, (n, 3); (0, 3) outside Period A.

        In Period A the hand turns ``push_angle`` rad about the base z axis from where it met the
        ee, along a minimum-jerk profile of ``push_time`` s from ``t_push`` (s); otherwise it stays put.
        """
        cfg = self.cfg
        if n and self.moves_hand(k0):
            t = np.arange(k0, k0 + n) * self.dt
            return rotate_z(
                self._origin, [cfg.push_angle * float(_min_jerk((tk - cfg.t_push) / cfg.push_time)) for tk in t]
            )
        return np.zeros((0, 3))


class PoleContactTask(Task):
    """Exp II (Sec. 4.4, Fig. 9): p_d ramps joint 0 slowly into a stiff aluminium pole."""

    name, scene, has_hand, contact_task, phase = "exp2", "pole", False, True, "approach"

    def _pd_rows(self, k0: int, n: int) -> np.ndarray:
        cfg, k = self.cfg, np.arange(k0, k0 + n)
        pd = cfg.pd0 + cfg.pd_rate * np.maximum(k * self.dt - cfg.ramp_start, 0.0)
        return pd[:, None]

    def prepare_world(self, plant, q0: np.ndarray) -> None:
        """Set the pole's stiffness and place the pole for the first contact.

        The pole is placed where the tool touches it at joint 0 = pd0 - ``contact_offset`` (rad).
        """
        cfg = self.cfg
        plant.set_pole_stiffness_scale(cfg.pole_stiffness_scale)
        q_contact = np.array(q0, dtype=float)
        q_contact[0] = cfg.pd0 + math.copysign(cfg.contact_offset, cfg.pd_rate)
        place_pole_for_contact(plant, q_contact)

    def label_run(self, phase: np.ndarray, contact: np.ndarray, done: int) -> None:
        """Label the ticks "approach" (the task's label) until the first contact, "contact" from it on."""
        if done and contact[:done].any():
            phase[int(np.argmax(contact[:done])) : done] = "contact"


class CircleTask(Task):
    """Exp III (Sec. 4.5, Fig. 10): the hand grasps the tool and moves it along a circle."""

    name, scene, has_hand, phase = "exp3", "hand", True, "circle"

    def apply_event(self, k: int, plant) -> None:
        """Grasp the tool (the task's one event, at tick 0).

        The hand's spring (``hand_stiffness`` N/m, ``hand_damping`` N s/m) takes hold at the ee's
        position, the circle's start, and the grip springs (``grip_stiffness`` N/m,
        ``grip_damping`` N s/m) hold the tool's orientation.
        """
        cfg = self.cfg
        self._origin = plant.ee_position()
        plant.set_hand_stiffness(cfg.hand_stiffness, cfg.hand_damping)
        plant.set_grip_stiffness(cfg.grip_stiffness, cfg.grip_damping)

    def moves_hand(self, k0: int) -> bool:
        """True: the hand moves along the circle throughout."""
        return True

    def hand_targets(self, k0: int, n: int) -> np.ndarray:
        """Hand positions (m, world) for ticks k0..k0+n-1 along the circle, (n, 3).

        A horizontal circle of ``circle_radius`` m through the start position (its centre
        ``circle_radius`` m from it along -x), one turn per ``circle_period`` s; the angular speed
        (rad/s) ramps up linearly over the first ``circle_ramp`` s.
        """
        cfg = self.cfg
        t = np.arange(k0, k0 + n) * self.dt
        omega = 2.0 * math.pi / cfg.circle_period
        center = self._origin - np.array([cfg.circle_radius, 0.0, 0.0])
        out = np.empty((n, 3))
        for i, tk in enumerate(t.tolist()):
            angle = (
                omega * tk * tk / (2.0 * cfg.circle_ramp)
                if tk < cfg.circle_ramp
                else omega * (tk - cfg.circle_ramp / 2.0)
            )
            out[i] = center + cfg.circle_radius * np.array([math.cos(angle), math.sin(angle), 0.0])
        return out


#: The tasks by experiment name (``ExperimentConfig.name``).
TASKS: dict[str, type[Task]] = {cls.name: cls for cls in (HandGuideTask, PoleContactTask, CircleTask)}


def make_task(cfg: ExperimentConfig, dt: float) -> Task:
    """The :class:`Task` of ``cfg`` (its class from :data:`TASKS`), T = ``dt`` s.

    Raises:
        ValueError: an experiment name without a task.
    """
    try:
        cls = TASKS[cfg.name]
    except KeyError:
        raise ValueError(f"no task for experiment {cfg.name!r}; the tasks are {sorted(TASKS)}") from None
    return cls(cfg, dt)


def _ee_at(plant, q: np.ndarray) -> np.ndarray:
    """The ee site's world position (m) at pose q (rad); leaves the plant reset at q."""
    plant.reset(np.asarray(q, dtype=float))
    return plant.ee_position()


def place_pole_for_contact(plant, q_contact: np.ndarray) -> np.ndarray:
    """Put the pole where the tool touches it when joint 0 reaches q_contact[0] (rad).

    Joint 0 moves in the negative direction. Returns the pole foot position (m).
    """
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
