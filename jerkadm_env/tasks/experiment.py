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
from typing import Any

import numpy as np

from ..control.admittance import VARIANT_CODES, JerkLimitedAdmittance, LimiterParams, Variant
from ..control.layout import C_VV, CLOCK_K, N_COEFFS, TALLY_EMPTY, TALLY_STEPS
from ..control.params import CONTROL_PERIOD
from ..control.status import Status
from ..loop import window
from ..loop.admittance_loop import DIVERGED_REASON, LOG_FIELDS, AdmittanceLoop, LoopLog
from ..robots.gravity import GravityModel
from ..robots.sensing import ForceEstimator, seeded_generator
from ..robots.sim.plant import SERVO_BANDWIDTH_HZ, URPlant
from ..robots.ur3e import N_JOINTS
from .task import (  # noqa: F401  (re-exported: the experiments' public names)
    EXP1_DEADZONE,
    EXP2_CONTACT_OFFSET,
    EXP2_DEADZONE,
    EXP2_PD0,
    EXP3_DEADZONE,
    EXPERIMENTS,
    HOME_POSE,
    TASKS,
    ExperimentConfig,
    Task,
    experiment_config,
    make_task,
    place_pole_for_contact,
)

__all__ = [
    "EXPERIMENTS",
    "Experiment",
    "ExperimentConfig",
    "Trace",
    "run_experiment",
    "experiment_config",
    "HOME_POSE",
]

#: The scene of each experiment (its task's).
EXPERIMENT_SCENES = {name: cls.scene for name, cls in TASKS.items()}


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
    dt: float = CONTROL_PERIOD  # s, the control period T (the plant's)
    status: Status = Status.OK

    @property
    def joints(self) -> tuple[int, ...]:
        """The admittance-controlled joints of the run (its configuration's ``joints``)."""
        return self.config.joints

    def mask(self, phase: str) -> np.ndarray:
        """Boolean mask of the ticks in ``phase``."""
        return self.phase == phase


#: The loop's status while it runs normally (Status.OK, looked up once: an enum member's lookup is slow).
_OK = Status.OK

#: URPlant keyword arguments that set the servo's gains (then ``servo_bandwidth`` must stay nominal).
SERVO_GAIN_KWARGS = ("servo_kp", "servo_kv", "servo_ki")


def apply_robot(plant: URPlant, cfg: ExperimentConfig) -> None:
    """Put the robot fields of ``cfg`` into ``plant`` (a new one or the previous episode's).

    The servo bandwidth (Hz), the friction and armature factors, and the payload (kg, m).

    Raises:
        ValueError: ``cfg.plant_kwargs`` sets servo gains and ``servo_bandwidth`` is not the nominal one.
    """
    if any(key in cfg.plant_kwargs for key in SERVO_GAIN_KWARGS):
        if cfg.servo_bandwidth != SERVO_BANDWIDTH_HZ:
            raise ValueError(
                f"servo_bandwidth = {cfg.servo_bandwidth} Hz and plant_kwargs servo gains both set the servo; give one"
            )
    else:
        plant.set_servo_bandwidth(cfg.servo_bandwidth)
    plant.set_friction(cfg.coulomb_scale, cfg.viscous_scale)
    plant.set_armature_scale(cfg.armature_scale)
    plant.set_payload(cfg.payload_mass, cfg.payload_com_z)


class Experiment:
    """One run of an experiment that can be advanced window by window.

    Joins a :class:`~jerkadm_env.tasks.task.Task` (what is asked), the MuJoCo
    plant (the world it acts on) and the loop. ``run_experiment`` runs it to
    the end; the tuning environment runs it in windows of ``ticks_per_step``
    ticks and changes the limiter between them.

    Args:
        cfg: the experiment configuration (see :func:`experiment_config`).
        variant: controller variant.
        seed: seed of the current noise.
        limiter: initial limiter parameters (default: those in ``cfg``).
        plant: a plant of the same scene to reuse (an env's previous episode's): its world is
            restored and its deadtime set; a new one is built when None or of another scene
            or when ``cfg.plant_kwargs`` are given.
        compiled: run windows as one compiled call per segment between
            world events (:func:`jerkadm_env.loop.window.run_window`); False runs
            the reference: :meth:`AdmittanceLoop.tick` over the plant protocol,
            tick by tick, with the numpy controller. Both give the same trace.
        noise_rng: a generator to reseed with ``seed`` for the current noise (an env's previous
            episode's; :func:`~jerkadm_env.robots.sensing.seeded_generator`): the same noise as a
            new one, and a compiled batch that holds it need not take it again.
    """

    def __init__(
        self,
        cfg: ExperimentConfig,
        variant: Variant,
        seed: int = 0,
        limiter: LimiterParams | None = None,
        *,
        compiled: bool = True,
        plant: URPlant | None = None,
        noise_rng: np.random.Generator | None = None,
    ):
        self.cfg, self.variant, self.seed, self.compiled = cfg, variant, seed, bool(compiled)
        scene = EXPERIMENT_SCENES[cfg.name]
        if plant is not None and plant.scene == scene and not cfg.plant_kwargs:
            plant.restore_world()  # the previous episode's plant, as good as new after reset
            plant.set_deadtime(cfg.deadtime)
        else:
            plant = URPlant(scene, deadtime=cfg.deadtime, **cfg.plant_kwargs)
        apply_robot(plant, cfg)
        self.plant = plant
        self.T = plant.control_period
        self.task: Task = make_task(cfg, self.T)
        deadzone = np.broadcast_to(np.asarray(cfg.deadzone, dtype=float), (N_JOINTS,))
        self.estimator = ForceEstimator(
            plant.torque_constants,
            deadzone,
            GravityModel(cfg.payload_mass, (0.0, 0.0, cfg.payload_com_z)),
            current_noise_std=cfg.current_noise_std,
            gravity_scale=cfg.gravity_scale,
            rng=seeded_generator(seed, noise_rng),
        )
        ctrl = JerkLimitedAdmittance(
            cfg.admittance(), limiter or cfg.limiter(), self.T, n_dof=len(cfg.joints), variant=variant
        )
        self.controller = ctrl
        self.loop = AdmittanceLoop(plant, ctrl, self.estimator, cfg.joints, speedj_acceleration=cfg.speedj_acceleration)
        self.ticks = self.task.ticks
        # [ticks run so far, the episode's ticks] (int64): :attr:`k` reads it; a batched window writes it
        self.clock = np.array([0, self.ticks], dtype=np.int64)
        self.contact = np.zeros(self.ticks, dtype=bool)
        self.hand_force = np.zeros((self.ticks, 3))
        q0 = np.asarray(cfg.q0, dtype=float)
        self._joints = np.asarray(cfg.joints, dtype=np.intp)
        self.task.prepare_world(plant, q0)
        plant.reset(q0)
        self.loop.reset(pd0=self.task.pd_at(0))
        self._next_event = 0
        self._accel_step = np.full(N_JOINTS, cfg.speedj_acceleration * self.T)
        m = plant.model
        self._wcfg = np.array(
            [
                VARIANT_CODES[variant],
                plant.hand_mocap_id,
                plant.ee_site_id,
                plant.hand_tendon_id,
                plant.contact_sensor_index,
            ],
            dtype=np.int64,
        )
        self._hand_kd = np.zeros(2)
        self._no_rows = np.zeros((N_COEFFS - C_VV, len(cfg.joints)))  # run_window's switch rows when none
        self._counters = np.zeros(2, dtype=np.int64)  # run_window's empty-L_k count and switch flag
        self._kargs: tuple | None = None  # run_window's arguments that last the episode
        self._log_buffer: dict[str, np.ndarray] | None = None  # the log arrays run(reuse_log=True) rewrites
        self._log_views: tuple | None = None  # (log, its KERNEL_LOG_FIELDS arrays): run_window's log argument
        self._window: tuple[int, LimiterParams | None] = (0, None)  # window_call's first tick and limiter
        self._fd = np.zeros(len(cfg.joints))  # f_d, Nm: the experiments ask for no force
        self._tendon_kd = (m.tendon_stiffness, m.tendon_damping)
        self._batch: tuple | None = None  # batch_item's arguments, for the log of _log_buffer
        self._replaced: tuple = ()  # (the limiter batch_plan replaced,) until its window ran

    @property
    def k(self) -> int:
        """Ticks run so far (the next tick's index)."""
        return int(self.clock[CLOCK_K])

    @k.setter
    def k(self, value: int) -> None:
        self.clock[CLOCK_K] = value

    def pd_at(self, k: int) -> np.ndarray:
        """Desired position of the controlled joints at tick k, rad."""
        return self.task.pd_at(k)

    # ------------------------------------------------------------ running
    @property
    def log_buffer(self) -> dict[str, np.ndarray] | None:
        """The log arrays that the windows of ``run(reuse_log=True)`` and :meth:`batch_plan` rewrite."""
        return self._log_buffer

    @property
    def done(self) -> bool:
        """True once all ticks have run or the run stopped."""
        return self.k >= self.ticks or self.loop.status != Status.OK

    def run(
        self,
        ticks: int | None = None,
        limiter: LimiterParams | None = None,
        limiter_tick: int = 0,
        limiter_rows: np.ndarray | None = None,
        reuse_log: bool = False,
    ) -> LoopLog:
        """Run the next ``ticks`` ticks (default: to the end); return their log.

        ``limiter``: new limiter parameters that take effect before the window's tick
        ``limiter_tick`` (0: before its first); the parameters in force hold until then
        (the decision a tuner makes during the previous window, applied when it is ready).
        The log also holds ``contact`` (n,) and ``hand_force`` (n, 3), N.
        ``limiter_rows``: the limiter's coefficient rows C_VV..C_JY, (8, n_c) or (8, 1), already
        derived and checked (:func:`jerkadm_env.envs.codec.decode_batch`); by default the
        controller derives and checks them. ``reuse_log``: write the log into the arrays of the
        previous call of the same length (the returned log is valid until the next run; for callers
        that keep no log, such as the env without ``record_trace``).
        """
        k0 = self.k
        n = self.ticks - k0 if ticks is None else max(min(int(ticks), self.ticks - k0), 0)
        if limiter is not None and limiter_tick < 0:
            raise ValueError(f"limiter_tick must be >= 0, got {limiter_tick!r}")
        switch = k0 + int(limiter_tick) if limiter is not None else None
        # the compiled window switches the limiter itself at its tick and classifies each tick's
        # bound with the limiter then in force; the reference switches between two segments
        rows = None
        if limiter is not None and self.compiled:
            rows = self.controller.limiter_rows(limiter) if limiter_rows is None else limiter_rows
        log = self._reused_log(n) if reuse_log else self.loop.new_log(n)
        # the reference classifies its bounds after the ticks, from v and a before them
        v0 = a0 = np.empty(0)
        if not self.compiled:
            v0, a0 = self.controller.velocity, self.controller.acceleration
        events = self.task.events
        done = classified = 0
        while done < n and self.loop.status == Status.OK:
            k = self.k
            if switch == k and limiter is not None and not self.compiled:
                self.loop.classify_bounds(log, v0, a0, done, classified)  # the ticks so far: the old limiter
                v0, a0, classified = self.controller.velocity, self.controller.acceleration, done
                self.controller.set_limiter(limiter)
                switch = None
            if self._next_event < len(events) and events[self._next_event] == k:
                self.task.apply_event(k, self.plant)
                self._next_event += 1
            nxt = events[self._next_event] if self._next_event < len(events) else self.ticks
            if switch is not None and not self.compiled:
                nxt = min(nxt, switch)
            m = min(k0 + n, nxt) - k
            if self.compiled:
                rel = switch - k if switch is not None and k <= switch < k + m else -1
                ran, switched = self._segment_compiled(k, m, log, done, rel, rows)
                if switched and limiter is not None:
                    self.controller.limiter = limiter  # the kernel wrote its coefficient rows
                    switch = None
            else:
                ran = self._segment_reference(k, m, log, done)
            done += ran
            self.k += ran
            if ran < m:
                break
        if not self.compiled:
            self.loop.classify_bounds(log, v0, a0, done, classified)
        return LoopLog(log, done, self.loop.stop_reason, self.loop.status)

    def _kernel_args(self) -> tuple:
        """run_window's plant, hand, estimator and controller arguments.

        The same arrays for the whole episode (the plant, the estimator and the controller are set up before tick 0).
        """
        if self._kargs is None:
            plant, est, ctrl, d = self.plant, self.estimator, self.controller, self.plant.data
            gm = est.gravity
            if not isinstance(gm, GravityModel):
                raise TypeError("the compiled tick needs a GravityModel as the estimator's gravity model")
            self._kargs = (
                plant.kernel_arrays(),
                (d.mocap_pos, d.site_xpos, d.ten_velocity, self._hand_kd),
                (
                    plant.motor_torque_view,
                    est.torque_constants,
                    est.deadzone,
                    est.gravity_scale,
                    gm.dh,
                    gm.masses,
                    gm.coms,
                    gm.g,
                ),
                (ctrl.state, ctrl.coeffs, self._counters),
            )
        return self._kargs

    def _world_rows(self, k: int, m: int):
        return self.task.hand_targets(k, m), np.ascontiguousarray(self.task.pd(k, m))

    def _segment_reference(self, k: int, m: int, log: dict, row: int) -> int:
        """Ticks k..k+m-1 through the plant protocol, tick by tick (the reference)."""
        plant, loop = self.plant, self.loop
        targets, pd = self._world_rows(k, m)
        hand = plant.hand_tendon_id >= 0
        for i in range(m):
            if len(targets):
                plant.set_hand_target(targets[i])
            if hand:
                self.hand_force[k + i] = plant.hand_force()
            self.contact[k + i] = plant.ee_contact()
            if not loop.tick(pd[i], 0.0, log, row + i):
                return i
            if loop.status == Status.DIVERGED:
                return i + 1
        return m

    def _segment_compiled(
        self, k: int, m: int, log: dict, row: int, switch: int = -1, new_rows: np.ndarray | None = None
    ) -> tuple[int, bool]:
        """Ticks k..k+m-1 as one call of :func:`jerkadm_env.loop.window.run_window`.

        Before the segment's tick ``switch`` (-1: none) the limiter rows become ``new_rows``. Returns the ticks
        run and whether the switch happened.
        """
        ran, code = window.run_window(*self._segment_args(k, m, log, row, switch, new_rows))
        return int(ran), self._segment_end(ran, code)

    def _segment_args(self, k: int, m: int, log: dict, row: int, switch: int, new_rows: np.ndarray | None) -> tuple:
        """run_window's arguments for ticks k..k+m-1, written into the log from its row ``row``."""
        targets, pd = self._world_rows(k, m)
        t = self.plant.hand_tendon_id
        if t >= 0:
            self._hand_kd[0], self._hand_kd[1] = self._tendon_kd[0][t], self._tendon_kd[1][t]
        if row == 0 and m == len(log["q"]):  # the whole log (a window without events): its arrays as they are
            views = self._log_views
            if views is None or views[0] is not log:
                views = self._log_views = (log, tuple(log[name] for name in KERNEL_LOG_FIELDS))
            logs = views[1] + (self.contact[k : k + m], self.hand_force[k : k + m], log["bound"])
        else:
            rows = slice(row, row + m)
            logs = tuple(log[name][rows] for name in KERNEL_LOG_FIELDS) + (
                self.contact[k : k + m],
                self.hand_force[k : k + m],
                log["bound"][rows],
            )
        self._counters[:] = 0
        kplant, khand, kest, kctrl = self._kernel_args()
        return (
            m,
            kplant,
            khand,
            kest,
            kctrl,
            self._wcfg,
            self._joints,
            pd,
            self._fd,
            self._accel_step,
            self.estimator.noise_rows(m),
            np.ascontiguousarray(targets),
            logs,
            (switch, new_rows if new_rows is not None else self._no_rows),
        )

    def _segment_end(self, ran: int, code: int) -> bool:
        """The bookkeeping after a run_window call that ran ``ran`` ticks and returned ``code``.

        The controller's counters, the loop's status and stop reason; True if the limiter switched.
        """
        self._note_window(ran, code, int(self._counters[0]))
        return bool(self._counters[1])

    def _note_window(self, ran: int, code: int, empty: int) -> None:
        """The bookkeeping of ``ran`` ticks that ended with status ``code``.

        The controller's step counters (``empty`` of the ticks by the empty-L_k rule), and the
        loop's status and stop reason.
        """
        tally = self.controller.tally
        tally[TALLY_STEPS] += ran + (code == window.ST_PROTECTIVE_STOP)
        tally[TALLY_EMPTY] += empty
        self.note_stop(code)

    def note_stop(self, code: int) -> None:
        """The loop's status and stop reason after a window that ended with status ``code`` (nothing if OK).

        All the bookkeeping a window of :func:`jerkadm_env.envs.measure.batch_window` leaves to
        Python (the call itself writes the ticks run and the controller's tally), and that only
        where it stopped.
        """
        if code == window.ST_OK:
            return
        status = Status(code)
        if status == Status.PROTECTIVE_STOP:
            reason = f"protective stop: {self.plant.protective_stop_reason}"
        elif status == Status.DIVERGED:
            self.plant.diverged = True
            reason = DIVERGED_REASON
        elif status == Status.NONFINITE_READING:
            reason = "diverged: non-finite robot readings"
        else:
            reason = "diverged: non-finite input or command in the controller"
        self.loop.status, self.loop.stop_reason = status, reason

    # ------------------------------------------------- one window as one call
    def window_call(
        self,
        ticks: int,
        limiter: LimiterParams | None,
        limiter_tick: int,
        limiter_rows: np.ndarray | None,
    ) -> tuple | None:
        """run_window's arguments for the next ``ticks`` ticks as one compiled call, or None.

        What :meth:`run` (``reuse_log=True``) does for a window that is one compiled segment, split
        so that a caller can run the call inside a compiled function of its own (the env measures
        and observes the window in the same call). None where the window is not one segment (the
        reference loop, a stopped run, no ticks left, a world event inside it): :meth:`run` then
        runs it. After the call, :meth:`end_window` with the call's (ticks run, status code).
        """
        if limiter is not None and limiter_tick < 0:
            raise ValueError(f"limiter_tick must be >= 0, got {limiter_tick!r}")
        k0 = self.k
        n = self._begin_segment(ticks)
        if n == 0:
            return None
        rows = None
        if limiter is not None:
            rows = self.controller.limiter_rows(limiter) if limiter_rows is None else limiter_rows
        switch = int(limiter_tick) if limiter is not None and limiter_tick < n else -1
        self._window = (k0, limiter)
        return self._segment_args(k0, n, self._reused_log(n), 0, switch, rows)

    def end_window(self, ran: int, code: int) -> LoopLog:
        """The log of the call :meth:`window_call` set up, once it ran ``ran`` ticks with status ``code``."""
        k0, limiter = self._window
        ran = int(ran)
        self._note_window(ran, code, int(self._counters[0]))
        if self._counters[1] and limiter is not None:
            self.controller.limiter = limiter  # the kernel wrote its coefficient rows
        self.k = k0 + ran
        log = self._log_buffer
        assert log is not None
        return LoopLog(log, ran, self.loop.stop_reason, self.loop.status)

    def _begin_segment(self, ticks: int) -> int:
        """Begin the next ``ticks`` ticks as one compiled segment: how many of them it runs.

        All of them that the episode has left, or 0 where they are not one segment (the reference
        loop, a stopped run, no ticks left, a world event after their first tick). The world events
        due before their first tick (such as each task's at tick 0) are applied here, as :meth:`run`
        applies them before its first segment, so a window that starts with one is still one call.
        """
        k0 = int(self.clock[CLOCK_K])
        n = min(int(ticks), self.ticks - k0)
        if n <= 0 or not self.compiled or self.loop.status != _OK:
            return 0
        events = self.task.events
        nxt, last = self._next_event, len(events)
        if nxt < last and events[nxt] == k0:
            while nxt < last and events[nxt] == k0:
                self.task.apply_event(k0, self.plant)
                nxt += 1
            self._next_event = nxt
        if nxt < last and events[nxt] < k0 + n:
            return 0
        return n

    def _reused_log(self, n: int) -> dict[str, np.ndarray]:
        """The log arrays that ``run(reuse_log=True)``, the one-call window and the batch rewrite.

        Made anew for another length ``n``, and :meth:`batch_item`'s arguments with them.
        """
        if self._log_buffer is None or len(self._log_buffer["q"]) != n:
            self._log_buffer = self.loop.new_log(n)
            self._batch = None
        return self._log_buffer

    @property
    def phase(self) -> np.ndarray:
        """Each tick's phase label (an object array of str).

        The task's script, with the labels that depend on the run (such as "contact" from the first
        contact on) written over the ticks run so far.
        """
        phase = self.task.phase_names.copy()
        self.task.label_run(phase, self.contact, self.k)
        return phase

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
            hand_force=self.hand_force[:n].copy() if self.task.has_hand else None,
            dt=self.T,
            status=log.status,
        )

    # ------------------------------------------- windows of a batch of robots
    def batch_plan(self, ticks: int, limiter_tick: int, limiter: Any) -> tuple[int, int, int] | None:
        """Take the next ``ticks`` ticks for :func:`jerkadm_env.envs.measure.batch_window`, or None.

        The window's (first tick, ticks, switch tick): the switch tick where ``limiter`` (None:
        no new one) takes effect (-1: none); the call takes the window's current noise from the
        estimator itself, and writes the ticks run and the controller's tally. A limiter that
        switches inside the window is the controller's from now on (its rows the call writes at
        the switch). None (nothing taken) where :meth:`window_call` would give None or the hand
        moves: :meth:`run` runs it. After the call, nothing more where it ran to its end, else
        :meth:`end_batch_stop`.
        """
        k0 = int(self.clock[CLOCK_K])
        n = self._begin_segment(ticks)
        if n == 0 or limiter_tick < 0 or self.task.moves_hand(k0):
            return None
        log = self._log_buffer
        if log is None or len(log["q"]) != n or self._batch is None:  # the log's and the item's arrays, anew
            self._reused_log(n)
            self.batch_item()
        if limiter is not None and limiter_tick < n:
            self._replaced = (self.controller.swap_limiter(limiter),)
            return k0, n, int(limiter_tick)
        self._replaced = ()
        return k0, n, -1

    def batch_item(self) -> tuple:
        """The arguments of :func:`jerkadm_env.envs.measure.batch_window` that last the window's log.

        (plant, hand, estimator, controller, W_* codes, joints, f_d, A* T, the episode's p_d, the
        estimator's noise block, position and std (``noise_block``; its generator apart), the scratch noise rows of a window that crosses
        blocks, the hand's (0, 3) targets, the log's arrays, the episode's
        contact and hand force, the log's Bound codes, the tendons' stiffness and damping, the
        empty switch rows, the counters, :attr:`clock`, the controller's tally).
        """
        if self._batch is None:
            log = self._log_buffer
            assert log is not None
            width = self.estimator.current_noise_std.shape[0]
            scratch = np.zeros((len(log["q"]), width))  # a window's noise that crosses blocks (zeros: none)
            pd_all = np.ascontiguousarray(self.task.pd(0, self.ticks))
            log_rows = tuple(log[name] for name in KERNEL_LOG_FIELDS)
            self._batch = (
                *self._kernel_args(),
                self._wcfg,
                self._joints,
                self._fd,
                self._accel_step,
                pd_all,
                self.estimator.noise_block(),  # its generator apart: the vector env's list holds it
                scratch,
                np.zeros((0, 3)),  # the hand's targets: it does not move
                log_rows,
                self.contact,
                self.hand_force,
                log["bound"],
                self._tendon_kd,
                self._no_rows,
                self._counters,
                self.clock,
                self.controller.tally,
            )
        return self._batch

    def end_batch_stop(self, code: int, switched: bool) -> None:
        """The bookkeeping of a window of :func:`jerkadm_env.envs.measure.batch_window` that stopped.

        Status ``code`` (not OK): the loop's status and stop reason (:meth:`note_stop`); where it
        stopped before its switch (not ``switched``), the limiter :meth:`batch_plan` replaced is
        the controller's again.
        """
        self.note_stop(code)
        if self._replaced and not switched:
            self.controller.swap_limiter(self._replaced[0])
        self._replaced = ()


#: The loop's log fields the compiled window writes, in its order (``bound`` is classified after).
KERNEL_LOG_FIELDS = tuple(name for name in LOG_FIELDS if name != "bound")


def run_experiment(name: str, variant: Variant, seed: int = 0, **overrides: Any) -> Trace:
    """Run experiment ``name`` ("exp1", "exp2", "exp3") with ``variant``.

    ``variant``: "proposed", "simple" or "linear"; see the module doc and :class:`Trace`.
    """
    exp = Experiment(experiment_config(name, **overrides), variant, seed)
    return exp.trace(exp.run())
