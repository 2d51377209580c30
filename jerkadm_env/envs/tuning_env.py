"""Gymnasium environment: a policy tunes the jerk limiter while the robot works.

Thin by design (ARCHITECTURE.md): the env maps actions to limiter parameters,
runs the admittance loop of :mod:`jerkadm_env.loop` on the MuJoCo UR3e of
:mod:`jerkadm_env.robot` through the experiments of
:mod:`jerkadm_env.scenarios`, and turns each window's log into an observation
and named reward terms with the pure functions of :mod:`jerkadm_env.metrics`.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ..controller import IdealAdmittance, LimiterParams
from ..metrics import band_rms, spectral_centroid
from ..robot import CONTROL_PERIOD, N_JOINTS
from ..scenarios import Experiment, ExperimentConfig, experiment_config
from .rendering import check_human_display, check_offscreen_gl

__all__ = ["JerkAdmittanceTuningEnv", "SCENARIOS", "EVAL_SEEDS", "VALIDATION_SEEDS", "TRAIN_SEED_LIMIT"]

#: Env scenario -> paper experiment.
SCENARIOS = {"hand_guide": "exp1", "pole_contact": "exp2", "circle6d": "exp3"}
#: Episode length (s) of each scenario; the registered TimeLimit is this / dt.
EPISODE_SECONDS = {"hand_guide": 9.0, "pole_contact": 4.0, "circle6d": 9.0, "mixed": 9.0}

#: Held-out evaluation seeds. Training runs seed their environments with
#: seeds below ``TRAIN_SEED_LIMIT``, so no evaluation episode is ever trained on.
TRAIN_SEED_LIMIT = 1_000_000
EVAL_SEEDS = tuple(range(TRAIN_SEED_LIMIT, TRAIN_SEED_LIMIT + 20))
#: Held out from training too, but not the test set: for choosing checkpoints
#: during training (EvalCallback), so that the reported EVAL_SEEDS stay unseen.
VALIDATION_SEEDS = tuple(range(TRAIN_SEED_LIMIT + 1000, TRAIN_SEED_LIMIT + 1020))

# --- action ranges (physical units) ------------------------------------------
J_MIN, J_MAX = 30.0, 3000.0  # rad/s^3
JS_MIN, JS_MAX = 10.0, 10000.0  # rad/s^3
JY_RATIO_MIN = 0.01  # Jy / J at the bottom of its range
P_MAX = 0.25  # s; >= A/J_MIN - T + margin for A = 5 rad/s^2
H_MAX = 20000.0  # 1/s; >= 1/P at the smallest P
P_MARGIN = 1e-4  # s, P >= A/J - T + P_MARGIN keeps (28) strict

# --- normalisation of observation and reward ---------------------------------
TAU_SCALE = 10.0  # Nm
TAU_VIB_SCALE = 1.0  # Nm of band RMS
ACC_VIB_SCALE = 1.0  # rad/s^2 of band RMS
RESP_SCALE = 0.01  # rad of RMS tracking error against the ideal proxy
NYQUIST_HZ = 0.5 / CONTROL_PERIOD
OBS_CLIP = 10.0
N_FEATURES = 13  # per joint, see _features

DEFAULT_TICKS_PER_STEP = 50  # 0.1 s
#: Reward lost per env step that a protective stop or divergence cuts off
#: (larger than any step's vibration + responsiveness cost in the paper's
#: settings), so that ending an episode early never pays.
DEFAULT_STOP_PENALTY = 5.0
#: The vibration term looks at the last 0.5 s above 2 Hz: the chatter of
#: Figs. 8 and 10 (tens of Hz) and the bouncing of Fig. 9 (a few Hz) count,
#: the hand's and the desired position's motion (below 1 Hz) does not.
DEFAULT_VIBRATION_WINDOW = 0.5  # s
DEFAULT_VIBRATION_CUTOFF_HZ = 2.0  # Hz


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
    as u in [-1, 1] (5, or 30 with ``per_joint``). Nothing here is simulator
    ground truth: no contact flags, no hand force.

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
    The registered ids set the episode length with a TimeLimit; the
    experiment also ends (``truncated``) when its scripted duration is over.
    Evaluation uses ``EVAL_SEEDS``; train with seeds below
    ``TRAIN_SEED_LIMIT``.

    Args:
        scenario: "hand_guide" (Exp I), "pole_contact" (Exp II), "circle6d"
            (Exp III) or "mixed" (one of them per episode).
        ticks_per_step: control ticks per env step.
        per_joint: one parameter group per joint.
        variant: controller variant; "linear" ignores the action (plain
            admittance) and "simple" ignores J_y, J_s and H (cN).
        randomize: draw the scenario's parameters at every reset.
        vibration_weight, responsiveness_weight: reward weights.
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
        record_trace: keep the episode's per-tick log for :meth:`episode_trace`.
        render_mode: None, "rgb_array" or "human".
        width, height: rgb_array size in pixels.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 10}

    def __init__(
        self,
        scenario: str = "pole_contact",
        *,
        ticks_per_step: int = DEFAULT_TICKS_PER_STEP,
        per_joint: bool = False,
        variant: str = "proposed",
        randomize: bool = True,
        vibration_weight: float = 1.0,
        responsiveness_weight: float = 1.0,
        stop_penalty: float = DEFAULT_STOP_PENALTY,
        max_param_rate: float | None = None,
        vibration_window: float = DEFAULT_VIBRATION_WINDOW,
        vibration_cutoff_hz: float = DEFAULT_VIBRATION_CUTOFF_HZ,
        episode_seconds: float | None = None,
        overrides: dict[str, Any] | None = None,
        deadtime: float | None = None,
        record_trace: bool = False,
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
        self.scenario = scenario
        self.ticks_per_step = int(ticks_per_step)
        self.dt = self.ticks_per_step * CONTROL_PERIOD  # s per env step
        self.metadata = {**self.metadata, "render_fps": int(round(1.0 / self.dt))}
        self.per_joint = bool(per_joint)
        self.variant = variant
        self.randomize = bool(randomize)
        self.reward_weights = {"vibration": float(vibration_weight), "responsiveness": float(responsiveness_weight)}
        self.stop_penalty = float(stop_penalty)
        self.max_param_rate = max_param_rate
        self.vibration_cutoff_hz = float(vibration_cutoff_hz)
        self._vib_ticks = max(int(round(vibration_window / CONTROL_PERIOD)), self.ticks_per_step)
        self.episode_seconds = float(episode_seconds or EPISODE_SECONDS[scenario])
        self.overrides = dict(overrides or {})
        if deadtime is not None:
            self.overrides["deadtime"] = float(deadtime)
        self.render_mode = render_mode
        self.width, self.height = int(width), int(height)
        self.record_trace = bool(record_trace)
        self._logs: list = []

        groups = N_JOINTS if self.per_joint else 1
        self.action_space = spaces.Box(-1.0, 1.0, (5 * groups,), dtype=np.float32)
        obs_dim = N_JOINTS * N_FEATURES + N_JOINTS + 5 * groups
        self.observation_space = spaces.Box(-OBS_CLIP, OBS_CLIP, (obs_dim,), dtype=np.float32)

        base = experiment_config(SCENARIOS.get(scenario, "exp2"), **self.overrides)
        self._set_safety_limits(base)
        self._exp: Experiment | None = None
        self._ideal: IdealAdmittance | None = None
        self._renderer = None
        self._viewer = None
        self._u = np.zeros(5 * groups)
        # Build a first experiment so that ``model`` exists before reset,
        # as in Gymnasium's MuJoCo envs.
        self._start(self._draw_config(np.random.default_rng(0)), seed=0)
        self._u = (self.params_to_action(LimiterParams.table1()).astype(np.float64) + 1.0) / 2.0
        self._set_limiter()

    # ------------------------------------------------------------ mapping
    def _a_limit(self, n: int) -> np.ndarray:
        return np.full(n, self._A)

    def action_to_params(self, action: np.ndarray) -> LimiterParams:
        """Map an action (clipped to [-1, 1]) to limiter parameters.

        Returns scalars (or per-joint arrays of shape (6,) with ``per_joint``)
        that satisfy J_y <= J and condition (28) for T = 2 ms.
        """
        a = self._check_action(action)
        groups = a.reshape(-1, 5)
        u = (groups + 1.0) / 2.0
        J = J_MIN * (J_MAX / J_MIN) ** u[:, 0]
        Jy = J * JY_RATIO_MIN ** (1.0 - u[:, 1])
        Js = JS_MIN * (JS_MAX / JS_MIN) ** u[:, 2]
        A = self._a_limit(len(J))
        p_lo = np.maximum(A / J - CONTROL_PERIOD, 0.0) + P_MARGIN
        P = p_lo * (P_MAX / p_lo) ** u[:, 3]
        h_lo = 1.0 / P
        H = h_lo * (H_MAX / h_lo) ** u[:, 4]
        Jy = np.minimum(Jy, J)  # exact at u = 1 despite rounding
        vals = dict(V=self._V, A=self._A, J=J, P=P, H=H, Js=Js, Jy=Jy)
        if not self.per_joint:
            vals = {k: (float(v[0]) if isinstance(v, np.ndarray) else v) for k, v in vals.items()}
        return LimiterParams(**vals)

    def params_to_action(self, limiter: LimiterParams) -> np.ndarray:
        """The action that :meth:`action_to_params` maps to ``limiter`` (float32).

        Raises:
            ValueError: if a parameter lies outside the action's ranges.
        """
        groups = N_JOINTS if self.per_joint else 1
        f = {k: np.broadcast_to(np.asarray(v, dtype=np.float64), (groups,)) for k, v in limiter.as_dict().items()}
        J, Jy, Js, P, H = f["J"], f["Jy"], f["Js"], f["P"], f["H"]
        p_lo = np.maximum(f["A"] / J - CONTROL_PERIOD, 0.0) + P_MARGIN
        u = np.stack(
            [
                np.log(J / J_MIN) / math.log(J_MAX / J_MIN),
                1.0 - np.log(Jy / J) / math.log(JY_RATIO_MIN),
                np.log(Js / JS_MIN) / math.log(JS_MAX / JS_MIN),
                np.log(P / p_lo) / np.log(P_MAX / p_lo),
                np.log(H * P) / np.log(H_MAX * P),
            ],
            axis=1,
        )
        tol = 1e-9
        if np.any(u < -tol) or np.any(u > 1 + tol) or not np.all(np.isfinite(u)):
            raise ValueError(
                "limiter parameters outside the action ranges "
                f"(J {J_MIN}..{J_MAX}, Jy {JY_RATIO_MIN}J..J, Js {JS_MIN}..{JS_MAX}, "
                f"P A/J-T+{P_MARGIN}..{P_MAX}, H 1/P..{H_MAX}): normalised {np.round(u, 4).tolist()}"
            )
        return (2.0 * np.clip(u, 0.0, 1.0) - 1.0).reshape(-1).astype(np.float32)

    def _check_action(self, action: np.ndarray) -> np.ndarray:
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != self.action_space.shape:
            raise ValueError(f"action must have shape {self.action_space.shape}, got {np.shape(action)}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action must be finite, got {action!r}")
        return np.clip(a, -1.0, 1.0)

    # ------------------------------------------------------------ episodes
    RANDOMIZATION = {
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
    }
    DEADTIME_STEP = 0.0005  # s, the physics timestep: deadtimes are multiples of it

    def _draw_config(self, rng: np.random.Generator) -> ExperimentConfig:
        scenario = self.scenario
        if scenario == "mixed":
            scenario = list(SCENARIOS)[int(rng.integers(len(SCENARIOS)))]
        name = SCENARIOS[scenario]
        draws: dict[str, Any] = {}
        if self.randomize:
            for key, (lo, hi) in {**self.RANDOMIZATION["common"], **self.RANDOMIZATION[name]}.items():
                if key == "deadtime":
                    steps = rng.integers(round(lo / self.DEADTIME_STEP), round(hi / self.DEADTIME_STEP) + 1)
                    draws[key] = float(steps) * self.DEADTIME_STEP
                elif key == "pole_stiffness_scale":
                    draws[key] = float(math.exp(rng.uniform(math.log(lo), math.log(hi))))
                else:
                    draws[key] = float(rng.uniform(lo, hi))
        return experiment_config(name, **{**draws, "duration": self.episode_seconds, **self.overrides})

    def _set_safety_limits(self, cfg: ExperimentConfig) -> None:
        """V (rad/s) and A (rad/s^2) come from the configuration; the action ranges need A/J_MIN - T < P_MAX."""
        p_lo = cfg.A / J_MIN - CONTROL_PERIOD + P_MARGIN
        if p_lo >= P_MAX:
            raise ValueError(
                f"A = {cfg.A} rad/s^2 is too large for the action ranges: condition (28) needs "
                f"P >= A/J_MIN - T = {p_lo - P_MARGIN:.4f} s, above P_MAX = {P_MAX} s"
            )
        self._V, self._A = float(cfg.V), float(cfg.A)

    def _start(self, cfg: ExperimentConfig, seed: int) -> None:
        self._set_safety_limits(cfg)
        self._exp = Experiment(cfg, self.variant, seed=seed)
        self.model = self._exp.plant.model
        self.data = self._exp.plant.data
        n_c = len(cfg.joints)
        self._mask = np.zeros(N_JOINTS)
        self._mask[list(cfg.joints)] = 1.0
        self._ideal = IdealAdmittance(cfg.admittance(), CONTROL_PERIOD, n_dof=n_c)
        self._logs = []
        self._tau_hist = np.zeros((0, n_c))
        self._acc_hist = np.zeros((0, n_c))
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._viewer is not None:  # it shows the previous episode's model
            self._viewer.close()
            self._viewer = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if self.render_mode == "human":
            check_human_display()  # raises where MuJoCo's viewer would end the process
        super().reset(seed=seed)
        cfg = self._draw_config(self.np_random)
        self._start(cfg, seed=int(self.np_random.integers(2**31 - 1)))
        self._u = (self.params_to_action(LimiterParams.table1()).astype(np.float64) + 1.0) / 2.0
        self._set_limiter()  # every episode starts with Table 1
        obs = self._observation(None)
        info = self._info(terms={"vibration": 0.0, "responsiveness": 0.0, "stop": 0.0}, reason="", metrics=None)
        return obs, info

    def _set_limiter(self) -> None:
        lim = self.action_to_params(2.0 * self._u - 1.0)
        if self.per_joint:
            j = list(self._exp.cfg.joints)
            lim = LimiterParams(**{k: np.asarray(v)[j] if np.ndim(v) else v for k, v in lim.as_dict().items()})
        self._exp.controller.set_limiter(lim)
        self.limiter = lim

    def step(self, action):
        a = self._check_action(action)
        u = (a + 1.0) / 2.0
        if self.max_param_rate is not None:
            r = self.max_param_rate / 2.0  # in u units; the rate is given in action units
            u = np.clip(u, self._u - r, self._u + r)
        self._u = u
        if self.variant != "linear":
            self._set_limiter()
        exp = self._exp
        q_cmd0, v0, _, _, _ = exp.controller.state_view()  # views of arrays the step replaces
        # p_{d,k-1}, p_{d,k-2} before the window (the run starts at rest on pd_at(0))
        pd_prev = np.asarray(exp.pd_at(max(exp.k - 1, 0)), dtype=np.float64)
        pd_prev2 = np.asarray(exp.pd_at(max(exp.k - 2, 0)), dtype=np.float64)
        log = exp.run(self.ticks_per_step)
        if self.record_trace:
            self._logs.append(log)
        metrics = self._window_metrics(log, q_cmd0, v0, pd_prev, pd_prev2)
        terms = {"vibration": metrics["vibration"], "responsiveness": metrics["responsiveness"], "stop": 0.0}
        reason = log.stop_reason or ""
        terminated = bool(reason)
        if terminated:
            # a stop costs stop_penalty for this step and each one the episode had left
            window_end = exp.k - log.ticks + self.ticks_per_step  # where this step would have ended
            steps_left = math.ceil(max(exp.ticks - window_end, 0) / self.ticks_per_step)
            terms["stop"] = -self.stop_penalty * (1 + steps_left)
        truncated = (not terminated) and exp.k >= exp.ticks
        reward = sum(self.reward_weights[k] * terms[k] for k in self.reward_weights) + terms["stop"]
        obs = self._observation(log)
        info = self._info(terms, reason, metrics)
        if self.render_mode == "human":
            self.render()
        return obs, float(reward), terminated, truncated, info

    # ------------------------------------------------------------ measurement
    def _window_metrics(self, log, q0, v0, pd_prev, pd_prev2) -> dict[str, float]:
        n = log.ticks
        j = list(self._exp.cfg.joints)
        if n < 2:
            return {"vibration": 0.0, "responsiveness": 0.0, "vib_tau_Nm": 0.0, "vib_acc_rad_s2": 0.0, "resp_err_rad": 0.0}
        # vibration over a trailing window, so that low-frequency bouncing counts too
        keep = self._vib_ticks
        self._tau_hist = np.concatenate([self._tau_hist, log.tau_motor[:, j]])[-keep:]
        self._acc_hist = np.concatenate([self._acc_hist, log.a_cmd])[-keep:]
        cut = self.vibration_cutoff_hz
        vib_tau = band_rms(self._tau_hist, CONTROL_PERIOD, cut, detrend="linear")
        vib_acc = band_rms(self._acc_hist, CONTROL_PERIOD, cut, detrend="linear")
        # ideal admittance: (5) without limits or deadtime, the same measured f
        q_ideal = self._ideal.response(log.f, log.pd, q0, v0, pd_prev, pd_prev2)
        err = np.sqrt(np.mean((log.q[:, j] - q_ideal) ** 2, axis=0))
        vib = float(np.mean(vib_tau / TAU_VIB_SCALE + vib_acc / ACC_VIB_SCALE) / 2.0)
        return {
            "vibration": -vib,
            "responsiveness": -float(np.mean(err) / RESP_SCALE),
            "vib_tau_Nm": float(np.mean(vib_tau)),
            "vib_acc_rad_s2": float(np.mean(vib_acc)),
            "resp_err_rad": float(np.mean(err)),
        }

    def _features(self, log) -> np.ndarray:
        """Per-joint window features (6, N_FEATURES); see the class doc."""
        feats = np.zeros((N_JOINTS, N_FEATURES))
        if log is None or log.ticks < 2:
            return feats
        j = list(self._exp.cfg.joints)
        T = CONTROL_PERIOD
        tau = log.tau_motor[:, j]
        bound = np.abs(log.bound.astype(np.int16))
        cols = [
            tau.mean(axis=0) / TAU_SCALE,
            tau.std(axis=0) / TAU_SCALE,
            band_rms(tau, T, detrend="linear") / TAU_VIB_SCALE,
            spectral_centroid(tau, T) / NYQUIST_HZ,
            np.sqrt(np.mean(log.v_cmd**2, axis=0)) / self._V,
            np.sqrt(np.mean(log.a_cmd**2, axis=0)) / self._A,
            band_rms(log.a_cmd, T, detrend="linear") / self._A,
            np.sqrt(np.mean(log.j_cmd**2, axis=0)) / J_MAX,
            np.sqrt(np.mean(log.qd[:, j] ** 2, axis=0)) / self._V,
            np.mean(bound == 1, axis=0),
            np.mean(bound == 2, axis=0),
            np.mean(bound == 3, axis=0),
            log.f.mean(axis=0) / TAU_SCALE,
        ]
        feats[j] = np.stack(cols, axis=1)
        return feats

    def _observation(self, log) -> np.ndarray:
        obs = np.concatenate([self._features(log).ravel(), self._mask, 2.0 * self._u - 1.0])
        return np.clip(np.nan_to_num(obs, nan=0.0, posinf=OBS_CLIP, neginf=-OBS_CLIP), -OBS_CLIP, OBS_CLIP).astype(
            np.float32
        )

    def _info(self, terms: dict[str, float], reason: str, metrics: dict | None) -> dict[str, Any]:
        m = metrics or {}
        exp = self._exp
        return {
            **{f"reward_{k}": float(v) for k, v in terms.items()},
            "vib_tau_Nm": float(m.get("vib_tau_Nm", 0.0)),
            "vib_acc_rad_s2": float(m.get("vib_acc_rad_s2", 0.0)),
            "resp_err_rad": float(m.get("resp_err_rad", 0.0)),
            "contact": bool(exp.contact[exp.k - 1]) if exp.k > 0 else False,
            "experiment": exp.cfg.name,
            "time": float(exp.k * CONTROL_PERIOD),
            "termination_reason": reason,
            "J": float(np.mean(self.limiter.J)),
            "Jy": float(np.mean(self.limiter.Jy)),
            "Js": float(np.mean(self.limiter.Js)),
            "P": float(np.mean(self.limiter.P)),
            "H": float(np.mean(self.limiter.H)),
        }

    def episode_trace(self):
        """The episode so far as a :class:`jerkadm_env.scenarios.Trace` (needs ``record_trace=True``)."""
        if not self.record_trace:
            raise RuntimeError("construct the env with record_trace=True to keep the episode's log")
        from ..loop import LoopLog

        logs = self._logs
        ticks = sum(lg.ticks for lg in logs)
        arrays = {key: np.concatenate([lg.arrays[key][: lg.ticks] for lg in logs]) for key in logs[0].arrays} if logs else {}
        stop = logs[-1].stop_reason if logs else None
        return self._exp.trace(LoopLog(arrays, ticks, stop)) if logs else None

    # ------------------------------------------------------------ rendering
    def render(self):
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
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None
