"""The policy in the loop (:class:`Tuner`) and the warm-up of the 500 Hz thread's compiled paths.

The tuner is made from a run or a parameter file (:func:`make_tuner`) and started in its own process
over the shared log (:func:`start_tuner`); the warm-up is :func:`warm_up`. Units: rad, rad/s, Nm, s.
"""

from __future__ import annotations

import dataclasses
import gc
import time
from typing import Any

import numpy as np

from jerkadm_env.control.admittance import JerkLimitedAdmittance
from jerkadm_env.envs.measure import window_features
from jerkadm_env.envs.tuning_env import (
    limiter_from_u,
    next_u,
    observation_vector,
    plant_observation,
    window_inputs,
)
from jerkadm_env.loop.admittance_loop import LOG_FIELDS, LoopLog
from jerkadm_env.robots.sensing import ForceEstimator
from jerkadm_env.robots.ur3e import N_JOINTS

from ..training.config import TORCH_THREADS
from .config import WARM_UP_STEPS, DeployConfig

__all__ = ["Tuner", "warm_up", "StartedTuner", "new_log", "start_tuner", "DEFAULT_ENV_ID", "make_tuner", "trained_on"]


class Tuner:
    """The policy in the loop, as the env runs it: observation, normalisation, action, limiter.

    Args:
        policy: anything with SB3's ``predict(obs, deterministic=True)``
            (:class:`agents.evaluation.evaluate.TrainedPolicy` normalises inside).
        env: the policy's env (unwrapped :class:`JerkAdmittanceTuningEnv`),
            for its codec, per_joint, variant, ticks_per_step, max_param_rate,
            admittance and limits; it is not stepped.
        joints: the deployment's controlled joints.
    """

    def __init__(self, policy, env, joints, plant: dict[str, float] | None = None) -> None:
        # a plant-aware tuner (observe_plant) sees the robot's identified values, as in training
        self.plant_obs: np.ndarray | None = None
        if getattr(env, "observe_plant", False):
            if plant is None:
                raise ValueError(
                    "this policy observes the robot's identified servo bandwidth and Coulomb friction "
                    "(observe_plant): give the plant config of jerkadm identify with --plant-config"
                )
            self.plant_obs = plant_observation(plant).astype(np.float32)
        self.policy = policy
        self.codec = env.codec
        self.per_joint = env.per_joint
        self.variant = env.variant
        self.ticks_per_step = env.ticks_per_step
        self.control_period = float(env.control_period)  # T, s: the robot must run at it
        #: the tick of each window at which a decision comes into force (the env's decision contract)
        self.decision_delay = int(env.decision_delay)
        self.max_param_rate = env.max_param_rate
        cfg = env.experiment.cfg
        self.admittance, self.limiter0 = cfg.admittance(), cfg.limiter()
        self.V, self.A = env.V, env.A
        self.joints = np.asarray(joints, dtype=np.intp)
        # a preference-conditioned tuner sees its trade-off w as the env showed it (None: no such entry)
        self.preference = env.episode_preference
        self.u = (self.codec.to_action(type(self.limiter0).table1()).astype(np.float64) + 1.0) / 2.0
        self.observations: list[np.ndarray] = []
        self.actions: list[np.ndarray] = []
        self.limiters: list[dict[str, float]] = []
        self.applied_at: list[int] = []  # tick from which each decision's limiter was in force
        self.inference_s: list[float] = []  # s per decision: the policy's predict (normalisation included)
        self.observe_s: list[float] = []  # s per decision: the window's features and the observation
        self.latency_s: list[float] = []  # s per decision in force: from the window's send to the tuner's answer
        self.missed: list[int] = []  # windows whose decision was late (not applied)

    def observe(self, window: LoopLog | None, dt: float) -> np.ndarray:
        """The env's observation after ``window`` (None: the run's start, no features yet), float32."""
        t0 = time.perf_counter()
        feats = None
        if window is not None and window.ticks >= 2:
            arrays = window_inputs(window, self.joints)
            feats = window_features(*(x[None] for x in arrays), V=self.V, A=self.A, dt=dt)[0]
        obs = observation_vector(feats, self.joints, self.u, self.preference)
        if self.plant_obs is not None:
            obs = np.concatenate([obs, self.plant_obs])
        self.observe_s.append(time.perf_counter() - t0)
        return obs

    def act(self, obs: np.ndarray):
        """The policy's limiter for an observation.

        None for the linear variant (whose limiter the env leaves alone too).
        """
        t0 = time.perf_counter()
        action, _ = self.policy.predict(obs, deterministic=True)
        self.inference_s.append(time.perf_counter() - t0)
        self.u = next_u(self.codec, action, self.u, self.max_param_rate)
        self.observations.append(obs)
        self.actions.append(np.asarray(action, dtype=np.float32).reshape(-1))
        lim = limiter_from_u(self.codec, self.u, self.joints, self.per_joint)
        self.limiters.append({k: float(np.mean(getattr(lim, k))) for k in ("J", "Jy", "Js", "P", "H")})
        return None if self.variant == "linear" else lim

    def decide(self, window: LoopLog | None, dt: float):
        """:meth:`act` on :meth:`observe`: the limiter for the next window."""
        return self.act(self.observe(window, dt))


def warm_up(estimator: ForceEstimator, cfg: DeployConfig, tuner: Tuner, T: float) -> None:
    """Call every compiled path of the 500 Hz thread once; then collect and ``gc.freeze()`` what is alive.

    The paths: the gravity model, the force estimate, the controller step and its bounds, so that none of
    them compiles or loads its cache inside a cycle. Collecting and freezing leaves the collector less to
    walk during the run. The tuner's process warms up its own paths (window features, the policy's
    predict) before its first decision.
    """
    joints = np.asarray(cfg.joints, dtype=np.intp)
    q = np.zeros(N_JOINTS)
    estimator.estimate(np.zeros(N_JOINTS), q)
    estimator.gravity(q)
    ctrl = JerkLimitedAdmittance(
        tuner.admittance, tuner.limiter0, T, n_dof=len(joints), variant=tuner.variant, backend=cfg.controller_backend
    )
    ctrl.reset(q[joints])
    for _ in range(WARM_UP_STEPS):
        ctrl.step(np.zeros(len(joints)), q[joints], 0.0)
    gc.collect()
    gc.freeze()


@dataclasses.dataclass
class StartedTuner:
    """The tuner's process and the shared log it reads (:func:`start_tuner`)."""

    process: Any  # agents.deploy.tuner_process.TunerProcess
    log: dict[str, np.ndarray]


def new_log(ticks: int, n_c: int) -> dict[str, np.ndarray]:
    """The run's log: zeroed shared arrays of the loop's ``LOG_FIELDS`` (in their units) for ``ticks`` ticks.

    Each is (ticks, n_c) for a field of the ``n_c`` controlled joints, (ticks, 6) for one of all six joints;
    ``bound`` is int8, the others float64.
    """
    from .tuner_process import shared_log

    return shared_log(
        {
            name: ((ticks, n_c if axis == "c" else N_JOINTS), np.int8 if name == "bound" else np.float64)
            for name, axis in LOG_FIELDS.items()
        }
    )


def start_tuner(cfg: DeployConfig, tuner: Tuner, decision_wait: float) -> StartedTuner:
    """The run's shared log and the tuner's process over it, with its first decision made (warm-up done).

    Raises:
        agents.deploy.tuner_process.TunerDied: the process did not start or its policy raised.
    """
    from .tuner_process import TunerProcess

    T = tuner.control_period
    log = new_log(int(round(cfg.duration / T)), len(cfg.joints))
    zeros = np.zeros(len(cfg.joints))  # the controller starts at rest (v, a of loop.reset)
    return StartedTuner(TunerProcess(tuner, log, T, zeros, zeros, wait_s=decision_wait), log)


#: The env a --params policy's codec and window come from when it names none.
DEFAULT_ENV_ID = "jerkadm/PoleContact-v0"


def make_tuner(policy_dir: str | None, params: str | None, joints, plant: dict[str, float] | None = None) -> Tuner:
    """The tuner of ``--policy`` or ``--params``, with the env its policy was made for.

    ``plant``: the robot's identified values (a plant config's overrides), for a policy trained
    with ``observe_plant``.
    """
    import gymnasium as gym
    import torch

    import jerkadm_env  # noqa: F401  (registers the env ids)

    from ..evaluation.video import load_policy

    torch.set_num_threads(TORCH_THREADS)  # a 64x64 MLP gains nothing from threads; they add jitter to the cycle
    policy = load_policy(policy_dir, params)
    env_id = getattr(policy, "env_id", None) or DEFAULT_ENV_ID
    env = gym.make(env_id, disable_env_checker=True, **dict(getattr(policy, "env_kwargs", {}) or {}))
    print(f"deploy: the policy was trained on {trained_on(env.unwrapped)}", flush=True)
    teachers = distilled_from(policy_dir)
    if teachers:
        print(f"deploy: distilled (jerkadm distill) from {teachers}", flush=True)
    return Tuner(policy, env.unwrapped, joints, plant)


def distilled_from(policy_dir: str | None) -> str:
    """The teachers of a distilled run (its ``distill.json``), in words; "" for any other policy."""
    import json
    import os

    from ..training.distill import DISTILL_RECORD

    path = os.path.join(policy_dir, DISTILL_RECORD) if policy_dir else ""
    if not path or not os.path.isfile(path):
        return ""
    with open(path) as fh:
        teachers = json.load(fh).get("teachers", {})
    return ", ".join(f"{env_id} ({t.get('run', t.get('policy', '?'))})" for env_id, t in teachers.items())


def trained_on(env) -> str:
    """The task or tasks of a tuning env, in words (e.g. ``"Mixed-v0: hand_guide, pole_contact, circle6d"``)."""
    from jerkadm_env.envs.tuning_env import SCENARIOS

    tasks = list(SCENARIOS) if env.scenario == "mixed" else [env.scenario]
    name = env.spec.id if getattr(env, "spec", None) is not None else env.scenario
    return f"{name}: {', '.join(tasks)} ({', '.join(SCENARIOS.get(t, t) for t in tasks)})"
