"""jerkadm deploy through a test double of ur_rtde's two classes (SimRobot, backed by the MuJoCo URPlant).

Pacing runs on a VirtualClock: machine load never trips the overrun check.
No robot is contacted; the only address used is 127.0.0.1 (test_rtde.py).
"""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest

from agents.deploy.run import EXIT_REFUSED, EXIT_STOPPED, DeployConfig, Tuner, exit_code_of, run_deploy
from agents.search.best_fixed import Table1
from jerkadm_env.control.status import Status
from jerkadm_env.envs.tuning_env import JerkAdmittanceTuningEnv
from jerkadm_env.loop.admittance_loop import LOG_FIELDS
from jerkadm_env.robots.rtde.double import SimRobot
from jerkadm_env.robots.rtde.plant import RTDEPlant, VirtualClock
from jerkadm_env.robots.sim.plant import UR3E_TORQUE_LIMITS
from jerkadm_env.tasks.experiment import Experiment, experiment_config

#: Seconds of the env episode compared with the deploy path (the hand moves the robot from ~1.3 s).
PARITY_SECONDS = 2.0
#: A short run for the call sequence and the faults, s, and the cycle a fault starts at.
SHORT_SECONDS = 0.3
FAULT_CYCLE = 60


class LinearTanhPolicy:
    """A deterministic policy whose action depends on the whole observation (so the observation path counts)."""

    def __init__(self, n_obs: int, n_act: int, seed: int = 0, fail_at: int | None = None) -> None:
        self.W = np.random.default_rng(seed).normal(size=(n_act, n_obs)) * 0.5
        self.calls, self.fail_at = 0, fail_at

    def predict(self, obs, deterministic=True, **_):
        self.calls += 1
        if self.fail_at is not None and self.calls >= self.fail_at:
            raise RuntimeError("the policy broke")
        return np.tanh(self.W @ np.asarray(obs, dtype=np.float64)).astype(np.float32), None


def _env(seconds: float, **kw) -> JerkAdmittanceTuningEnv:
    return JerkAdmittanceTuningEnv(
        "hand_guide", randomize=False, episode_seconds=seconds, record_trace=True, compiled=False, **kw
    )


def _robot(cfg, seed: int, clock: VirtualClock, window_ticks: int | None = 50) -> SimRobot:
    exp = Experiment(cfg, "proposed", seed=seed, compiled=False)
    return SimRobot(exp, clock=clock, current_noise_std=cfg.current_noise_std, seed=seed, window_ticks=window_ticks)


def _plant(robot: SimRobot, **kw) -> RTDEPlant:
    return RTDEPlant("sim", control_factory=robot.control, receive_factory=robot.receive, clock=robot.clock, **kw)


def _short(policy=None, config: DeployConfig | None = None, faults=(), seconds: float = SHORT_SECONDS, **plant_kw):
    """A short deploy on Exp I's robot at rest; returns (result, robot)."""
    env = _env(seconds)
    cfg = experiment_config("exp1", duration=seconds)
    clock = VirtualClock()
    robot = _robot(cfg, 1, clock)
    for call, at, make in faults:  # make(clock) -> the fault
        robot.inject(call, at, make(clock))
    plant = _plant(robot, **plant_kw)
    tuner = Tuner(policy or Table1(), env, (0,))
    config = config or DeployConfig(duration=seconds, preflight_ticks=1)
    return run_deploy(plant, config, tuner), robot


def _sent_after_stop(names: list[str]) -> list[str]:
    """Commands recorded after the first speedStop."""
    stop = names.index("speedStop")
    return [n for n in names[stop + 1 :] if n in ("speedJ", "speedStop", "kickWatchdog")]


def test_call_sequence_per_tick_and_speedstop_at_the_end():
    res, robot = _short()
    names = robot.names()
    assert res.status == Status.OK and res.exit_code == 0 and res.reason is None
    ticks = int(round(SHORT_SECONDS / 0.002))
    assert res.ticks == ticks and names.count("speedJ") == ticks
    sent = [n for n in names if n in ("setWatchdog", "initPeriod", "speedJ", "kickWatchdog", "speedStop")]
    assert sent[:2] == ["setWatchdog", "initPeriod"]  # armed (after the warm-up) before anything moves
    commands = [n for n in names if n in ("initPeriod", "speedJ", "kickWatchdog", "waitPeriod")]
    assert commands == ["initPeriod"] + ["speedJ", "kickWatchdog", "waitPeriod", "initPeriod"] * ticks
    assert names[-4:] == ["speedStop", "stopScript", "disconnect", "disconnect receive"]
    assert len(res.compute_s) == ticks and res.overruns == 0  # the virtual clock: no time passes in a tick


def test_deploy_equals_the_env_on_the_reference_path_with_the_policy_inline():
    """Same scenario and seed: the deploy path over RTDEPlant equals the env's episode (reference tick)
    field by field, and the policy, run inline, takes the same actions."""
    env = _env(PARITY_SECONDS)
    policy = LinearTanhPolicy(env.observation_space.shape[0], 5, seed=3)
    obs, _ = env.reset(seed=7)
    actions = []
    while True:
        action, _ = policy.predict(obs)
        actions.append(action)
        obs, _, term, trunc, _ = env.step(action)
        if term or trunc:
            break
    ref = env.episode_trace()
    cfg, seed = env._exp.cfg, env._exp.seed
    clock = VirtualClock()
    tuner = Tuner(policy, env, cfg.joints)
    # the envelope at the robot's own torque limits: this random policy pushes harder than its default allows
    wide = dict(joints=cfg.joints, duration=cfg.duration, preflight_ticks=1, torque_limits=tuple(UR3E_TORQUE_LIMITS))
    # the env's decision delay: each decision in force from that tick of its window
    wide["decision_delay"] = env.decision_delay
    res = run_deploy(_plant(_robot(cfg, seed, clock)), DeployConfig(**wide, controller_backend="numpy"), tuner)
    assert res.status == Status.OK and res.ticks == len(ref.t) and res.misses == 0 and res.tuner.missed == [], (
        res.tuner.missed
    )
    for name in LOG_FIELDS:
        np.testing.assert_array_equal(res.arrays[name], getattr(ref, name), err_msg=name)
    np.testing.assert_array_equal(np.array(tuner.actions), np.array(actions))
    assert np.ptp(ref.q[:, 0]) > 0.05  # the hand moved the robot: the comparison is not of a robot at rest
    # the default, compiled controller agrees to round-off
    clock = VirtualClock()
    fast = run_deploy(
        _plant(_robot(cfg, seed, clock)),
        DeployConfig(**wide),
        Tuner(LinearTanhPolicy(env.observation_space.shape[0], 5, seed=3), env, cfg.joints),
    )
    np.testing.assert_allclose(fast.arrays["q"], res.arrays["q"], atol=1e-9)


def _offset(index: int, by: float):
    def fault(x):
        x = np.array(x, dtype=np.float64)
        x[index] += by
        return x

    return lambda clock: fault


def _returns(fault):
    return lambda clock: fault


_nan = _returns(lambda x: np.full(len(x), np.nan))


def _slow(clock):
    return lambda value: clock.advance(0.003)  # each speedJ costs 3 ms of a 2 ms cycle


FAULTS = {
    "joint window": (("getActualQ", FAULT_CYCLE, _offset(0, 0.6)), Status.SAFETY_STOP, "joint window: joint 0"),
    "speed": (("getActualQd", FAULT_CYCLE, _offset(0, 2.0)), Status.SAFETY_STOP, "speed limit: joint 0 measured"),
    "torque": (
        ("getActualCurrent", FAULT_CYCLE, _offset(0, 3.0)),
        Status.SAFETY_STOP,
        "torque-estimate limit: joint 0",
    ),
    "nan q": (("getActualQ", FAULT_CYCLE, _nan), Status.NONFINITE_READING, "non-finite robot readings"),
    "nan qd": (("getActualQd", FAULT_CYCLE, _nan), Status.NONFINITE_READING, "non-finite qd"),
    "overrun": (("speedJ", FAULT_CYCLE, _slow), Status.DEADLINE, "deadline overrun: 5 cycles in a row"),
    "connection lost": (
        ("getActualCurrent", FAULT_CYCLE, _returns(RuntimeError("RTDE receive: connection lost"))),
        Status.CONNECTION_LOST,
        "robot connection error: RuntimeError: RTDE receive: connection lost",
    ),
    "ctrl-c": (("getActualQ", FAULT_CYCLE, _returns(KeyboardInterrupt())), Status.INTERRUPTED, "interrupted (Ctrl-C)"),
    "protective stop": (
        ("isProtectiveStopped", FAULT_CYCLE, _returns(lambda v: True)),
        Status.PROTECTIVE_STOP,
        "protective stop",
    ),
}


@pytest.mark.parametrize("fault", sorted(FAULTS))
def test_each_fault_ends_in_speedstop_with_its_reason_and_nothing_after(fault):
    injected, status, reason = FAULTS[fault]
    res, robot = _short(faults=[injected])
    names = robot.names()
    assert res.status == status and reason in res.reason
    assert res.exit_code == exit_code_of(status) and (res.exit_code == EXIT_STOPPED) == (status == Status.SAFETY_STOP)
    assert FAULT_CYCLE - 10 <= res.ticks <= FAULT_CYCLE + 5
    assert res.ticks == names.count("speedJ")  # the log holds every tick whose speedJ went out
    assert names.count("speedStop") == 1 and "stopScript" in names and "disconnect" in names
    assert _sent_after_stop(names) == []


def test_a_policy_exception_ends_the_run_safely():
    env = _env(SHORT_SECONDS)
    res, robot = _short(policy=LinearTanhPolicy(env.observation_space.shape[0], 5, fail_at=3))
    assert res.status == Status.POLICY_ERROR and "policy error: RuntimeError: the policy broke" in res.reason
    # two windows ran; the third decision failed, seen at its deadline
    assert res.ticks == 100 + res.decision_delay and res.exit_code == exit_code_of(Status.POLICY_ERROR)
    assert _sent_after_stop(robot.names()) == []


class SlowPolicy(LinearTanhPolicy):
    """Inference that takes ``cost`` s of the virtual clock."""

    def __init__(self, clock: VirtualClock, cost: float, *args) -> None:
        super().__init__(*args)
        self.clock, self.cost = clock, cost

    def predict(self, obs, deterministic=True, **_):
        self.clock.advance(self.cost)
        return super().predict(obs)


def test_the_tuner_runs_in_its_own_process_and_never_enters_a_cycle():
    """Inference of 1.5 ms (on the tuner's own copy of the clock) lands in no cycle of the 500 Hz thread: every
    cycle's busy time equals its tick's; each decision comes into force at tick decision_delay of the next
    window."""
    env = _env(SHORT_SECONDS)
    cfg = experiment_config("exp1", duration=SHORT_SECONDS)
    clock = VirtualClock()
    robot = _robot(cfg, 1, clock)
    res = run_deploy(
        _plant(robot),
        DeployConfig(duration=SHORT_SECONDS, preflight_ticks=1, decision_delay=7),
        Tuner(SlowPolicy(clock, 0.0015, env.observation_space.shape[0], 5), env, (0,)),
    )
    assert res.status == Status.OK and res.overruns == 0
    assert np.all(res.compute_s == 0.0) and np.all(res.busy_s == 0.0)
    assert res.tuner.applied_at == [7, 57, 107] and res.decision_delay == 7 and res.misses == 0
    assert len(res.tuner.actions) == 3


def test_preflight_refuses_a_robot_outside_its_window_and_sends_nothing():
    home = np.array(experiment_config("exp1", duration=SHORT_SECONDS).q0)
    center = home.copy()
    center[0] += 0.6  # a window of +-0.5 rad that the start pose is not in
    res, robot = _short(config=DeployConfig(duration=SHORT_SECONDS, window_center=tuple(center)))
    assert res.refused and res.exit_code == EXIT_REFUSED and res.ticks == 0
    assert "joint 0 at 0.0000 rad is outside its window [0.1000, 1.1000] rad" in res.reason
    assert "speedJ" not in robot.names() and robot.names()[-4:] == [
        "speedStop",
        "stopScript",
        "disconnect",
        "disconnect receive",
    ]


def test_preflight_refuses_an_unmodelled_load_and_names_the_payload_flags():
    res, _ = _short(faults=[("getActualCurrent", 0, _offset(0, 2.0))])  # 36 Nm on joint 0 at rest, F = 28 Nm
    found = re.search(
        r"joint 0 torque estimate \|f_g - k_c c\| = ([\d.]+) Nm at rest exceeds the deadzone F = 28.00 Nm", res.reason
    )
    assert res.refused and found and float(found.group(1)) == pytest.approx(36.0, abs=1.0)  # the noise adds a little
    assert "--payload-mass" in res.reason


def test_the_watchdog_stops_the_simulated_robot_when_nobody_kicks_it():
    clock = VirtualClock()
    robot = _robot(experiment_config("exp1", duration=SHORT_SECONDS), 0, clock)
    control = robot.control("sim", 500.0)
    control.setWatchdog(10.0)
    t0 = control.initPeriod()
    clock.advance(0.2)  # the process hangs for 200 ms
    control.waitPeriod(t0)
    assert robot.watchdog_tripped and control.speedJ([0.1, 0, 0, 0, 0, 0], 1.0, 0.002) is False


def test_cli_deploy_sim_runs_a_trained_policy_end_to_end(tiny_run, tmp_path, capsys):
    """``jerkadm deploy --sim --policy RUN`` on a virtual clock: it names the task the policy was
    trained on; log, figure, exit 0."""
    from agents.cli import build_parser, deploy

    log = tmp_path / "run.npz"
    args = build_parser().parse_args(["deploy", "--sim", "--policy", tiny_run, "--duration", "0.5", "--log", str(log)])
    assert deploy.run(args, clock=VirtualClock()) == 0
    assert "trained on jerkadm/PoleContact-v0: pole_contact (exp2)" in capsys.readouterr().out
    data = np.load(log)
    meta = json.loads(str(data["meta"]))
    assert meta["status"] == "OK" and meta["exit_code"] == 0 and meta["sim"]
    assert data["q"].shape == (250, 6) and data["compute_s"].shape == (250,)
    assert "contact" not in data and "phase" not in data  # simulation-only
    assert data["actions"].shape == (5, 5) and len(data["window_J"]) == 5
    assert {"compute_p50_ms", "compute_p99_ms", "compute_max_ms", "inference_p99_ms"} <= set(meta["timing"])
    assert (tmp_path / "run.png").stat().st_size > 0


def test_cli_deploy_refusal_exit_code(tmp_path, capsys):
    from agents.cli import build_parser, deploy

    args = build_parser().parse_args(
        [
            "deploy",
            "--sim",
            "--params",
            "table1",
            "--duration",
            "0.1",
            "--window-center",
            "1,0,0,0,0,0",
            "--log",
            str(tmp_path / "r.npz"),
        ]
    )
    assert deploy.run(args, clock=VirtualClock()) == EXIT_REFUSED
    assert "refused to move: pre-flight: joint 0" in capsys.readouterr().out
    assert json.loads(str(np.load(tmp_path / "r.npz")["meta"]))["refused"]


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--joints", "0,7"], "--joints takes distinct joints 0..5"),
        (["--pd", "0,1"], "--pd takes 1 finite numbers"),
        (["--duration", "-1"], "--duration must be positive"),
    ],
)
def test_cli_deploy_usage_errors(argv, message, capsys):
    from agents.cli import main

    assert main(["deploy", "--sim", "--params", "table1", *argv]) == 2
    assert message in capsys.readouterr().err


def test_identify_sim_recovers_the_configured_deadtime_and_noise(tmp_path):
    from agents.deploy.identify import identify, read_plant_config, sim_plant, write_plant_config

    doc = identify(sim_plant(0.008, 0.03, seed=2))
    kwargs = doc["env_kwargs"]
    assert kwargs["deadtime"] == pytest.approx(0.008)
    assert doc["measured"]["deadtime_s"] == pytest.approx([0.008] * 3)
    assert kwargs["overrides"]["current_noise_std"] == pytest.approx(0.03, rel=0.1)
    assert kwargs["overrides"]["gravity_scale"] == pytest.approx(1.0, abs=0.02)
    path = write_plant_config(str(tmp_path / "plant.json"), doc)
    env = JerkAdmittanceTuningEnv("pole_contact", **read_plant_config(path))  # the env takes it
    env.reset(seed=0)
    assert env._exp.cfg.deadtime == 0.008 and math.isclose(
        env._exp.cfg.current_noise_std, kwargs["overrides"]["current_noise_std"]
    )


def test_reproduce_takes_a_plant_config(tmp_path, monkeypatch):
    """``jerkadm reproduce --plant-config`` runs Fig. 6 with its deadtime and the experiments with its overrides."""
    from agents.cli import main
    from agents.deploy.identify import write_plant_config
    from jerkadm_env.paper import reproduce

    class Seen(Exception):
        pass

    seen = {}

    def fig6(deadtime):
        seen["fig6_deadtime"] = deadtime
        return {}

    def experiment(name, variant, seed=0, **overrides):
        seen["overrides"] = overrides
        raise Seen

    monkeypatch.setattr(reproduce, "measure_fig6", fig6)
    monkeypatch.setattr(reproduce, "_plot_fig6", lambda *a: None)
    monkeypatch.setattr(reproduce, "run_experiment", experiment)
    path = write_plant_config(
        str(tmp_path / "plant.json"), {"env_kwargs": {"deadtime": 0.008, "overrides": {"current_noise_std": 0.03}}}
    )
    with pytest.raises(Seen):
        main(["reproduce", "--plant-config", path, "--out", str(tmp_path / "out")])
    assert seen == {"fig6_deadtime": 0.008, "overrides": {"current_noise_std": 0.03, "deadtime": 0.008}}


def test_cli_deploy_sim_fault_exits_nonzero_with_the_reason_in_the_log(tmp_path, capsys):
    """Exp I's hand pushes harder than a 5 Nm torque-estimate limit: the run stops, exit 4, reason logged."""
    from agents.cli import build_parser, deploy

    log = tmp_path / "fault.npz"
    args = build_parser().parse_args(
        ["deploy", "--sim", "--params", "table1", "--duration", "1.5", "--torque-limit", "5", "--log", str(log)]
    )
    assert deploy.run(args, clock=VirtualClock()) == EXIT_STOPPED
    data = np.load(log)
    assert int(data["status"]) == Status.SAFETY_STOP
    assert str(data["reason"]).startswith("torque-estimate limit: joint 0 |f_g - k_c c| = 5.")
    assert 0 < len(data["t"]) < 750 and "stopped after" in capsys.readouterr().out


def test_cli_deploy_takes_the_gravity_scale_of_a_plant_config(tmp_path):
    from agents.cli import build_parser, deploy
    from agents.deploy.identify import write_plant_config

    path = write_plant_config(
        str(tmp_path / "plant.json"), {"env_kwargs": {"deadtime": 0.008, "overrides": {"gravity_scale": 0.97}}}
    )
    log = tmp_path / "run.npz"
    args = build_parser().parse_args(
        ["deploy", "--sim", "--params", "table1", "--duration", "0.1", "--plant-config", path, "--log", str(log)]
    )
    assert deploy.run(args, clock=VirtualClock()) == 0
    assert json.loads(str(np.load(log)["meta"]))["config"]["gravity_scale"] == 0.97


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("joints", (0, 7), "--joints takes distinct joints 0..5"),
        ("joints", (1, 1), "--joints takes distinct joints 0..5"),
        ("duration", float("nan"), "--duration must be positive"),
        ("speed_limit", 0.0, "--speed-limit must be positive"),
        ("preflight_ticks", 0, "--preflight-ticks must be a whole number >= 1"),
        ("payload_mass", -0.1, "--payload-mass must be >= 0 kg"),
        ("torque_limits", (40.0,) * 5, "--torque-limit takes 6 finite numbers > 0"),
        ("window_center", (0.0,) * 6 + (1.0,), "--window-center takes 6 finite numbers"),
        ("controller_backend", "gpu", "--controller must be one of"),
    ],
)
def test_deploy_config_refuses_what_the_cli_refuses(field, value, message):
    """A library caller gets the CLI's refusals: DeployConfig checks its own fields."""
    with pytest.raises(ValueError, match=re.escape(message)):
        DeployConfig(**{field: value})
