"""The UR e-series velocity interface (speedJ) as a MuJoCo plant.

Emulates what Mae & Kikuuwe infer about the UR3e controller (Sec. 4.2,
Fig. 5): the velocity command ``v`` sent by ``speedJ(v, A*)`` every control
period T reaches the internal controller after a deadtime (6 ms on their
robot); there it becomes a "target velocity" ``v_r`` (``getTargetQd``) that
follows the delayed ``v`` with ``|dv_r/dt| <= A*``; a stiff joint servo then
drives the measured velocity ``v_s`` (``getActualQd``) to ``v_r`` through the
motor current ``c`` (``getActualCurrent``).

The servo, per joint (all gains are constructor arguments)::

    q_ref = integral of v_r                                  (rad)
    tau   = kv (v_r - v_s) + kp (q_ref - q) + ki integral(q_ref - q) + g(q)
    tau   clamped to +-torque limit;  c = tau / k_t          (Nm, A)

i.e. a PI velocity loop (kp is the integral action of the velocity loop, the
"PD on the integral of v_r") with an extra integral on the position error, as
a cascaded position-P / velocity-PI drive has, plus exact gravity feedforward
``g(q)``.  The kv and kp terms and the gravity feedforward run inside MuJoCo
at every physics substep (actuators ``servo_v_j*``, ``servo_p_j*`` whose
activation is q_ref, body ``gravcomp`` with joint ``actuatorgravcomp``, and the
joint ``actuatorfrcrange`` as the torque limit); the slow ki term is updated
once per control period (actuators ``servo_i_j*``).  Joint friction (Coulomb
``frictionloss`` and viscous ``damping``) and rotor inertia (``armature``) act
in the physics, so the current includes the torque spent on them.

Default gains place the three closed-loop poles of each joint at
``-SERVO_BANDWIDTH`` for the nominal joint inertia ``SERVO_NOMINAL_INERTIA``
(``J s^3 + kv s^2 + kp s + ki = (s + w)^3 J``): kv = 3 J w, kp = 3 J w^2,
ki = J w^3, with w = 2 pi 25 rad/s.  For joint 0 that is kv = 283 Nm s/rad,
kp = 4.4e4 Nm/rad, ki = 2.3e6 Nm/(rad s); a v_r ramp at 10 rad/s^2 is
followed with <= 0.05 rad/s error (~4 ms lag), and a 20 Nm torque step
deflects joint 0 by < 1 mrad, with zero static error.  At a 0.4 m lever the
servo alone is
~2.8e5 N/m stiff, well above the ~5e4 N/m pole contact, so the paper's
deadtime-driven contact vibration is not masked by a soft servo.

Safety (a protective stop, as a real UR does): a joint whose measured speed
exceeds its limit, or whose servo torque stays at the torque limit for
``torque_overload_time`` (default 10 ms), stops the robot: v_r brakes to zero
at ``stop_deceleration`` (no deadtime), the servo holds the position reached,
``isProtectiveStopped()`` is True, ``protective_stop_reason`` names the joint
and limit with numbers, and ``speedJ`` returns False.  Nothing raises;
``reset()`` clears it.

Timing: T = ``control_period``, dt = MuJoCo timestep, D = deadtime; T and D
must be integer multiples of dt (checked).  A command issued at time t (by
``speedJ`` between two ``advance()`` calls) takes effect at t + D, which may
fall inside a later control period (the physics is then split there).  The
internal controller keeps running every T: when no speedJ arrives in a period,
the last command is applied again (like a real UR between RTDE packets).
``getTargetQd()`` at time t returns the v_r in force from t on.  The limit
check runs once per period on MuJoCo sensors (joint velocity, joint actuator
torque) of the period's last substep.

Everything is deterministic.
"""

from __future__ import annotations

import copy
import functools
import math
import os

import mujoco
import numpy as np

from ...control.status import Status
from ..ur3e import (  # noqa: F401  (re-exported: the plant's public constants)
    CONTROL_PERIOD,
    DEFAULT_DEADTIME,
    JOINT_NAMES,
    N_JOINTS,
    SPEEDSTOP_DECELERATION,
    UR3E_ARMATURE,
    UR3E_COULOMB_FRICTION,
    UR3E_MAX_SPEEDS,
    UR3E_TORQUE_CONSTANTS,
    UR3E_TORQUE_LIMITS,
    UR3E_VISCOUS_FRICTION,
)
from . import kernels

# --- rates -----------------------------------------------------------------
#: Largest MuJoCo timestep accepted (s): stiff contact needs <= 0.5 ms.
MAX_TIMESTEP = 0.0005
#: Relative tolerance when checking that T and D are integer multiples of dt.
RATIO_TOLERANCE = 1e-9

# --- UR3e data: jerkadm_env.robots.ur3e -------------------------------------

# --- servo -------------------------------------------------------------------
#: Nominal joint inertias used to size the default gains (kg m^2): diagonal of
#: the model's joint-space inertia (armature included) at typical poses.
SERVO_NOMINAL_INERTIA = np.array([0.6, 0.7, 0.23, 0.035, 0.027, 0.025])
#: Closed-loop pole (triple) of the default servo design, Hz and rad/s.
SERVO_BANDWIDTH_HZ = 25.0
SERVO_BANDWIDTH = 2.0 * math.pi * SERVO_BANDWIDTH_HZ


def servo_gains(bandwidth_hz: float, inertia=SERVO_NOMINAL_INERTIA) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Servo gains (kp Nm/rad, kv Nm s/rad, ki Nm/(rad s)), each (6,), for a given bandwidth (Hz).

    The gains put the three closed-loop poles of each joint at -2 pi ``bandwidth_hz`` rad/s for the
    joint inertia ``inertia`` (kg m^2): J s^3 + kv s^2 + kp s + ki = J (s + w)^3.

    Raises:
        ValueError: a bandwidth that is not finite and > 0 Hz.
    """
    if not (math.isfinite(bandwidth_hz) and bandwidth_hz > 0.0):
        raise ValueError(f"servo bandwidth must be finite and > 0 Hz, got {bandwidth_hz!r}")
    w = 2.0 * math.pi * float(bandwidth_hz)
    J = np.asarray(inertia, dtype=float)
    return 3.0 * J * w**2, 3.0 * J * w, J * w**3


#: Default gains of the servo design: position-error kp (Nm/rad) (= integral gain of the velocity
#: loop), velocity-error kv (Nm s/rad), and on the integral of the position error ki (Nm/(rad s)).
DEFAULT_SERVO_KP, DEFAULT_SERVO_KV, DEFAULT_SERVO_KI = servo_gains(SERVO_BANDWIDTH_HZ)

#: Time the servo torque may sit at the torque limit before a protective stop (s).
DEFAULT_TORQUE_OVERLOAD_TIME = 0.010
#: Deceleration of v_r to rest after a protective stop (rad/s^2).
DEFAULT_STOP_DECELERATION = 10.0
#: Torque within this of the limit counts as saturated (Nm).
SATURATION_MARGIN = 1e-6
#: Default speedJ acceleration A* (rad/s^2), as in ur_rtde.
DEFAULT_SPEEDJ_ACCELERATION = 0.5
#: Default speedStop deceleration (rad/s^2), as in ur_rtde.
DEFAULT_SPEEDSTOP_DECELERATION = SPEEDSTOP_DECELERATION

# --- scenes --------------------------------------------------------------------
ASSET_DIR = os.path.join(os.path.dirname(__file__), "assets")
SCENES = {
    "robot": os.path.join(ASSET_DIR, "ur3e.xml"),
    "hand": os.path.join(ASSET_DIR, "scene_hand.xml"),
    "pole": os.path.join(ASSET_DIR, "scene_pole.xml"),
}
EE_SITE = "ee"
FLANGE_SITE = "flange"
EE_GEOM = "ee_geom"
POLE_BODY = "pole"
POLE_GEOM = "pole_geom"
HAND_BODY = "hand"
HAND_TENDON = "hand_spring"
HAND_GRIP_TENDONS = ("hand_grip_x", "hand_grip_y")
PAYLOAD_BODY = "payload"
POLE_PAIR = "tool_pole"
#: Model fields the world (hand, pole, contact) changes during an episode; restore_world resets them.
WORLD_MODEL_FIELDS = ("tendon_stiffness", "tendon_damping", "body_pos", "pair_solref")
CONTACT_SENSOR = "tool_pole_contact"

#: Pose used by :func:`measure_pole_stiffness` (rad): an Experiment II-like
#: posture with the tool pointing down, next to a vertical pole.
POLE_TEST_POSE = np.array([-2.67, -1.2, 1.2, -1.5708, -1.5708, 0.0])


@functools.cache
def _compiled_scene(path: str) -> mujoco.MjModel:
    """The scene's model as compiled from its MJCF, once per process.

    Plants take copies (they edit gains, friction and contact parameters in their own).
    """
    return mujoco.MjModel.from_xml_path(path)


def _integer_ratio(numerator: float, denominator: float, what: str) -> int:
    """``numerator / denominator`` as an int, or ValueError if it is not one."""
    ratio = numerator / denominator
    n = int(round(ratio))
    if n < 0 or abs(ratio - n) > RATIO_TOLERANCE * max(1.0, ratio):
        raise ValueError(f"{what}: {numerator!r} s is not an integer multiple of the timestep {denominator!r} s")
    return n


def _per_joint(value, name: str) -> np.ndarray:
    """Broadcast a scalar or (6,) value to a finite float array of shape (6,)."""
    if type(value) is np.ndarray and value.shape == (N_JOINTS,) and value.dtype == np.float64:
        arr = value.copy()  # the common case (servo_gains' arrays), without numpy's broadcast
    else:
        arr = np.broadcast_to(np.asarray(value, dtype=float), (N_JOINTS,)).copy()
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} must be finite, got {value!r}")
    return arr


class URPlant:
    """A UR3e behind the ur_rtde speedJ protocol, simulated in MuJoCo.

    Parameters
    ----------
    scene : "hand", "pole", "robot" or a path to an MJCF file that includes
        ``ur3e.xml``.
    control_period : T (s), the RTDE cycle; one :meth:`advance` = T.
    timestep : MuJoCo timestep dt (s); None keeps the model's (0.5 ms).  Must
        be <= 0.5 ms and divide T exactly, else ValueError.
    deadtime : D (s) from speedJ to the internal controller; an integer
        multiple of dt (>= 0), else ValueError.
    servo_kp : position-error gains (Nm/rad), scalar or (6,).
        Default ``DEFAULT_SERVO_KP`` = [44413, 51815, 17025, 2591, 1999, 1851].
    servo_kv : velocity-error gains (Nm s/rad).
        Default ``DEFAULT_SERVO_KV`` = [283, 330, 108, 16.5, 12.7, 11.8].
    servo_ki : gains on the position-error integral (Nm/(rad s)).
        Default ``DEFAULT_SERVO_KI`` = [2.33e6, 2.71e6, 8.91e5, 1.36e5, 1.05e5, 9.7e4].
    joint_frictionloss : Coulomb friction (Nm); None keeps the model's
        (2.0, 2.0, 1.0, 0.3, 0.2, 0.15).
    joint_damping : viscous friction (Nm s/rad); None keeps the model's
        (2.0, 2.0, 1.0, 0.3, 0.2, 0.15).
    armature : reflected rotor inertia (kg m^2); None keeps the model's
        (0.12, 0.12, 0.06, 0.025, 0.025, 0.025).
    torque_limits : (Nm), default ``UR3E_TORQUE_LIMITS``.
    max_speeds : (rad/s), default ``UR3E_MAX_SPEEDS``.
    torque_constants : k_t (Nm/A) for getActualCurrent, default
        ``UR3E_TORQUE_CONSTANTS``.
    torque_overload_time : (s) the servo may sit at a torque limit this long
        before a protective stop.
    stop_deceleration : (rad/s^2) braking of v_r after a protective stop.
    q0 : initial joint angles (rad); default all zero.
    """

    n_joints = N_JOINTS

    def __init__(
        self,
        scene: str = "hand",
        *,
        control_period: float = CONTROL_PERIOD,
        timestep: float | None = None,
        deadtime: float = DEFAULT_DEADTIME,
        servo_kp=None,
        servo_kv=None,
        servo_ki=None,
        joint_frictionloss=None,
        joint_damping=None,
        armature=None,
        torque_limits=UR3E_TORQUE_LIMITS,
        max_speeds=UR3E_MAX_SPEEDS,
        torque_constants=UR3E_TORQUE_CONSTANTS,
        torque_overload_time: float = DEFAULT_TORQUE_OVERLOAD_TIME,
        stop_deceleration: float = DEFAULT_STOP_DECELERATION,
        q0=None,
    ):
        path = SCENES.get(scene, scene)
        if not os.path.isfile(path):
            raise ValueError(f"unknown scene {scene!r}: not one of {sorted(SCENES)} nor an MJCF file")
        self.scene = scene
        self.model = copy.deepcopy(_compiled_scene(os.path.abspath(path)))  # parsed once per process
        self.data = mujoco.MjData(self.model)
        self._scratch: mujoco.MjData | None = None  # for gravity_torque, made on first use
        m = self.model

        # --- rates (derived once) ---
        if timestep is not None:
            m.opt.timestep = float(timestep)
        dt = float(m.opt.timestep)
        if not (0.0 < dt <= MAX_TIMESTEP * (1.0 + RATIO_TOLERANCE)):
            raise ValueError(f"timestep {dt!r} s must be in (0, {MAX_TIMESTEP}] s")
        if not control_period > 0.0:
            raise ValueError(f"control_period must be > 0 s, got {control_period!r}")
        if not (deadtime >= 0.0 and math.isfinite(deadtime)):
            raise ValueError(f"deadtime must be finite and >= 0 s, got {deadtime!r}")
        self.timestep = dt
        self.control_period = float(control_period)
        self.deadtime = float(deadtime)
        self.n_substeps = _integer_ratio(self.control_period, dt, "control_period")
        if self.n_substeps < 1:
            raise ValueError("control_period must be at least one timestep")
        self._deadtime_steps = _integer_ratio(self.deadtime, dt, "deadtime")

        # --- indices ---
        self._jnt = np.array([m.joint(n).id for n in JOINT_NAMES])
        self._dof = m.jnt_dofadr[self._jnt]
        self._qadr = m.jnt_qposadr[self._jnt]
        if not (np.array_equal(self._dof, np.arange(N_JOINTS)) and np.array_equal(self._qadr, np.arange(N_JOINTS))):
            raise ValueError("the robot joints must be the first six dofs of the scene")
        self._act_p = np.array([m.actuator(f"servo_p_j{i}").id for i in range(N_JOINTS)])
        self._act_v = np.array([m.actuator(f"servo_v_j{i}").id for i in range(N_JOINTS)])
        self._act_i = np.array([m.actuator(f"servo_i_j{i}").id for i in range(N_JOINTS)])
        expected = np.arange(3 * N_JOINTS).reshape(3, N_JOINTS)
        if not (
            np.array_equal(self._act_p, expected[0])
            and np.array_equal(self._act_v, expected[1])
            and np.array_equal(self._act_i, expected[2])
        ):
            raise ValueError("servo actuators must be ordered servo_p_j0..5, servo_v_j0..5, servo_i_j0..5")
        self._ee_site = m.site(EE_SITE).id
        self._flange_site = m.site(FLANGE_SITE).id
        self.ee_geom = m.geom(EE_GEOM).id
        self._pole_body = self._find(mujoco.mjtObj.mjOBJ_BODY, POLE_BODY)
        self.pole_geom = self._find(mujoco.mjtObj.mjOBJ_GEOM, POLE_GEOM)
        hand_body = self._find(mujoco.mjtObj.mjOBJ_BODY, HAND_BODY)
        self._hand_mocap = int(m.body_mocapid[hand_body]) if hand_body >= 0 else -1
        self._hand_tendon = self._find(mujoco.mjtObj.mjOBJ_TENDON, HAND_TENDON)
        sensor = self._find(mujoco.mjtObj.mjOBJ_SENSOR, CONTACT_SENSOR)
        self._contact_sensor = int(m.sensor_adr[sensor]) if sensor >= 0 else -1
        grips = [self._find(mujoco.mjtObj.mjOBJ_TENDON, name) for name in HAND_GRIP_TENDONS]
        self._grip_tendons = np.array([g for g in grips if g >= 0], dtype=int)

        # --- parameters into the model ---
        self.servo_kp = _per_joint(DEFAULT_SERVO_KP if servo_kp is None else servo_kp, "servo_kp")
        self.servo_kv = _per_joint(DEFAULT_SERVO_KV if servo_kv is None else servo_kv, "servo_kv")
        self.servo_ki = _per_joint(DEFAULT_SERVO_KI if servo_ki is None else servo_ki, "servo_ki")
        m.actuator_gainprm[self._act_i, 0] = 1.0
        if joint_frictionloss is not None:
            m.dof_frictionloss[self._dof] = _per_joint(joint_frictionloss, "joint_frictionloss")
        if joint_damping is not None:
            m.dof_damping[self._dof] = _per_joint(joint_damping, "joint_damping")
        if armature is not None:
            m.dof_armature[self._dof] = _per_joint(armature, "armature")
        # the drive train as constructed: set_friction and set_armature_scale scale these
        self._base_frictionloss = m.dof_frictionloss[self._dof].copy()
        self._base_damping = m.dof_damping[self._dof].copy()
        self._base_armature = m.dof_armature[self._dof].copy()
        self._payload = self._find(mujoco.mjtObj.mjOBJ_BODY, PAYLOAD_BODY)
        self._payload_chain = self._ancestors(self._payload) if self._payload >= 0 else []
        # the subtree masses without the payload (a new payload is added to these, never accumulated)
        self._base_subtreemass = m.body_subtreemass[self._payload_chain].copy()
        if self._payload >= 0:
            self._base_subtreemass -= m.body_mass[self._payload]
            self._payload_sameframe = int(m.body_sameframe[self._payload])
        self.torque_limits = _per_joint(torque_limits, "torque_limits")
        self.max_speeds = _per_joint(max_speeds, "max_speeds")
        self.torque_constants = _per_joint(torque_constants, "torque_constants")
        if np.any(self.torque_limits <= 0) or np.any(self.max_speeds <= 0) or np.any(self.torque_constants <= 0):
            raise ValueError("torque_limits, max_speeds and torque_constants must be > 0")
        m.jnt_actfrclimited[self._jnt] = 1
        m.jnt_actfrcrange[self._jnt] = np.stack([-self.torque_limits, self.torque_limits], 1)
        self.torque_overload_time = float(torque_overload_time)
        self.stop_deceleration = float(stop_deceleration)
        if not self.stop_deceleration > 0:
            raise ValueError("stop_deceleration must be > 0 rad/s^2")

        # --- persistent views of MjData and the bookkeeping arrays the kernels share ---
        d = self.data
        self._qpos = d.qpos[:N_JOINTS]
        self._qvel = d.qvel[:N_JOINTS]
        self._qref = d.act[:N_JOINTS]  # activations of servo_p_j*: q_ref (rad)
        self._ctrl = d.ctrl[: 3 * N_JOINTS]  # v_r (servo_p, servo_v), integral torque (Nm)
        self._ctrl_i = d.ctrl[2 * N_JOINTS : 3 * N_JOINTS]
        self._tau = d.qfrc_actuator[:N_JOINTS]
        self._limits = np.concatenate([self.max_speeds, self.torque_limits - SATURATION_MARGIN])
        self._ki_T = np.empty(N_JOINTS)
        self.set_servo(self.servo_kp, self.servo_kv, self.servo_ki)
        self._icfg = np.array([self.n_substeps, self._deadtime_steps], dtype=np.int64)
        # what the world may change in the model, as compiled (see restore_world)
        self._world_defaults = {name: getattr(m, name).copy() for name in WORLD_MODEL_FIELDS}
        self._pcfg = np.array(
            [
                self.control_period,
                self.torque_overload_time,
                self.stop_deceleration * self.control_period,
                RATIO_TOLERANCE,
                dt,
            ]
        )
        self._make_line()
        self._istate = np.zeros(kernels.N_ISTATE, dtype=np.int64)
        self._fstate = np.zeros((kernels.N_FSTATE, N_JOINTS))
        self._warnings = d.warning.number  # MuJoCo's warning counters (a view)
        self._step_buf = np.empty(N_JOINTS)
        self.reset(np.zeros(N_JOINTS) if q0 is None else q0)

    def _make_line(self) -> None:
        """The deadtime ring buffer, sized for the commands in flight at most, plus room."""
        capacity = self._deadtime_steps // self.n_substeps + 4
        self._line_due = np.zeros(capacity, dtype=np.int64)  # due substep of each pending v_r
        self._line_vr = np.zeros((capacity, N_JOINTS))  # the pending v_r (rad/s)

    def set_deadtime(self, deadtime: float) -> None:
        """A new deadtime D (s, an integer multiple of the timestep); takes effect at the next :meth:`reset`."""
        if not (deadtime >= 0.0 and math.isfinite(deadtime)):
            raise ValueError(f"deadtime must be finite and >= 0 s, got {deadtime!r}")
        self._deadtime_steps = _integer_ratio(float(deadtime), self.timestep, "deadtime")
        self.deadtime = float(deadtime)
        self._icfg[kernels.IC_DEADTIME] = self._deadtime_steps
        self._make_line()

    # ------------------------------------------------------------ the drive train
    def set_servo(self, kp, kv, ki) -> None:
        """Set the servo's gains: kp (Nm/rad), kv (Nm s/rad), ki (Nm/(rad s)).

        Each a scalar or (6,), finite and >= 0. Takes effect at once (the integrators keep their state).
        """
        kp, kv, ki = (_per_joint(g, name) for g, name in ((kp, "servo_kp"), (kv, "servo_kv"), (ki, "servo_ki")))
        if min(kp.min(), kv.min(), ki.min()) < 0:
            raise ValueError("servo gains must be >= 0")
        m = self.model
        self.servo_kp, self.servo_kv, self.servo_ki = kp, kv, ki
        gain, bias = m.actuator_gainprm, m.actuator_biasprm
        gain[self._act_p, 0] = kp
        bias[self._act_p, :3] = 0.0
        bias[self._act_p, 1] = -kp  # the position servo's bias: -kp q
        gain[self._act_v, 0] = kv
        bias[self._act_v, :3] = 0.0
        bias[self._act_v, 2] = -kv  # the velocity servo's bias: -kv q'
        self._ki_T[:] = ki * self.control_period  # in place: the kernels hold this array

    def set_servo_bandwidth(self, bandwidth_hz: float) -> None:
        """Set the servo's gains from a closed-loop bandwidth ``bandwidth_hz`` (Hz).

        Gains that put each joint's three closed-loop poles at -2 pi ``bandwidth_hz`` rad/s for
        the nominal inertia (:func:`servo_gains`); 25 Hz (``SERVO_BANDWIDTH_HZ``) is the default design.
        """
        self.set_servo(*servo_gains(bandwidth_hz))

    def set_friction(self, coulomb_scale: float = 1.0, viscous_scale: float = 1.0) -> None:
        """Joint friction as the constructed plant's times these factors (>= 0).

        Coulomb (``frictionloss``, Nm; the model's ``UR3E_COULOMB_FRICTION``) and viscous (``damping``, Nm s/rad).
        """
        for name, scale in (("coulomb_scale", coulomb_scale), ("viscous_scale", viscous_scale)):
            if not (math.isfinite(scale) and scale >= 0.0):
                raise ValueError(f"{name} must be finite and >= 0, got {scale!r}")
        self.model.dof_frictionloss[self._dof] = self._base_frictionloss * float(coulomb_scale)
        self.model.dof_damping[self._dof] = self._base_damping * float(viscous_scale)

    def set_armature_scale(self, scale: float) -> None:
        """Reflected rotor inertia as the constructed plant's (kg m^2) times ``scale`` (> 0)."""
        if not (math.isfinite(scale) and scale > 0.0):
            raise ValueError(f"armature_scale must be finite and > 0, got {scale!r}")
        self.model.dof_armature[self._dof] = self._base_armature * float(scale)

    def set_payload(self, mass: float, com_z: float = 0.0) -> None:
        """A point mass ``mass`` (kg, >= 0) on the flange z axis, ``com_z`` (m) from the flange.

        It loads the joints in the physics, and the servo's gravity feedforward carries it
        (the robot knows its payload, as one set on the pendant). The subtree masses are kept
        consistent; MuJoCo's constraint weights (``*_invweight0``) keep their compiled values.
        """
        if not (math.isfinite(mass) and mass >= 0.0 and math.isfinite(com_z)):
            raise ValueError(f"payload mass must be finite and >= 0 kg and com_z finite (m), got {mass!r}, {com_z!r}")
        if self._payload < 0:
            if mass > 0.0:
                raise ValueError(f"scene {self.scene!r} has no {PAYLOAD_BODY!r} body for a payload")
            return
        m = self.model
        m.body_mass[self._payload] = float(mass)
        m.body_ipos[self._payload] = (0.0, 0.0, float(com_z))
        # MuJoCo skips the inertial frame of a body compiled with it on the body frame (sameframe 1)
        m.body_sameframe[self._payload] = self._payload_sameframe if com_z == 0.0 else 0
        m.body_subtreemass[self._payload_chain] = self._base_subtreemass + float(mass)

    def _ancestors(self, body: int) -> list[int]:
        """``body`` and every body above it, the world included."""
        chain = [body]
        while chain[-1] != 0:
            chain.append(int(self.model.body_parentid[chain[-1]]))
        return chain

    def restore_world(self) -> None:
        """Put the world (hand springs, pole position and contact) back as compiled.

        Then a plant can serve another episode as if it were new (after :meth:`reset`).
        """
        for name, value in self._world_defaults.items():
            getattr(self.model, name)[:] = value

    def _find(self, objtype, name: str) -> int:
        return mujoco.mj_name2id(self.model, objtype, name)

    # ------------------------------------------------------------------ reset
    def reset(self, q0) -> None:
        """Put the robot at rest at ``q0`` (rad, shape (6,)).

        Clears the deadtime line, the servo integrators and any protective
        stop; v_r = 0; time = 0.  In the hand scene the hand is put at the ee
        site, so the hand spring is relaxed whatever its stiffness.
        """
        q0 = np.asarray(q0, dtype=float)
        if q0.shape != (N_JOINTS,) or not np.all(np.isfinite(q0)):
            raise ValueError(f"q0 must be a finite array of shape ({N_JOINTS},), got {q0!r}")
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        self._qpos[:] = q0
        self._qref[:] = q0
        mujoco.mj_forward(m, d)
        if self._hand_mocap >= 0:
            d.mocap_pos[self._hand_mocap] = d.site_xpos[self._ee_site]
            # the hand's grip points start on the tool's (relaxed grip springs)
            mujoco.mju_mat2Quat(d.mocap_quat[self._hand_mocap], d.site_xmat[self._ee_site])
            mujoco.mj_forward(m, d)
        ist, fst = self._istate, self._fstate
        ist[:] = 0
        ist[kernels.I_SCHED_TICK] = -1
        ist[kernels.I_WARNINGS] = int(sum(self._warnings[w] for w in kernels.DIVERGENCE_WARNINGS))
        fst[:] = 0.0
        fst[kernels.F_LAST_STEP] = DEFAULT_SPEEDJ_ACCELERATION * self.control_period
        self.diverged = False

    # ------------------------------------------------------- ur_rtde protocol
    def speedJ(self, qd, acceleration: float = DEFAULT_SPEEDJ_ACCELERATION, time: float = 0.0) -> bool:
        """Command joint velocities, as ur_rtde ``RTDEControlInterface.speedJ``.

        qd: joint velocities v (rad/s), shape (6,).  acceleration: A* (rad/s^2),
        > 0, scalar or (6,): the bound on |dv_r/dt|.  time: accepted for
        protocol compatibility (s, >= 0) and not used (the command holds until
        the next one).  Returns False (and ignores the command) while
        protectively stopped.  Raises ValueError on NaN/inf or bad shapes,
        leaving the state untouched.
        """
        v = np.array(qd, dtype=float)  # a copy: the caller may reuse its buffer
        if v.shape != (N_JOINTS,) or not (math.isfinite(np.dot(v, v)) or np.isfinite(v).all()):
            raise ValueError(f"speedJ qd must be a finite array of shape ({N_JOINTS},), got {qd!r}")
        if isinstance(acceleration, (float, int)):
            if not (math.isfinite(acceleration) and acceleration > 0.0):
                raise ValueError(f"speedJ acceleration must be finite and > 0 rad/s^2, got {acceleration!r}")
            step = self._step_buf
            step[:] = float(acceleration) * self.control_period
        else:
            acc = np.asarray(acceleration, dtype=float)
            if acc.shape not in ((), (N_JOINTS,)) or not np.all(np.isfinite(acc)) or np.any(acc <= 0.0):
                raise ValueError(f"speedJ acceleration must be finite and > 0 rad/s^2, got {acceleration!r}")
            step = np.broadcast_to(acc * self.control_period, (N_JOINTS,)).copy()
        if not (math.isfinite(time) and time >= 0.0):
            raise ValueError(f"speedJ time must be finite and >= 0 s, got {time!r}")
        if self._istate[kernels.I_STOPPED]:
            return False
        kernels.plant_schedule(self._istate, self._fstate, self._icfg, self._line_due, self._line_vr, v, step)
        return True

    def speedStop(self, a: float = DEFAULT_SPEEDSTOP_DECELERATION) -> None:
        """Decelerate to rest at ``a`` (rad/s^2), as ur_rtde ``speedStop``.

        Through the same deadtime as speedJ.
        """
        self.speedJ(np.zeros(N_JOINTS), a)

    def getActualQ(self) -> np.ndarray:
        """Measured joint angles p_s (rad), shape (6,)."""
        return self._qpos.copy()

    def getActualQd(self) -> np.ndarray:
        """Measured joint velocities v_s (rad/s), shape (6,)."""
        return self._qvel.copy()

    def getActualCurrent(self) -> np.ndarray:
        """Motor currents c = tau_motor / k_t (A), shape (6,)."""
        return self._tau / self.torque_constants

    def getTargetQd(self) -> np.ndarray:
        """Target velocity v_r (rad/s) in force from the current time on, shape (6,)."""
        ist = self._istate
        head = ist[kernels.I_HEAD]
        if ist[kernels.I_COUNT] and self._line_due[head] <= ist[kernels.I_SUBSTEP]:
            return self._line_vr[head].copy()
        return self._fstate[kernels.F_VR].copy()

    def isProtectiveStopped(self) -> bool:
        """True after a protective stop, until :meth:`reset`."""
        return bool(self._istate[kernels.I_STOPPED])

    # ------------------------------------------------------------- simulation
    def advance(self) -> Status:
        """Advance the physics by exactly one control period T (s).

        Returns the period's :class:`~jerkadm_env.control.status.Status`: OK,
        PROTECTIVE_STOP (its limit check stopped the robot) or DIVERGED (MuJoCo
        found a bad state: the simulation blew up). Never raises.
        """
        code = kernels.plant_advance(*self.kernel_arrays())
        if code == kernels.ST_DIVERGED:
            self.diverged = True
        return Status(code)

    def kernel_arrays(self) -> tuple:
        """The arguments of :func:`jerkadm_env.robots.sim.kernels.plant_advance`, in order.

        Model and data addresses, the bookkeeping arrays and views of MjData.
        """
        d = self.data
        return (
            self.model._address,
            d._address,
            self._istate,
            self._fstate,
            self._icfg,
            self._pcfg,
            self._line_due,
            self._line_vr,
            self._qpos,
            self._qvel,
            self._qref,
            self._ctrl,
            d.sensordata,
            self._limits,
            self._ki_T,
            d.actuator_force,
            d.qfrc_gravcomp,
            self._warnings,
        )

    @property
    def status(self) -> Status:
        """OK, PROTECTIVE_STOP (until :meth:`reset`) or DIVERGED."""
        if self.diverged:
            return Status.DIVERGED
        return Status.PROTECTIVE_STOP if self._istate[kernels.I_STOPPED] else Status.OK

    @property
    def protective_stop_reason(self) -> str | None:
        """What stopped the robot, with numbers (None while not stopped)."""
        ist, info = self._istate, self._fstate[kernels.F_STOP]
        if not ist[kernels.I_STOPPED]:
            return None
        j = int(ist[kernels.I_STOP_JOINT])
        if ist[kernels.I_STOP_KIND] == kernels.STOP_SPEED:
            return (
                f"joint {j} ({JOINT_NAMES[j]}) speed limit: |qd| = {info[0]:.3f} rad/s"
                f" > {self.max_speeds[j]:.3f} rad/s at t = {info[3]:.4f} s"
            )
        return (
            f"joint {j} ({JOINT_NAMES[j]}) torque limit: servo demand {info[0]:.2f} Nm beyond"
            f" +-{self.torque_limits[j]:.1f} Nm for {info[2] * 1e3:.1f} ms at t = {info[3]:.4f} s"
        )

    # --------------------------------------------------------- named readings
    @property
    def time(self) -> float:
        """Simulation time (s)."""
        return self.data.time

    def joint_positions(self) -> np.ndarray:
        """Joint angles (rad), shape (6,)."""
        return self._qpos.copy()

    def joint_velocities(self) -> np.ndarray:
        """Joint velocities (rad/s), shape (6,)."""
        return self._qvel.copy()

    def motor_torques(self) -> np.ndarray:
        """Motor torques tau_motor (Nm), shape (6,).

        After the torque-limit clamp, gravity feedforward included.
        """
        return self._tau.copy()

    def servo_demand(self) -> np.ndarray:
        """Torque the servo asks for before the torque-limit clamp (Nm), shape (6,)."""
        d = self.data
        return d.actuator_force.reshape(3, N_JOINTS).sum(axis=0) + d.qfrc_gravcomp[:N_JOINTS]

    def position_reference(self) -> np.ndarray:
        """Servo position reference q_ref = integral of v_r (rad), shape (6,)."""
        return self._qref.copy()

    def ee_position(self) -> np.ndarray:
        """World position of the "ee" site (tool tip centre) (m), shape (3,)."""
        return self.data.site_xpos[self._ee_site].copy()

    def flange_pose(self) -> np.ndarray:
        """World pose of the "flange" site (DH frame 6), 4x4, translation in m."""
        pose = np.eye(4)
        pose[:3, :3] = self.data.site_xmat[self._flange_site].reshape(3, 3)
        pose[:3, 3] = self.data.site_xpos[self._flange_site]
        return pose

    def ee_contact(self) -> bool:
        """True while the tool touches the pole (pole scene; False elsewhere)."""
        if self.contact_sensor_index < 0:
            return False
        return bool(self.data.sensordata[self.contact_sensor_index] > 0.0)

    # ------------------------------------------------- what the compiled tick reads
    @property
    def motor_torque_view(self) -> np.ndarray:
        """A view of the motor torques (Nm, (6,)) in MjData (getActualCurrent is this / k_t)."""
        return self._tau

    @property
    def hand_mocap_id(self) -> int:
        """Mocap index of the hand (-1 without one)."""
        return self._hand_mocap

    @property
    def hand_tendon_id(self) -> int:
        """Tendon id of the hand spring (-1 without one)."""
        return self._hand_tendon

    @property
    def ee_site_id(self) -> int:
        """Site id of the tool tip "ee"."""
        return self._ee_site

    @property
    def contact_sensor_index(self) -> int:
        """Index in sensordata of the tool-pole contact sensor (-1 without a pole)."""
        return self._contact_sensor

    def pole_contact_force(self) -> float:
        """Normal force between tool and pole (N), 0 without contact."""
        total = 0.0
        wrench = np.zeros(6)
        for i in self._pole_contacts():
            mujoco.mj_contactForce(self.model, self.data, i, wrench)
            total += wrench[0]
        return total

    def pole_penetration(self) -> float:
        """Largest tool-pole penetration depth (m), 0 without contact."""
        idx = self._pole_contacts()
        return float(max((-self.data.contact.dist[i] for i in idx), default=0.0))

    def _pole_contacts(self) -> list[int]:
        d = self.data
        if self.pole_geom < 0 or d.ncon == 0:
            return []
        pair = {self.ee_geom, self.pole_geom}
        contact = d.contact
        # a Python loop: scenes have one or two contacts, fewer than numpy's overhead
        return [i for i in range(d.ncon) if {int(contact.geom1[i]), int(contact.geom2[i])} == pair]

    def gravity_torque(self, q) -> np.ndarray:
        """Motor torque (Nm) that holds the arm still at ``q`` (rad) against gravity.

        From the model; computed on a scratch MjData.
        """
        q = np.asarray(q, dtype=float)
        if q.shape != (N_JOINTS,):
            raise ValueError(f"q must have shape ({N_JOINTS},)")
        if self._scratch is None:
            self._scratch = mujoco.MjData(self.model)
        s = self._scratch
        s.qpos[:] = self.data.qpos
        s.qpos[:N_JOINTS] = q
        s.qvel[:] = 0.0
        mujoco.mj_kinematics(self.model, s)
        mujoco.mj_comPos(self.model, s)
        mujoco.mj_comVel(self.model, s)
        mujoco.mj_rne(self.model, s, 0, s.qfrc_inverse)
        return s.qfrc_inverse[:N_JOINTS].copy()

    # ---------------------------------------------------------------- scenes
    def set_pole_position(self, xyz) -> None:
        """Move the pole (pole scene): ``xyz`` (m) is the foot of its axis."""
        if self._pole_body < 0:
            raise RuntimeError("set_pole_position needs the pole scene")
        xyz = np.asarray(xyz, dtype=float)
        if xyz.shape != (3,) or not np.all(np.isfinite(xyz)):
            raise ValueError("xyz must be a finite (3,) position in m")
        self.model.body_pos[self._pole_body] = xyz
        mujoco.mj_forward(self.model, self.data)

    def set_pole_stiffness_scale(self, scale: float) -> None:
        """Scale the tool-pole contact stiffness (the scene's 5e4 N/m) by ``scale`` > 0.

        Keeps its damping ratio: direct solref (-k, -b), K in N/m is proportional
        to k and b ~ sqrt(k). Relative to the scene as compiled.
        """
        if not (math.isfinite(scale) and scale > 0):
            raise ValueError(f"pole_stiffness_scale must be positive, got {scale!r}")
        pid = self._find(mujoco.mjtObj.mjOBJ_PAIR, POLE_PAIR)
        if pid < 0:
            raise RuntimeError("set_pole_stiffness_scale needs the pole scene")
        solref0 = self._world_defaults["pair_solref"][pid]
        self.model.pair_solref[pid, 0] = solref0[0] * scale
        self.model.pair_solref[pid, 1] = solref0[1] * math.sqrt(scale)

    def pole_position(self) -> np.ndarray:
        """Foot of the pole's axis (m), shape (3,)."""
        if self._pole_body < 0:
            raise RuntimeError("pole_position needs the pole scene")
        return self.model.body_pos[self._pole_body].copy()

    def set_hand_target(self, xyz) -> None:
        """Move the hand (hand scene) to ``xyz`` (m, world)."""
        if self._hand_mocap < 0:
            raise RuntimeError("set_hand_target needs the hand scene")
        xyz = np.asarray(xyz, dtype=float)
        if xyz.shape != (3,) or not np.all(np.isfinite(xyz)):
            raise ValueError("xyz must be a finite (3,) position in m")
        self.data.mocap_pos[self._hand_mocap] = xyz

    def set_hand_stiffness(self, k: float, d: float) -> None:
        """Set the hand spring's stiffness k (N/m) and damping d (N s/m), both >= 0.

        (0, 0) releases the hand (zero force).
        """
        if self._hand_tendon < 0:
            raise RuntimeError("set_hand_stiffness needs the hand scene")
        if not (math.isfinite(k) and math.isfinite(d) and k >= 0 and d >= 0):
            raise ValueError("hand stiffness (N/m) and damping (N s/m) must be finite and >= 0")
        self.model.tendon_stiffness[self._hand_tendon] = k
        self.model.tendon_damping[self._hand_tendon] = d

    def set_grip_stiffness(self, k: float, d: float) -> None:
        """Set the stiffness k (N/m) and damping d (N s/m) of the two grip springs.

        They let the hand hold the tool's orientation (hand scene); each adds about
        k (0.2 m)^2 Nm/rad of rotational stiffness (and k N/m of translational
        stiffness). (0, 0): a point contact.
        """
        if self._grip_tendons.size == 0:
            raise RuntimeError("set_grip_stiffness needs the hand scene")
        if not (math.isfinite(k) and math.isfinite(d) and k >= 0 and d >= 0):
            raise ValueError("grip stiffness (N/m) and damping (N s/m) must be finite and >= 0")
        self.model.tendon_stiffness[self._grip_tendons] = k
        self.model.tendon_damping[self._grip_tendons] = d

    def hand_force(self) -> np.ndarray:
        """Force of the hand spring-damper on the ee (N, world), shape (3,)."""
        if self._hand_tendon < 0:
            raise RuntimeError("hand_force needs the hand scene")
        m, d, t = self.model, self.data, self._hand_tendon
        delta = d.mocap_pos[self._hand_mocap] - d.site_xpos[self._ee_site]
        length = float(np.linalg.norm(delta))
        if length == 0.0:
            return np.zeros(3)
        tension = m.tendon_stiffness[t] * length + m.tendon_damping[t] * d.ten_velocity[t]
        return tension * delta / length


def measure_pole_stiffness(
    q0=POLE_TEST_POSE,
    forces=(15.0, 45.0),
    push_speed: float = 0.003,
    settle_time: float = 0.6,
    **plant_kwargs,
) -> dict:
    """Static push test of the tool-pole contact stiffness (N/m).

    At pose ``q0`` (rad) the pole is put 0.2 mm in front of the tool, along
    the direction the tool tip moves when joint 0 turns positive.  Joint 0 then
    pushes at ``push_speed`` (rad/s) until the normal force reaches each of
    ``forces`` (N), and the robot holds (speedJ 0) for ``settle_time`` (s);
    force and penetration are averaged over the last half of the hold.
    Returns {"stiffness": slope dF/dx between the levels (N/m),
    "secant": F/x at each level (N/m), "forces": (N), "depths": (m),
    "stopped": whether a protective stop occurred}.
    """
    plant = URPlant("pole", **plant_kwargs)
    plant.reset(q0)
    m = plant.model
    tip = plant.ee_position()
    tangent = np.cross([0.0, 0.0, 1.0], tip)  # +q0 motion direction of the tip
    tangent /= np.linalg.norm(tangent)
    gap = 0.0002
    tool_radius = float(m.geom_size[plant.ee_geom, 0])
    pole_radius = float(m.geom_size[plant.pole_geom, 0])
    foot = tip + tangent * (tool_radius + pole_radius + gap)
    foot[2] = 0.0
    plant.set_pole_position(foot)
    v_push = np.zeros(N_JOINTS)
    v_push[0] = push_speed
    hold = np.zeros(N_JOINTS)
    accel = 1.0  # rad/s^2
    max_push_ticks = int(round(10.0 / plant.control_period))
    settle_ticks = int(round(settle_time / plant.control_period))
    out_f, out_x = [], []
    for target in forces:
        for _ in range(max_push_ticks):
            plant.speedJ(v_push, accel)
            plant.advance()
            if plant.pole_contact_force() >= target:
                break
        f_hist, x_hist = [], []
        for k in range(settle_ticks):
            plant.speedJ(hold, accel)
            plant.advance()
            if k >= settle_ticks // 2:
                f_hist.append(plant.pole_contact_force())
                x_hist.append(plant.pole_penetration())
        out_f.append(float(np.mean(f_hist)))
        out_x.append(float(np.mean(x_hist)))
    slope = (out_f[-1] - out_f[0]) / (out_x[-1] - out_x[0])
    return {
        "stiffness": float(slope),
        "secant": [f / x for f, x in zip(out_f, out_x, strict=True)],
        "forces": out_f,
        "depths": out_x,
        "stopped": plant.isProtectiveStopped(),
    }
