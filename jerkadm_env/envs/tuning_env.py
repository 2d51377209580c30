"""Gymnasium environment: a policy tunes the jerk limiter while the robot works.

Thin by design (docs/architecture.md): the env maps actions to limiter parameters,
runs the admittance loop of :mod:`jerkadm_env.loop.admittance_loop` on the MuJoCo UR3e of
:mod:`jerkadm_env.robots.sim.plant` through the experiments of
:mod:`jerkadm_env.tasks.experiment`, and turns each window's log into an observation
and named reward terms with the pure functions of :mod:`jerkadm_env.metrics`.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ..control.admittance import IdealAdmittance, LimiterParams, Variant
from ..control.params import LimiterSlot, resolved
from ..control.status import Status
from ..loop.admittance_loop import LoopLog
from ..robots.sim.plant import CONTROL_PERIOD, N_JOINTS  # CONTROL_PERIOD: before the first plant exists
from ..tasks.experiment import Experiment, ExperimentConfig, experiment_config
from ..tasks.task import RANDOMIZATION, check_mixture, check_ranges, draw_config, pick_component
from .measure import (  # noqa: F401  (re-exported)
    ACC_VIB_SCALE,
    METRIC_ROWS,
    N_FEATURES,
    N_ROW,
    RESP_SCALE,
    ROW_PERIOD,
    ROW_PREFERENCE,
    ROW_W_RESPONSIVENESS,
    ROW_W_VIBRATION,
    TAU_SCALE,
    TAU_VIB_SCALE,
    env_window,
    measure_window,
    observation_into,
    vibration_band_rms,
    window_features,
)
from .rendering import check_human_display, check_offscreen_gl

__all__ = [
    "JerkAdmittanceTuningEnv",
    "SCENARIOS",
    "EVAL_SEEDS",
    "VALIDATION_SEEDS",
    "TRAIN_SEED_LIMIT",
    "window_inputs",
    "observation_vector",
    "next_u",
    "limiter_from_u",
    "PREFERENCE_RANDOM",
    "OBS_LAYOUT_VERSION",
    "check_preference",
    "observation_layout",
    "DEFAULT_DECISION_DELAY",
    "default_decision_delay",
]

#: Env scenario -> paper experiment.
SCENARIOS = {"hand_guide": "exp1", "pole_contact": "exp2", "circle6d": "exp3"}
#: Episode length (s) of each scenario: its task's duration (the env truncates at its end); the
#: mixture's is its longest task's.
EPISODE_SECONDS = {scenario: experiment_config(exp).duration for scenario, exp in SCENARIOS.items()}
EPISODE_SECONDS["mixed"] = max(EPISODE_SECONDS.values())

#: Held-out evaluation seeds. Training runs seed their environments with
#: seeds below ``TRAIN_SEED_LIMIT``, so no evaluation episode is ever trained on.
TRAIN_SEED_LIMIT = 1_000_000
EVAL_SEEDS = tuple(range(TRAIN_SEED_LIMIT, TRAIN_SEED_LIMIT + 20))
#: Held out from training too, but not the test set: for choosing checkpoints
#: during training (EvalCallback), so that the reported EVAL_SEEDS stay unseen.
VALIDATION_SEEDS = tuple(range(TRAIN_SEED_LIMIT + 1000, TRAIN_SEED_LIMIT + 1020))

# --- action ranges: see codec.py (re-exported here) ------------------------------
from .codec import H_MAX, J_MAX, J_MIN, JS_MAX, JS_MIN, JY_RATIO_MIN, P_MARGIN, P_MAX, ActionCodec  # noqa: E402, F401

# --- normalisation of observation and reward ---------------------------------
OBS_CLIP = 10.0
#: The keys of each step's info, in order (``preference`` follows where the env has one): the reward
#: terms (before weighting), the vibration (Nm, rad/s^2) and tracking error (rad) behind them, contact,
#: the experiment, the episode time (s), why it stopped, the loop's Status, and the limiter decided
#: last (J, Jy, Js rad/s^3, P s, H 1/s; means over the joints).
INFO_KEYS = (
    "reward_vibration",
    "reward_responsiveness",
    "reward_stop",
    "vib_tau_Nm",
    "vib_acc_rad_s2",
    "resp_err_rad",
    "contact",
    "experiment",
    "time",
    "termination_reason",
    "status",
    "J",
    "Jy",
    "Js",
    "P",
    "H",
)

#: The reward's weighted terms, in the order the reward sums them (``reward_weights``' keys).
REWARD_WEIGHT_KEYS = ("vibration", "responsiveness")

DEFAULT_TICKS_PER_STEP = 50  # 0.1 s
#: Ticks into a window at which the policy's decision takes effect (20 ms at T = 2 ms); the
#: previous parameters hold until then. On a robot the tuner cannot observe and infer inside a
#: 2 ms cycle: its own process gets the window's log at the window's end and must answer before
#: this tick (``jerkadm deploy`` applies decisions at exactly this tick and skips a late one).
#: Observation and inference take about 0.5 ms on a 2-core machine; the slowest cycles seen there
#: under load took 10-17 ms. 20 ms covers them and leaves 80 % of each window to the new setting.
DEFAULT_DECISION_DELAY = 10


def default_decision_delay(ticks_per_step: int = DEFAULT_TICKS_PER_STEP) -> int:
    """``DEFAULT_DECISION_DELAY`` ticks, or the window's last tick for a window that short."""
    return min(DEFAULT_DECISION_DELAY, int(ticks_per_step) - 1)


#: Reward lost per env step that a protective stop or divergence cuts off
#: (larger than any step's vibration + responsiveness cost in the paper's
#: settings), so that ending an episode early never pays.
DEFAULT_STOP_PENALTY = 5.0
#: The vibration term looks at the last 0.5 s above 2 Hz: the chatter of
#: Figs. 8 and 10 (tens of Hz) and the bouncing of Fig. 9 (a few Hz) count,
#: the hand's and the desired position's motion (below 1 Hz) does not.
DEFAULT_VIBRATION_WINDOW = 0.5  # s
DEFAULT_REWARD_VIBRATION_CUTOFF_HZ = 2.0  # Hz, the reward's band (the metrics' chatter band starts at 10 Hz)
#: The old name of ``DEFAULT_REWARD_VIBRATION_CUTOFF_HZ``.
DEFAULT_VIBRATION_CUTOFF_HZ = DEFAULT_REWARD_VIBRATION_CUTOFF_HZ
#: ``preference="random"``: w drawn uniformly from [0, 1] at every reset.
PREFERENCE_RANDOM = "random"

#: With ``observe_plant``: the robot's values that ``jerkadm identify`` estimates, appended to the
#: observation as log(estimate / reference): the servo's bandwidth (Hz, against the model's 25 Hz)
#: and the Coulomb friction scale (x the model's).
PLANT_OBSERVATION = ("servo_bandwidth", "coulomb_scale")
#: The reference each entry is taken against (Hz, 1).
PLANT_REFERENCE = {"servo_bandwidth": 25.0, "coulomb_scale": 1.0}
#: The relative error of each estimate (the standard deviation of log(estimate / true)): of the
#: order of identify's standard errors on the simulated robot (tests/test_identify.py recovers both
#: within 15 %), so the policy learns to trust them as far as a real identification deserves.
PLANT_ESTIMATE_SIGMA = {"servo_bandwidth": 0.1, "coulomb_scale": 0.2}
#: Mixed into the episode's seed for the estimates' own generator (the episode's draws stay as they are).
PLANT_ESTIMATE_STREAM = 0x504C414E


def plant_observation(values: dict[str, float]) -> np.ndarray:
    """The observation's plant entries of estimated ``values`` ({name: value} of :data:`PLANT_OBSERVATION`).

    log(value / :data:`PLANT_REFERENCE`), clipped to +-OBS_CLIP; what ``observe_plant`` appends.

    Raises:
        ValueError: a value missing, or not finite and > 0.
    """
    out = np.empty(len(PLANT_OBSERVATION))
    for i, name in enumerate(PLANT_OBSERVATION):
        v = values.get(name)
        if v is None or not (math.isfinite(float(v)) and float(v) > 0.0):
            raise ValueError(f"the plant observation needs {name} finite and > 0, got {v!r}")
        out[i] = math.log(float(v) / PLANT_REFERENCE[name])
    return np.clip(out, -OBS_CLIP, OBS_CLIP)


#: Version of the observation layout (the table in the class docstring). Runs record it with
#: their observation size (:func:`observation_layout`); loading a run of another layout raises.
#: 1: 13 features x 6 joints, the joint mask, the parameters, then w when ``preference`` is set.
OBS_LAYOUT_VERSION = 1


def check_preference(preference: Any) -> float | str | None:
    """``preference`` as the env keeps it: None, ``"random"`` or a float w in [0, 1].

    Raises:
        ValueError: a number outside [0, 1], NaN or inf, a string other than "random", or
            anything else (a bool included).
    """
    if preference is None:
        return None
    if isinstance(preference, str):
        if preference == PREFERENCE_RANDOM:
            return PREFERENCE_RANDOM
        raise ValueError(f"preference must be a number in [0, 1] or {PREFERENCE_RANDOM!r}, got {preference!r}")
    if isinstance(preference, (bool, np.bool_)) or not isinstance(preference, (int, float, np.integer, np.floating)):
        raise ValueError(f"preference must be a number in [0, 1] or {PREFERENCE_RANDOM!r}, got {preference!r}")
    w = float(preference)
    if not (math.isfinite(w) and 0.0 <= w <= 1.0):
        raise ValueError(f"preference must lie in [0, 1], got {preference!r}")
    return w


def observation_layout(
    per_joint: bool = False,
    preference: Any = None,
    decision_delay: int = DEFAULT_DECISION_DELAY,
    observe_plant: bool = False,
) -> dict[str, Any]:
    """What a run records about the observation it was trained on and the decision contract.

    The layout version, the size, whether w (``preference``) is its last entry, and the tick of each
    window at which a decision takes effect (``decision_delay``); with ``observe_plant``, also
    ``"plant"``: the names of the plant estimates at its end (:data:`PLANT_OBSERVATION`).
    """
    groups = N_JOINTS if per_joint else 1
    with_w = check_preference(preference) is not None
    layout: dict[str, Any] = {
        "version": OBS_LAYOUT_VERSION,
        "size": N_JOINTS * N_FEATURES + N_JOINTS + 5 * groups + int(with_w),
        "preference": with_w,
        "decision_delay": int(decision_delay),
    }
    if observe_plant:
        layout["plant"] = list(PLANT_OBSERVATION)
        layout["size"] += len(PLANT_OBSERVATION)
    return layout


def window_inputs(log, joints: np.ndarray) -> tuple[np.ndarray, ...]:
    """The arrays of a window's log (a LoopLog) that :func:`.measure.window_features` takes.

    Controlled joints only: (f_hat_c Nm, v rad/s, a rad/s^2, j rad/s^3, v_s rad/s, bound, f Nm), each (n, c).
    """
    j = joints
    return (log.tau_motor[:, j], log.v_cmd, log.a_cmd, log.j_cmd, log.qd[:, j], log.bound, log.f)


def observation_vector(
    feats: np.ndarray | None, joints: np.ndarray, u: np.ndarray, preference: float | None = None
) -> np.ndarray:
    """The observation of one robot, float32.

    The features of the controlled joints (c, N_FEATURES; None before the first window) in the
    6-joint layout, the joint mask, the parameters in force (2u - 1), and the preference w when the env
    has one; clipped to +-OBS_CLIP, float32.
    """
    full = np.zeros((N_JOINTS, N_FEATURES))
    mask = np.zeros(N_JOINTS)
    mask[joints] = 1.0
    if feats is not None:
        full[joints] = feats
    parts = [full.ravel(), mask, 2.0 * u - 1.0]
    if preference is not None:
        parts.append(np.array([preference]))
    obs = np.concatenate(parts)
    return np.clip(np.nan_to_num(obs, nan=0.0, posinf=OBS_CLIP, neginf=-OBS_CLIP), -OBS_CLIP, OBS_CLIP).astype(
        np.float32
    )


def next_u(codec: ActionCodec, action, u_prev: np.ndarray, max_param_rate: float | None) -> np.ndarray:
    """The parameters in [0, 1] units after ``action`` (checked and clipped by ``codec``).

    At most ``max_param_rate`` (action units per step) from ``u_prev``.
    """
    u = (codec.check(action) + 1.0) / 2.0
    if max_param_rate is not None:
        r = max_param_rate / 2.0  # in u units; the rate is given in action units
        u = np.clip(u, u_prev - r, u_prev + r)
    return u


def _hashable(key: tuple) -> bool:
    """Whether ``key`` can key a cache (per-joint admittance arrays cannot)."""
    try:
        hash(key)
    except TypeError:
        return False
    return True


def _mean(x: Any) -> float:
    """float(np.mean(x)) of an array (0-d or per joint, as the limiter's fields), without numpy's reduction for 0-d."""
    return float(x) if x.ndim == 0 else float(np.mean(x))


def limiter_from_u(codec: ActionCodec, u: np.ndarray, joints, per_joint: bool) -> LimiterParams:
    """The limiter of ``u`` (parameters in [0, 1] units); per-joint parameters cut to the controlled ``joints``."""
    lim = codec.to_params(2.0 * u - 1.0)
    if per_joint:
        j = list(joints)
        lim = LimiterParams(**{k: np.asarray(v)[j] if np.ndim(v) else v for k, v in lim.as_dict().items()})
    return lim


class JerkAdmittanceTuningEnv(gym.Env):
    """Tune (J, J_s, J_y, H, P) of the jerk limiter online, on a simulated UR3e.

    Each env step the policy picks the limiter parameters; the env applies
    them with :meth:`JerkLimitedAdmittance.set_limiter` (motion state kept),
    runs the loop for ``ticks_per_step`` control ticks of 2 ms (default 50,
    0.1 s) and returns what a real UR3e running this controller could measure
    about that window, and a reward for low vibration and high
    responsiveness.

    ## Action space

    ``Box(-1, 1, (5,), float32)``, or ``(5 * 6,)`` with ``per_joint=True``
    (one group per robot joint; groups of joints that are not controlled are
    ignored). Each group, with u = (a + 1)/2 in [0, 1], maps log-scaled to

    | idx | parameter | range | unit |
    |-----|-----------|-------|------|
    | 0 | J   | J_MIN .. J_MAX = 30 .. 3000 | rad/s^3 |
    | 1 | J_y | J * JY_RATIO_MIN^(1-u) : 0.01 J .. J (u = 1 is cN) | rad/s^3 |
    | 2 | J_s | JS_MIN .. JS_MAX = 10 .. 10000 | rad/s^3 |
    | 3 | P   | A/J - T + P_MARGIN .. P_MAX = 0.25 | s |
    | 4 | H   | 1/P .. H_MAX = 20000 | 1/s |

    Every point of the box is feasible: J_y <= J, and condition (28), P >=
    A/J - T and H >= 1/P, holds by construction. V and A stay at the
    configuration's values (Table 1: 1.5 rad/s, 5 rad/s^2). A finite action
    outside the box is clipped to it; NaN or inf raises ValueError. With
    ``max_param_rate`` r, each u moves at most r per step (no parameter
    bumps). :meth:`action_to_params` and :meth:`params_to_action` are the
    mapping and its inverse.

    ## Observation space

    ``Box(-10, 10, (6 * 13 + 6 + 5,), float32)`` (``+ 25`` with
    ``per_joint``): for each robot joint (zeros for joints not controlled),
    over the last window:

    | idx | feature | scale |
    |-----|---------|-------|
    | 0 | mean of f_hat_c = k_c c (motor torque estimate) | / 10 Nm |
    | 1 | std of f_hat_c | / 10 Nm |
    | 2 | band RMS of f_hat_c above 10 Hz (vibration) | / 1 Nm |
    | 3 | spectral centroid of f_hat_c above 10 Hz | / 250 Hz |
    | 4 | RMS of commanded velocity v | / V rad/s |
    | 5 | RMS of commanded acceleration a | / A rad/s^2 |
    | 6 | band RMS of a above 10 Hz | / A rad/s^2 |
    | 7 | RMS of commanded jerk j | / J_MAX rad/s^3 |
    | 8 | RMS of measured velocity v_s | / V rad/s |
    | 9-11 | fraction of ticks at the velocity, acceleration, jerk bound | 1 |
    | 12 | mean admittance input f (after the deadzone) | / 10 Nm |

    then a 0/1 mask of the controlled joints (6) and the current parameters
    as u in [-1, 1] (5, or 30 with ``per_joint``); with ``preference`` set, one
    more entry at the end: this episode's w in [0, 1]. Nothing here is simulator
    ground truth: no contact flags, no hand force. :func:`observation_layout`
    names the layout (``OBS_LAYOUT_VERSION``, size), which training runs record.

    ## Rewards

    ``reward = vibration_weight * vibration + responsiveness_weight *
    responsiveness + stop``, each term in ``info`` as ``reward_<name>``:

    - ``vibration`` = -(band RMS of f_hat_c / 1 Nm + band RMS of a / 1
      rad/s^2) / 2, averaged over the controlled joints, over the last
      ``vibration_window`` (0.5 s) above ``vibration_cutoff_hz`` (2 Hz), after
      removing the linear trend. The paper judges vibration by the chatter in
      f_hat_c (what the experimenter hears and feels: the motor torque) and
      in the commanded acceleration a (Figs. 8-10), at tens of Hz, and by the
      bouncing at contact (Fig. 9), at a few Hz; the intended motion (the
      hand, the slow pd ramp) lies below 1 Hz.
    - ``responsiveness`` = -RMS over the window of (measured q - ideal q) /
      0.01 rad, averaged over the controlled joints. The ideal q is the plain
      admittance law (5), without limits or deadtime, driven by the same
      measured force f and started from the controller's state at the start
      of the window. It is what the paper means by responsiveness: how
      faithfully the robot yields to the force as the virtual M, B, K say;
      an over-limited controller lags it, a limiter that never acts matches
      it up to the deadtime (and one control period: q is read before each
      tick's command).
    - ``stop`` = -stop_penalty * (1 + the env steps the experiment had
      left) on the step where a protective stop or a diverging simulation
      ends the episode (``terminated``), else 0, so that stopping early never
      pays; ``info["termination_reason"]`` says why ("" otherwise).

    With ``preference`` w (a number in [0, 1], or ``"random"``: drawn uniformly
    at every reset, after the episode's own draws, so the episode is the same
    as without it), ``reward = w * vibration + (1 - w) * responsiveness +
    stop`` instead, the weights above are ignored, and w is the observation's
    last entry. ``jerkadm/<Name>-mo-v0`` (:mod:`.mo`) returns the two terms as
    a vector, the stop term in each.

    ``jerkadm/PoleContact-v0`` registers ``responsiveness_weight=0.2``: in
    rigid contact the robot cannot follow the ideal proxy into the pole, the
    measured force oscillates and drives the light ideal proxy, and the task
    the paper sets (Exp II) is to keep contact without vibrating.

    ## Episodes and randomisation

    ``reset`` draws everything through ``self.np_random``: for ``mixed`` the
    experiment; with ``randomize=True`` the deadtime (4 to 8 ms in 0.5 ms
    steps), the current noise, the pole's stiffness (2e4 to 1e5 N/m) and
    position, the hand's stiffness, damping and force profile (see
    ``RANDOMIZATION``). With ``randomize=False`` the paper's values are used.
    No TimeLimit is registered: the episode ends (``truncated``) when the
    experiment's scripted duration is over (``max_episode_steps``).
    Evaluation uses ``EVAL_SEEDS``; train with seeds below
    ``TRAIN_SEED_LIMIT``. The robot itself is drawn too (``RANDOMIZATION["robot"]``):
    the servo's bandwidth, the joint friction, the rotor inertia, the gravity-model
    error and a payload; ``randomization`` replaces any field's range (e.g. centred on
    what ``jerkadm identify`` measured on your robot).

    ## Decisions

    The action of a step takes effect ``decision_delay`` ticks into the step's window
    (default ``DEFAULT_DECISION_DELAY`` = 10, 20 ms); until then the previous parameters
    hold, as on a robot, where the tuner observes and infers while the robot moves on.

    Args:
        scenario: "hand_guide" (Exp I), "pole_contact" (Exp II), "circle6d"
            (Exp III) or "mixed" (one of them per episode).
        ticks_per_step: control ticks per env step.
        per_joint: one parameter group per joint.
        variant: controller variant; "linear" ignores the action (plain
            admittance) and "simple" ignores J_y, J_s and H (cN).
        randomize: draw the scenario's parameters at every reset.
        vibration_weight, responsiveness_weight: reward weights (without ``preference``).
        preference: None (the weights above), w in [0, 1] (vibration against
            responsiveness, weights w and 1 - w) or "random" (w drawn per episode).
        vibration_window: s of history the vibration term looks at.
        vibration_cutoff_hz: lower band edge of the vibration term, Hz.
        stop_penalty: reward lost per env step cut off by a stop.
        max_param_rate: largest change of each normalised parameter per step
            (None: unlimited).
        episode_seconds: scripted duration of the experiment, s (default per
            scenario, ``EPISODE_SECONDS``).
        overrides: fixed :class:`ExperimentConfig` fields, applied after the
            randomisation (e.g. ``{"deadtime": 0.008}``).
        deadtime: shorthand for ``overrides["deadtime"]`` (s), disabling the
            deadtime randomisation.
        randomization: field -> (low, high) replacing the range of that drawn field
            (:func:`jerkadm_env.tasks.task.check_ranges`; low == high pins it).
        randomization_mix: a mixture of draws, ``[{"weight": w, "randomization": ranges}, ...]``
            (:func:`jerkadm_env.tasks.task.check_mixture`): each episode first takes one
            component (probability w over the weights' sum, from the env's generator), whose
            ranges then replace those of ``randomization`` for that episode (e.g. more episodes
            on slow servos and stiff poles). None: every episode draws from ``randomization``.
        decision_delay: ticks into each window at which the step's parameters take
            effect, 0 <= decision_delay < ticks_per_step (default: ``DEFAULT_DECISION_DELAY``,
            or the window's last tick for a shorter window).
        observe_plant: append to the observation what ``jerkadm identify`` estimates of the
            robot (:data:`PLANT_OBSERVATION`: log of the servo bandwidth over 25 Hz and of the
            Coulomb friction scale), each with an identification's error
            (:data:`PLANT_ESTIMATE_SIGMA`, drawn per episode from a generator of its own, so the
            episode itself is the one without it). Not with ``preference``; ``jerkadm deploy
            --plant-config`` feeds the identified values (:func:`plant_observation`).
        record_trace: keep the episode's per-tick log for :meth:`episode_trace`.
        compiled: run the control windows compiled (default) or, False, through the
            reference tick over the plant protocol (the path a robot deployment takes).
        render_mode: None, "rgb_array" or "human".
        width, height: rgb_array size in pixels.
    """

    #: The limiter decided last, in force or pending this step (a DeferredLimiter set here is made on first read).
    limiter = LimiterSlot()

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 10}

    def __init__(
        self,
        scenario: str = "pole_contact",
        *,
        ticks_per_step: int = DEFAULT_TICKS_PER_STEP,
        per_joint: bool = False,
        variant: Variant | str = Variant.PROPOSED,
        randomize: bool = True,
        vibration_weight: float = 1.0,
        responsiveness_weight: float = 1.0,
        preference: float | str | None = None,
        stop_penalty: float = DEFAULT_STOP_PENALTY,
        max_param_rate: float | None = None,
        vibration_window: float = DEFAULT_VIBRATION_WINDOW,
        vibration_cutoff_hz: float = DEFAULT_REWARD_VIBRATION_CUTOFF_HZ,
        episode_seconds: float | None = None,
        overrides: dict[str, Any] | None = None,
        deadtime: float | None = None,
        randomization: dict[str, Any] | None = None,
        randomization_mix: list[dict[str, Any]] | None = None,
        decision_delay: int | None = None,
        observe_plant: bool = False,
        record_trace: bool = False,
        compiled: bool = True,
        render_mode: str | None = None,
        width: int = 480,
        height: int = 360,
    ) -> None:
        if scenario not in (*SCENARIOS, "mixed"):
            raise ValueError(f"scenario must be one of {(*SCENARIOS, 'mixed')}, got {scenario!r}")
        if int(ticks_per_step) != ticks_per_step or ticks_per_step < 1:
            raise ValueError(f"ticks_per_step must be a positive integer, got {ticks_per_step!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']}, got {render_mode!r}")
        if max_param_rate is not None and not (math.isfinite(max_param_rate) and max_param_rate > 0):
            raise ValueError(f"max_param_rate must be positive, got {max_param_rate!r}")
        if decision_delay is None:
            decision_delay = default_decision_delay(ticks_per_step)
        if (
            isinstance(decision_delay, bool)
            or int(decision_delay) != decision_delay
            or not (0 <= decision_delay < ticks_per_step)
        ):
            raise ValueError(
                f"decision_delay must be an integer number of ticks in [0, ticks_per_step = {ticks_per_step}), "
                f"got {decision_delay!r}"
            )
        self.decision_delay = int(decision_delay)
        self.observe_plant = bool(observe_plant)
        if self.observe_plant and preference is not None:
            raise ValueError(
                "observe_plant does not go with a preference yet (w must stay the observation's last entry)"
            )
        self.randomization = check_ranges(randomization)
        self.randomization_mix = check_mixture(randomization_mix)
        self.scenario = scenario
        self.ticks_per_step = int(ticks_per_step)
        self.control_period = CONTROL_PERIOD  # s; replaced by the plant's own when the first one exists
        self.dt = self.ticks_per_step * self.control_period  # s per env step
        self.metadata = {**self.metadata, "render_fps": int(round(1.0 / self.dt))}
        self.per_joint = bool(per_joint)
        self.variant = Variant(variant)
        self.randomize = bool(randomize)
        # the episode's reward weights, period and w, for the native vector env's compiled windows (N_ROW)
        self._episode_row = np.full(N_ROW, np.nan)
        self.reward_weights = {"vibration": float(vibration_weight), "responsiveness": float(responsiveness_weight)}
        self.preference = check_preference(preference)
        # this episode's w (a random preference draws it at each reset)
        self._w: float | None = None
        if self.preference is not None:
            self._take_preference(0.5 if self.preference == PREFERENCE_RANDOM else self.preference)  # type: ignore[arg-type]
        self.stop_penalty = float(stop_penalty)
        self.max_param_rate = max_param_rate
        self.vibration_cutoff_hz = float(vibration_cutoff_hz)
        self._vibration_window = float(vibration_window)
        self.episode_seconds = float(episode_seconds or EPISODE_SECONDS[scenario])
        self.overrides = dict(overrides or {})
        if deadtime is not None:
            self.overrides["deadtime"] = float(deadtime)
        self.render_mode = render_mode
        self.width, self.height = int(width), int(height)
        self.record_trace = bool(record_trace)
        self.compiled = bool(compiled)  # False: the reference tick (Experiment(compiled=False)), as on a robot
        self._logs: list = []

        groups = N_JOINTS if self.per_joint else 1
        self.action_space = spaces.Box(-1.0, 1.0, (5 * groups,), dtype=np.float32)
        self.obs_layout = observation_layout(self.per_joint, self.preference, self.decision_delay, self.observe_plant)
        obs_dim = self.obs_layout["size"]
        self.observation_space = spaces.Box(-OBS_CLIP, OBS_CLIP, (obs_dim,), dtype=np.float32)

        base = experiment_config(SCENARIOS.get(scenario, "exp2"), **self.overrides)
        self._set_safety_limits(base)
        self._exp: Experiment | None = None
        self._renderer = None
        self._viewer = None
        self._u = np.zeros(5 * groups)
        self._pending: LimiterParams | None = None  # the step's decision, applied decision_delay ticks in
        self._pending_rows: np.ndarray | None = None  # its coefficient rows, where decoded in a batch
        self._batch_src: tuple | None = None  # the Experiment.batch_item that _batch_full extends
        self._batch_full: tuple = ()
        # the plant estimates' observation tail (observe_plant; float32, clipped), for the compiled windows too
        self._tail = np.zeros(len(PLANT_OBSERVATION) if self.observe_plant else 0, dtype=np.float32)
        self._table1_limiter: tuple | None = None  # ((codec key, joints), Table 1's LimiterParams)
        self._ideal_key: tuple | None = None  # (M, B, K, T, joints) of the ideal admittance made last
        # Build a first experiment so that ``model`` exists before reset,
        # as in Gymnasium's MuJoCo envs.
        self._start(self._draw_config(np.random.default_rng(0)), seed=0)
        self._set_table1()

    @property
    def V(self) -> float:
        """The velocity limit of the episode's configuration, rad/s (the limiter's V)."""
        return self._V

    @property
    def A(self) -> float:
        """The acceleration limit of the episode's configuration, rad/s^2 (the limiter's A)."""
        return self._A

    @property
    def u(self) -> np.ndarray:
        """The limiter parameters in force (or pending this step), in [0, 1] units (a copy)."""
        return self._u.copy()

    @property
    def episode_preference(self) -> float | None:
        """This episode's trade-off w in [0, 1] (the observation's last entry), None without ``preference``."""
        return self._w

    @property
    def experiment(self) -> Experiment:
        """The episode's :class:`~jerkadm_env.tasks.experiment.Experiment` (task, plant and loop)."""
        if self._exp is None:  # only while __init__ runs
            raise RuntimeError("the env has no experiment yet")
        return self._exp

    @property
    def reward_weights(self) -> dict[str, float]:
        """The reward's weights, {"vibration": w_v, "responsiveness": w_r} (dimensionless).

        A copy: editing it changes nothing; assign a new dict, or call :meth:`set_reward_weights`
        (which also checks the values). Assigning a dict with other keys raises ValueError.
        """
        return dict(self._reward_weights)

    @reward_weights.setter
    def reward_weights(self, weights: dict[str, float]) -> None:
        if set(weights) != set(REWARD_WEIGHT_KEYS):
            raise ValueError(f"reward_weights needs exactly the keys {REWARD_WEIGHT_KEYS}, got {sorted(weights)}")
        self._reward_weights = {key: float(weights[key]) for key in REWARD_WEIGHT_KEYS}
        self._episode_row[ROW_W_VIBRATION] = self._reward_weights["vibration"]
        self._episode_row[ROW_W_RESPONSIVENESS] = self._reward_weights["responsiveness"]

    def _take_preference(self, w: float) -> None:
        """The episode's trade-off w in [0, 1]: the reward weighs vibration by w and responsiveness by 1 - w."""
        self._w = w
        self.reward_weights = {"vibration": w, "responsiveness": 1.0 - w}
        self._episode_row[ROW_PREFERENCE] = w

    def set_reward_weights(self, vibration: float, responsiveness: float) -> None:
        """Weigh the reward's vibration and responsiveness terms anew, from the next step on.

        For training that moves the trade-off as it goes (:mod:`agents.training.constraint`); the
        observation, and the w it carries, stay as they are. Both weights are dimensionless.

        Raises:
            ValueError: a weight that is not a finite number >= 0, or a ``preference="random"`` env
                (each reset draws its weights from w).
        """
        if self.preference == PREFERENCE_RANDOM:
            raise ValueError("set_reward_weights: a preference='random' env draws its weights from w at each reset")
        weights = {"vibration": vibration, "responsiveness": responsiveness}
        for name, value in weights.items():
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)) or not 0 <= value < math.inf:
                raise ValueError(f"set_reward_weights: {name} must be a finite number >= 0, got {value!r}")
        self.reward_weights = {k: float(v) for k, v in weights.items()}

    # ------------------------------------------------------------ mapping
    def action_to_params(self, action: np.ndarray) -> LimiterParams:
        """Map an action (clipped to [-1, 1]) to limiter parameters (:class:`ActionCodec`).

        Returns scalars (or per-joint arrays of shape (6,) with ``per_joint``)
        that satisfy J_y <= J and condition (28) for T = 2 ms.
        """
        return self.codec.to_params(action)

    def params_to_action(self, limiter: LimiterParams) -> np.ndarray:
        """The action that :meth:`action_to_params` maps to ``limiter`` (float32).

        Raises:
            ValueError: if a parameter lies outside the action's ranges.
        """
        return self.codec.to_action(limiter)

    def _check_action(self, action: np.ndarray) -> np.ndarray:
        return self.codec.check(action)

    # ------------------------------------------------------------ episodes
    #: The randomised families (:data:`jerkadm_env.tasks.task.RANDOMIZATION`).
    RANDOMIZATION = RANDOMIZATION

    def _draw_config(self, rng: np.random.Generator) -> ExperimentConfig:
        scenario = self.scenario
        if scenario == "mixed":
            scenario = list(SCENARIOS)[int(rng.integers(len(SCENARIOS)))]
        ranges = self.randomization
        if self.randomization_mix and self.randomize:  # the component drawn first; no draw without a mixture
            ranges = {**ranges, **pick_component(self.randomization_mix, rng)}
        return draw_config(
            SCENARIOS[scenario],
            rng,
            randomize=self.randomize,
            ranges=ranges,
            **{"duration": self.episode_seconds, **self.overrides},
        )

    def _set_safety_limits(self, cfg: ExperimentConfig) -> None:
        """Take V (rad/s) and A (rad/s^2) from the configuration.

        The codec checks that the action ranges can keep (28) for that A.
        """
        key = (N_JOINTS if self.per_joint else 1, float(cfg.V), float(cfg.A), float(self.control_period))
        if getattr(self, "_codec_key", None) != key:  # a new codec (and its Table 1 point) only when these change
            self.codec = ActionCodec(*key)
            self._codec_key = key
            self._u_table1 = (self.codec.to_action(LimiterParams.table1()).astype(np.float64) + 1.0) / 2.0
        self._V, self._A = float(cfg.V), float(cfg.A)

    def _start(self, cfg: ExperimentConfig, seed: int) -> None:
        if self.observe_plant:  # the estimates from a generator of their own: the episode is the same without them
            rng = np.random.default_rng([int(seed), PLANT_ESTIMATE_STREAM])
            true = plant_observation({name: getattr(cfg, name) for name in PLANT_OBSERVATION})
            sigma = np.array([PLANT_ESTIMATE_SIGMA[name] for name in PLANT_OBSERVATION])
            self._tail[:] = np.clip(true + sigma * rng.standard_normal(len(PLANT_OBSERVATION)), -OBS_CLIP, OBS_CLIP)
        previous = self._exp.plant if self._exp is not None else None
        noise_rng = self._exp.estimator.rng if self._exp is not None else None  # reseeded: the same object
        self._exp = Experiment(
            cfg, self.variant, seed=seed, plant=previous, compiled=self.compiled, noise_rng=noise_rng
        )
        # rates, derived once per episode from the plant: T, the env step and the episode length
        self.control_period = T = self.experiment.plant.control_period
        self._episode_row[ROW_PERIOD] = T
        self.dt = self.ticks_per_step * T
        self._vib_ticks = max(int(round(self._vibration_window / T)), self.ticks_per_step)
        self.max_episode_steps = math.ceil(self.experiment.ticks / self.ticks_per_step)
        self._set_safety_limits(cfg)
        self.model = self.experiment.plant.model
        self.data = self.experiment.plant.data
        n_c = len(cfg.joints)
        self._joints = np.asarray(cfg.joints, dtype=np.intp)
        self._mask = np.zeros(N_JOINTS)
        self._mask[self._joints] = 1.0
        key = (cfg.M, cfg.B, cfg.K, T, n_c)  # the ideal admittance's: the same from episode to episode
        if not _hashable(key) or key != self._ideal_key:
            self._ideal = IdealAdmittance(cfg.admittance(), T, n_dof=n_c)
            self._ideal_c = self._ideal.coefficients  # read only, by measure_window
            self._ideal_key = key if _hashable(key) else None
        self._logs = []
        # what measure_window keeps and fills: the trailing vibration history, the ideal proxy's
        # recursion, the state before the window, the features and the metrics
        self._hist = (np.zeros((self._vib_ticks, n_c)), np.zeros((self._vib_ticks, n_c)), np.zeros(1, dtype=np.int64))
        self._before = np.zeros((4, n_c))
        self._feats = np.zeros((n_c, N_FEATURES))
        self._metrics = np.zeros(len(METRIC_ROWS))
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._viewer is not None:  # it shows the previous episode's model
            self._viewer.close()
            self._viewer = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start a new episode: draw its configuration, set up the experiment, restore Table 1's limiter.

        The scenario's experiment (for ``"mixed"``, one drawn at random) is drawn with the env's
        randomisation, the plant is reused where it can be, the parameters start at Table 1's,
        and with ``preference="random"`` a new w is drawn uniformly from [0, 1].

        Args:
            seed: seeds the env's generator (Gymnasium's convention); None keeps its stream.
            options: unused.

        Returns:
            The first observation (no features yet: zeros) and the info, with zero reward terms.

        Raises:
            RenderUnavailable: ``render_mode="human"`` without a display MuJoCo's viewer can use.
        """
        if self.render_mode == "human":
            check_human_display()  # raises where MuJoCo's viewer would end the process
        super().reset(seed=seed)
        cfg = self._draw_config(self.np_random)
        self._start(cfg, seed=int(self.np_random.integers(2**31 - 1)))
        self._set_table1()  # every episode starts with Table 1
        if self.preference == PREFERENCE_RANDOM:  # drawn last: the episode itself is the one without preference
            self._take_preference(float(self.np_random.uniform(0.0, 1.0)))
        obs = self._observation(None)
        info = self._info(terms={"vibration": 0.0, "responsiveness": 0.0, "stop": 0.0}, reason="", metrics=None)
        return obs, info

    def _set_table1(self) -> None:
        """Table 1's limiter in force (the start of every episode), decoded once per codec and joints."""
        self._u = self._u_table1.copy()
        key = (self._codec_key, self.experiment.cfg.joints)
        if self._table1_limiter is None or self._table1_limiter[0] != key:
            self._table1_limiter = (key, self.codec.decode_u(self._u_table1, key[1]))
        lim = self._table1_limiter[1]  # frozen; shared by the episodes that start with it
        self.experiment.controller.set_limiter(lim)
        self.limiter = lim

    def step(self, action):
        """Apply ``action`` and run one window of ``ticks_per_step`` control ticks.

        :meth:`begin_step`, :meth:`run_window`, :meth:`measure_window` and :meth:`finish_window`
        in turn (and :meth:`render` in ``"human"`` mode). The new parameters take effect
        ``decision_delay`` ticks into the window.

        Returns:
            (observation, reward, terminated, truncated, info): terminated when the robot stops
            (protective stop or divergence, charged ``stop_penalty`` per step left), truncated at
            the episode's end.
        """
        self.begin_step(action)
        out = self.run_step()
        if self.render_mode == "human":
            self.render()
        return out

    def begin_step(self, action, decided: tuple | None = None) -> None:
        """Take the action (it applies ``decision_delay`` ticks into the window).

        Also notes what the window's metrics need from before it. :meth:`step` is this,
        :meth:`run_window`, :meth:`measure_window` and :meth:`finish_window`; the native vector
        env calls them in turn (the middle two on its threads). ``decided``: the parameters in
        [0, 1] units, the limiter of ``action`` and its coefficient rows (or None), where the
        native vector env has decoded a batch at once.
        """
        if decided is None:
            u = next_u(self.codec, action, self._u, self.max_param_rate)
            pending = self.codec.decode_u(u, self.experiment.cfg.joints) if self.variant != "linear" else None
            self._take_decision(u, pending, None)
        else:
            u, deferred, rows = decided
            self._take_decision(u, resolved(deferred), rows)
        exp = self.experiment
        before = self._before  # q (rad) and v (rad/s) of the controller, p_{d,k-1}, p_{d,k-2} (rad)
        before[0], before[1] = exp.controller.state_view()[:2]  # copied: the step overwrites the state
        # p_{d,k-1}, p_{d,k-2} before the window (the run starts at rest on pd_at(0))
        if exp.k >= 2:
            before[3], before[2] = exp.task.pd(exp.k - 2, 2)
        else:
            before[2] = exp.pd_at(max(exp.k - 1, 0))
            before[3] = exp.pd_at(max(exp.k - 2, 0))

    def batch_begin(self, decided: tuple) -> tuple[int, int, int] | None:
        """Take the step's decision for a window of :func:`.measure.batch_window` (the native vector env).

        ``decided``: (u, limiter, coefficient rows) as :meth:`begin_step` takes it; the rows must be
        (8, 1) (None: this path is not taken). Returns the window's plan (first tick, ticks, switch
        tick; :meth:`Experiment.batch_plan`), or None where the window needs the
        separate calls (a world event or hand motion inside it, a stopped run, a kept trace):
        nothing is taken then, and :meth:`begin_step` and :meth:`run_step` step it. After the
        call, :meth:`batch_stop` where the window stopped; nothing where it ran to its end.
        """
        u, pending, rows = decided
        if self.record_trace or (pending is not None and rows is None):
            return None
        plan = self._exp.batch_plan(self.ticks_per_step, self.decision_delay, pending)  # type: ignore[union-attr]
        if plan is None:
            return None
        self._take_decision(u, pending, rows)
        return plan

    def _take_decision(self, u: np.ndarray, pending: Any, rows: np.ndarray | None) -> None:
        """The step's parameters ``u`` ([0, 1] units), its limiter (None: the linear variant) and rows."""
        self._u, self._pending, self._pending_rows = u, pending, rows
        if pending is not None:
            self.limiter = pending

    def batch_stop(self, ran: int, code: int, switched: bool, measured: bool, obs: np.ndarray):
        """The step's result where :func:`.measure.batch_window` ran this robot's window and it stopped.

        ``ran`` ticks with status ``code`` (not OK), ``switched``: the decision took effect;
        ``measured``: the call measured it; ``obs``: the observation it wrote. A window that ran to
        its end needs nothing here: the call wrote its clock, counters, reward and truncation.

        Returns:
            :meth:`finish_window`'s (observation, reward, terminated, truncated, info row).
        """
        exp = self.experiment
        exp.end_batch_stop(code, switched)
        buffer = exp.log_buffer
        assert buffer is not None  # batch_plan made it
        log = LoopLog(buffer, ran, exp.loop.stop_reason, exp.loop.status)
        return self.finish_window(log, measured, info_as_row=True, obs=obs)

    def batch_item(self) -> tuple:
        """This robot's entry of :func:`.measure.batch_window`'s ``items``, for the plan :meth:`batch_begin` made.

        :meth:`Experiment.batch_item`, the measurement's arguments (:meth:`_measure_args`), the
        observation's length without its plant tail, the episode's row (reward weights, period, w:
        ``measure.ROW_*``, kept current in place) and the plant tail. The same tuple while the
        episode and its log last.
        """
        item = self.experiment.batch_item()
        if self._batch_src is not item:
            extra = (self._measure_args(), self._obs_features_size, self._episode_row, self._tail)
            self._batch_src, self._batch_full = item, item + extra
        return self._batch_full

    def run_window(self):
        """Run the step's window of ``ticks_per_step`` ticks and return its log (a LoopLog).

        The action's parameters are in force from tick ``decision_delay`` on.
        """
        return self.experiment.run(
            self.ticks_per_step,
            self._pending,
            self.decision_delay,
            self._pending_rows,
            reuse_log=not self.record_trace,  # the log lives until the step's measurement
        )

    def run_step(self, info_as_row: bool = False):
        """The step after :meth:`begin_step`: its window, measurement and result.

        Where the window is one compiled segment (no world event inside it, no trace kept) the
        window, its measurement and the observation are one compiled call that holds no GIL
        (:func:`.measure.env_window`); otherwise :meth:`run_window`, :meth:`measure_window` and
        :meth:`finish_window` in turn. Both give the same numbers. ``info_as_row``: as in
        :meth:`finish_window`.
        """
        exp = self.experiment
        call = None
        if not self.record_trace:
            call = exp.window_call(self.ticks_per_step, self._pending, self.decision_delay, self._pending_rows)
        if call is None:
            log = self.run_window()
            return self.finish_window(log, self.measure_window(log), info_as_row=info_as_row)
        obs, obs_args = self._observation_args()
        ran, code, measured = env_window(*(*call, self._measure_args(), obs_args))
        self._plant_tail(obs)
        return self.finish_window(exp.end_window(ran, code), measured, info_as_row=info_as_row, obs=obs)

    def _measure_args(self) -> tuple:
        """:func:`.measure.measure_window`'s arguments after ``joints``.

        V (rad/s), A (rad/s^2), T (s), the trailing vibration history, the cutoff (Hz), the ideal
        admittance's recursion, the state before the window and the arrays it fills (features, metrics).
        """
        hist_tau, hist_acc, hist_len = self._hist
        return (
            self._V,
            self._A,
            self.control_period,
            hist_tau,
            hist_acc,
            hist_len,
            float(self.vibration_cutoff_hz),
            self._ideal_c,
            self._before,
            self._feats,
            self._metrics,
        )

    def measure_window(self, log) -> bool:
        """Measure the window ``log`` (a LoopLog) in one compiled call that holds no GIL.

        (:func:`.measure.measure_window`: its features, the vibration band over the trailing
        ``vibration_window``, the ideal admittance's response); the native vector env calls it on
        its threads. False for a window under 2 ticks (nothing measured).
        """
        if self.record_trace:
            self._logs.append(log)
        if log.ticks < 2:
            return False
        a = log.arrays
        measure_window(
            log.ticks,
            a["tau_motor"],
            a["v_cmd"],
            a["a_cmd"],
            a["j_cmd"],
            a["qd"],
            a["bound"],
            a["f"],
            a["q"],
            a["pd"],
            self._joints,
            *self._measure_args(),
        )
        return True

    def finish_window(self, log, measured: bool, info_as_row: bool = False, obs: np.ndarray | None = None):
        """The step's result once :meth:`measure_window` has measured the window (``measured``).

        With ``info_as_row`` the info is its values in :attr:`info_keys` order (a tuple), for the
        native vector env, which batches them without a dict per robot. ``obs``: the observation,
        where :func:`.measure.env_window` has made it already.
        """
        exp = self.experiment
        if measured:
            metrics = dict(zip(METRIC_ROWS, self._metrics.tolist(), strict=True))
        else:
            metrics = dict.fromkeys(METRIC_ROWS, 0.0)
        terms = {"vibration": metrics["vibration"], "responsiveness": metrics["responsiveness"], "stop": 0.0}
        reason = log.stop_reason or ""
        terminated = log.status != Status.OK
        if terminated:
            # a stop costs stop_penalty for this step and each one the episode had left
            window_end = exp.k - log.ticks + self.ticks_per_step  # where this step would have ended
            steps_left = math.ceil(max(exp.ticks - window_end, 0) / self.ticks_per_step)
            terms["stop"] = -self.stop_penalty * (1 + steps_left)
        truncated = (not terminated) and exp.k >= exp.ticks
        weights = self._reward_weights
        reward = sum(weights[k] * terms[k] for k in weights) + terms["stop"]
        if obs is None:
            obs = self._observation(self._feats if measured else None)
        info = self._info(terms, reason, metrics, log.status, as_row=info_as_row)
        return obs, float(reward), terminated, truncated, info

    def _observation(self, feats: np.ndarray | None) -> np.ndarray:
        """The observation of the features ``feats`` (None before the first window), float32.

        Features of the controlled joints (c, N_FEATURES) into the 6-joint layout, the joint mask, the
        parameters: :func:`observation_vector`, compiled.
        """
        obs, obs_args = self._observation_args()
        observation_into(self._feats if feats is None else feats, feats is not None, self._joints, *obs_args)
        self._plant_tail(obs)
        return obs

    def _observation_args(self) -> tuple[np.ndarray, tuple]:
        """A new observation (float32) and :func:`.measure.observation_into`'s arguments after ``joints``.

        (u, w (NaN without a preference), the clip, the observation without its plant tail).
        """
        obs = np.empty(self.obs_layout["size"], dtype=np.float32)
        w = math.nan if self._w is None else float(self._w)
        return obs, (self._u, w, OBS_CLIP, obs[: self._obs_features_size])

    @property
    def _obs_features_size(self) -> int:
        """The observation's size without its plant tail (what :func:`.measure.observation_into` writes)."""
        return self.obs_layout["size"] - (len(PLANT_OBSERVATION) if self.observe_plant else 0)

    def _plant_tail(self, obs: np.ndarray) -> None:
        """Write the plant estimates (``observe_plant``), clipped, into the observation's tail."""
        if self.observe_plant:
            obs[-len(PLANT_OBSERVATION) :] = self._tail

    def _info(
        self,
        terms: dict[str, float],
        reason: str,
        metrics: dict | None,
        status: Status = Status.OK,
        as_row: bool = False,
    ) -> Any:
        """The step's info: a dict, or with ``as_row`` its values in :attr:`info_keys` order (a tuple)."""
        row = self._info_row(terms, reason, metrics, status)
        return row if as_row else dict(zip(self.info_keys, row, strict=True))

    @property
    def info_keys(self) -> tuple[str, ...]:
        """The keys of every info this env returns, in order (``preference`` only with a preference)."""
        return INFO_KEYS + (("preference",) if self._w is not None else ())

    def _info_row(self, terms: dict[str, float], reason: str, metrics: dict | None, status: Status) -> tuple:
        """The info's values in :attr:`info_keys` order (the native vector env batches them as they are)."""
        m = metrics or {}
        exp = self.experiment
        row = (
            float(terms["vibration"]),
            float(terms["responsiveness"]),
            float(terms["stop"]),
            float(m.get("vib_tau_Nm", 0.0)),
            float(m.get("vib_acc_rad_s2", 0.0)),
            float(m.get("resp_err_rad", 0.0)),
            bool(exp.contact[exp.k - 1]) if exp.k > 0 else False,
            exp.cfg.name,
            float(exp.k * self.control_period),
            reason,
            int(status),
            *self.limiter_means(),
        )
        return row + (float(self._w),) if self._w is not None else row

    def limiter_means(self) -> tuple[float, float, float, float, float]:
        """J, Jy, Js (rad/s^3), P (s) and H (1/s) of the limiter decided last, each the mean over the joints."""
        lim = self.limiter
        return _mean(lim.J), _mean(lim.Jy), _mean(lim.Js), _mean(lim.P), _mean(lim.H)

    def episode_trace(self):
        """The episode so far as a :class:`jerkadm_env.tasks.experiment.Trace` (needs ``record_trace=True``)."""
        if not self.record_trace:
            raise RuntimeError("construct the env with record_trace=True to keep the episode's log")
        from ..loop.admittance_loop import LoopLog

        logs = self._logs
        ticks = sum(lg.ticks for lg in logs)
        arrays = (
            {key: np.concatenate([lg.arrays[key][: lg.ticks] for lg in logs]) for key in logs[0].arrays} if logs else {}
        )
        stop = logs[-1].stop_reason if logs else None
        return self.experiment.trace(LoopLog(arrays, ticks, stop)) if logs else None

    # ------------------------------------------------------------ rendering
    def render(self):
        """Render the robot as ``render_mode`` asks.

        ``"rgb_array"``: the frame, an (height, width, 3) uint8 array from an offscreen renderer
        (made at the first call); ``"human"``: syncs MuJoCo's passive viewer (opened at the first
        call) and returns None; no render mode: None.

        Raises:
            RenderUnavailable: MuJoCo cannot render offscreen with this ``MUJOCO_GL``, or no display for the viewer.
        """
        if self.render_mode == "rgb_array":
            import mujoco

            if self._renderer is None:
                check_offscreen_gl()
                self._renderer = mujoco.Renderer(self.model, self.height, self.width)
            self._renderer.update_scene(self.data)
            return self._renderer.render()
        if self.render_mode == "human":
            import mujoco.viewer

            if self._viewer is None:
                check_human_display()
                self._viewer = mujoco.viewer.launch_passive(self.model, self.data)
            self._viewer.sync()
        return None

    def close(self) -> None:
        """Close the offscreen renderer and the viewer, if either is open."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None
