"""Safe on a real UR3e (issue 17): the robot's own stops, the pre-flight, the tuner's process, signals, the log.

Everything runs over the simulated robot (SimRobot) on a VirtualClock: no timing is asserted, and the only
real time spent is the tuner's process answering (a stall is a real sleep there).
"""

from __future__ import annotations

import json
import os
import signal

import numpy as np
import pytest

from agents.cli.deploy import INJECT_KINDS
from agents.deploy.run import (
    EXIT_REFUSED,
    DeployConfig,
    SafetyEnvelope,
    Tuner,
    exit_code_of,
    run_deploy,
)
from agents.search.best_fixed import Table1
from jerkadm_env.control.status import Status
from jerkadm_env.robots.gravity import GravityModel
from jerkadm_env.robots.rtde.plant import VirtualClock
from jerkadm_env.robots.sensing import ForceEstimator
from jerkadm_env.robots.sim.plant import UR3E_TORQUE_CONSTANTS
from jerkadm_env.tasks.experiment import experiment_config
from tests.test_deploy import SHORT_SECONDS, LinearTanhPolicy, _env, _plant, _robot

#: The cycle a robot fault starts at in these tests.
AT = 60
#: Real seconds the 500 Hz thread waits for a decision at its deadline in tests where the tuner is late.
SHORT_WAIT = 0.3
#: What each --inject kind must end as.
EXPECTED = {
    "estop": Status.EMERGENCY_STOP,
    "protective-stop": Status.PROTECTIVE_STOP,
    "program-stop": Status.PROGRAM_STOPPED,
    "safety-mode": Status.SAFETY_MODE,
    "speedj-false": Status.SPEEDJ_REFUSED,
    "reconnect": Status.RECONNECT,
    "slider": Status.SPEED_SCALING,
    "disconnect": Status.CONNECTION_LOST,
    "tuner-stall": Status.TUNER_MISSED,
}
COMMANDS = ("speedJ", "speedStop", "kickWatchdog", "setWatchdog")


def _run(config=None, policy=None, seconds=SHORT_SECONDS, setup=None, **kw):
    env = _env(seconds)
    cfg = experiment_config("exp1", duration=seconds)
    clock = VirtualClock()
    robot = _robot(cfg, 1, clock)
    plant = _plant(robot)  # connected: the robot's program runs
    if setup is not None:
        setup(robot)
    tuner = Tuner(policy or Table1(), env, (0,))
    res = run_deploy(plant, config or DeployConfig(duration=seconds, preflight_ticks=1), tuner, **kw)
    return res, robot, plant


def _after_stop(robot) -> list[str]:
    names = robot.names()
    stop = names.index("speedStop")
    return [n for n in names[stop + 1 :] if n in COMMANDS]


def test_every_inject_kind_is_covered():
    assert set(EXPECTED) == set(INJECT_KINDS)


@pytest.mark.parametrize("kind", sorted(EXPECTED))
def test_cli_inject_each_fault_stops_with_its_status_and_exit_code(kind, tmp_path, monkeypatch, capsys):
    """``deploy --sim --inject KIND@0.1``: the stop, its exit code, nothing sent after speedStop, the log whole."""
    from agents.cli import build_parser, deploy

    robots = []
    make = deploy.sim_robot

    def keep(*a, **k):
        robots.append(make(*a, **k))
        return robots[-1]

    monkeypatch.setattr(deploy, "sim_robot", keep)
    log = tmp_path / "run.npz"
    argv = ["deploy", "--sim", "--params", "table1", "--duration", "0.5", "--inject", f"{kind}@0.1", "--log", str(log)]
    code = deploy.run(build_parser().parse_args(argv), clock=VirtualClock(), decision_wait=SHORT_WAIT)
    status = EXPECTED[kind]
    assert code == exit_code_of(status) and code not in (0, EXIT_REFUSED)
    robot = robots[0]
    names = robot.names()
    assert names.count("speedStop") == 1 and _after_stop(robot) == []
    data = np.load(log)
    meta = json.loads(str(data["meta"]))
    assert meta["status"] == status.name and int(data["exit_code"]) == code and meta["inject"] == [f"{kind}@0.1"]
    assert len(data["t"]) == names.count("speedJ") > 0  # every tick whose speedJ went out is in the log
    assert len(data["t"]) < 250
    assert status.name in capsys.readouterr().out


def test_no_speedj_after_a_protective_stop_the_robot_reports():
    """The check comes before the send: the cycle the robot reports the stop in sends nothing."""
    res, robot, _ = _run(setup=lambda r: r.schedule("protective-stop", AT))
    assert res.status == Status.PROTECTIVE_STOP
    assert [c for name, c in robot.calls if name == "speedJ" and c >= AT] == []


def test_speedj_after_stop_returns_false_and_records_nothing():
    clock = VirtualClock()
    robot = _robot(experiment_config("exp1", duration=SHORT_SECONDS), 0, clock)
    plant = _plant(robot)
    plant.stop()
    assert plant.speedJ(np.zeros(6)) is False
    names = robot.names()
    assert names.count("speedStop") == 1 and _after_stop(robot) == []


def test_a_speedj_the_robot_refuses_stops_the_run():
    """speedJ returning False (what a tripped watchdog leaves) ends the run at once, and that tick is logged."""
    res, robot, plant = _run(setup=lambda r: r.schedule("speedj-false", AT))
    assert res.status == Status.SPEEDJ_REFUSED and res.exit_code == exit_code_of(Status.SPEEDJ_REFUSED)
    assert plant.refused_speedj == 1 and res.ticks == robot.names().count("speedJ") == AT + 1


def test_a_cold_first_cycle_that_trips_the_watchdog_is_not_a_full_run():
    """The finding: 210 ms in the first cycle, the watchdog stops the program, every speedJ is refused, and the
    run said "completed". Now the first late cycle or the first refused speedJ stops it."""

    def cold(r):
        r.inject("getActualCurrent", 1, lambda c: (r.clock.advance(0.21) if r.k == 1 else None, c)[1])

    res, robot, _ = _run(setup=cold)
    assert res.status in (Status.DEADLINE, Status.PROGRAM_STOPPED, Status.SPEEDJ_REFUSED) and res.exit_code > 0
    assert res.ticks <= 3


def test_the_simulated_watchdog_is_checked_when_a_command_arrives():
    clock = VirtualClock()
    robot = _robot(experiment_config("exp1", duration=SHORT_SECONDS), 0, clock)
    control = robot.control("sim", 500.0)
    control.setWatchdog(10.0)
    clock.advance(0.2)  # no kick for 200 ms, and no waitPeriod either
    assert control.speedJ([0.1, 0, 0, 0, 0, 0], 1.0, 0.002) is False and robot.watchdog_tripped


def test_total_lateness_stops_the_run_without_a_streak():
    """Every third speedJ costs 6 ms of the 2 ms cycle: never two late cycles in a row, and still a stop."""

    def every_third(r):
        r.inject("speedJ", 0, lambda v: (r.clock.advance(0.006) if r.k % 3 == 0 else None, v)[1])

    res, _, plant = _run(setup=every_third)
    assert res.status == Status.DEADLINE and "lateness" in res.reason
    assert plant.lateness > plant.max_lateness


class _Reads:
    """A plant stand-in for SafetyEnvelope.check."""

    def __init__(self, q, qd) -> None:
        self.q, self.qd = np.asarray(q, float), np.asarray(qd, float)

    def getActualQ(self):
        return self.q

    def getActualQd(self):
        return self.qd

    def getActualCurrent(self):
        return np.zeros(6)


def _envelope() -> SafetyEnvelope:
    est = ForceEstimator(UR3E_TORQUE_CONSTANTS, 0.0, lambda q: np.zeros(6))
    return SafetyEnvelope((0,), -np.ones(6), np.ones(6), 1.0, np.full(6, 100.0), est)


@pytest.mark.parametrize("which", ["measured", "commanded"])
def test_the_envelope_stops_a_negative_speed(which):
    env = _envelope()
    fast = np.zeros(6)
    fast[2] = -2.0
    plant = _Reads(np.zeros(6), fast if which == "measured" else np.zeros(6))
    fault = env.check(plant, fast if which == "commanded" else np.zeros(6))
    assert fault is not None and fault[0] == Status.SAFETY_STOP and f"joint 2 {which}" in fault[1]
    assert env.check(_Reads(np.zeros(6), np.zeros(6)), np.zeros(6)) is None


def test_the_envelope_stops_a_joint_below_its_window():
    q = np.zeros(6)
    q[4] = -1.2
    fault = _envelope().check(_Reads(q, np.zeros(6)), np.zeros(6))
    assert fault is not None and "joint window: joint 4 at -1.2000 rad" in fault[1]


def _preflight_torque(mass: float, com) -> tuple[np.ndarray, np.ndarray]:
    def setup(r):
        r.payload_mass, r.payload_cog = mass, np.asarray(com, float)

    cfg = DeployConfig(duration=0.1, preflight_ticks=1, payload_mass=mass, payload_com=tuple(com))
    res, _, _ = _run(config=cfg, seconds=0.1, setup=setup)
    assert not res.refused, res.reason
    return np.asarray(res.preflight["torque_estimate"]), np.asarray(res.preflight["q"])


def test_the_payload_and_its_com_enter_the_preflight_torque_estimate():
    """With a payload the estimate differs from the unloaded one by exactly the payload's gravity torque (the
    same currents: the same seed), and moving only the CoM changes it."""
    mass, com = 0.4, (0.0, 0.03, 0.06)
    bare, q = _preflight_torque(0.0, (0.0, 0.0, 0.0))
    loaded, _ = _preflight_torque(mass, com)
    payload = GravityModel(mass, com)(q) - GravityModel()(q)
    assert np.max(np.abs(payload)) > 0.1  # the pose puts a real torque on the arm
    np.testing.assert_allclose(loaded - bare, payload, atol=1e-9)
    moved, _ = _preflight_torque(mass, (0.0, 0.08, 0.06))  # across gravity at this pose (x is along it)
    assert np.max(np.abs(moved - loaded)) > 1e-3


@pytest.mark.parametrize(
    "setup, reason, status",
    [
        (lambda r: r.schedule("estop", 0), "emergency stop", Status.EMERGENCY_STOP),
        (lambda r: r.schedule("safety-mode", 0), "safety mode is 2 (REDUCED)", Status.SAFETY_MODE),
        (lambda r: setattr(r, "robot_mode", 5), "mode is 5 (IDLE)", Status.ROBOT_MODE),
        (lambda r: r.schedule("program-stop", 0), "program is not running", Status.PROGRAM_STOPPED),
        (lambda r: r.schedule("slider", 0), "speed slider is at 50.0 %", Status.SPEED_SCALING),
        (lambda r: setattr(r, "payload_mass", 1.0), "payload is 1.000 kg", Status.SAFETY_STOP),
        (lambda r: setattr(r, "freedrive", 1), "freedrive", Status.SAFETY_STOP),
        (lambda r: setattr(r, "joint_limits", np.full(6, 0.3)), "safety limits", Status.SAFETY_STOP),
    ],
)
def test_preflight_refuses_what_the_robot_says_and_sends_nothing(setup, reason, status):
    res, robot, _ = _run(setup=setup)
    assert res.refused and res.exit_code == EXIT_REFUSED and reason in res.reason and res.status == status
    assert "speedJ" not in robot.names() and res.ticks == 0


def test_preflight_refuses_a_late_cycle_and_keeps_the_overrun():
    """A pre-flight cycle over T refuses; the overrun is not erased (it stays in the count and lateness)."""

    def slow(r):
        r.inject("getActualQd", 0, lambda v: (r.clock.advance(0.004) if r.k == 2 else None, v)[1])

    res, robot, plant = _run(config=DeployConfig(duration=SHORT_SECONDS, preflight_ticks=5), setup=slow)
    assert res.refused and "took longer than T" in res.reason
    assert res.overruns == plant.overruns >= 1 and plant.lateness > 0
    assert "speedJ" not in robot.names()


def test_the_watchdog_is_armed_after_the_warm_up_and_the_tuner_start(monkeypatch):
    """Nothing compiles inside a cycle: the gravity model, the controller and the tuner's first decision (its
    process warmed up features and predict) all ran before setWatchdog."""
    from agents.deploy import run as deploy

    robots, seen = [], []
    warm = deploy.warm_up
    monkeypatch.setattr(deploy, "warm_up", lambda *a: (seen.append(list(robots[0].names())), warm(*a)))
    res, robot, _ = _run(setup=robots.append)
    assert res.status == Status.OK and len(seen) == 1 and "setWatchdog" not in seen[0]
    assert next(n for n in robot.names() if n in COMMANDS) == "setWatchdog"


def test_cli_refuses_a_frequency_other_than_the_policys(capsys):
    from agents.cli import main

    assert main(["deploy", "--sim", "--params", "table1", "--frequency", "125"]) == 2
    assert "T = 2 ms" in capsys.readouterr().err


def test_cli_inject_needs_sim_and_a_known_kind(capsys):
    from agents.cli import main

    assert main(["deploy", "--sim", "--params", "table1", "--inject", "meteor@1"]) == 2
    assert "estop" in capsys.readouterr().err
    assert main(["deploy", "--host", "127.0.0.1", "--params", "table1", "--inject", "estop@1"]) == 2
    assert "give --sim" in capsys.readouterr().err


# ------------------------------------------------------------------ the log and signals
def test_a_connection_error_keeps_the_partial_window_in_the_log():
    def lost(r):
        r.inject("getActualCurrent", AT, RuntimeError("connection lost"))

    res, robot, _ = _run(setup=lost)
    assert res.status == Status.CONNECTION_LOST
    assert res.ticks == robot.names().count("speedJ") == AT  # window 1 was partial: its 10 ticks are kept
    assert len(res.arrays["q"]) == AT and np.all(res.arrays["q"][AT - 1] != 0)


@pytest.mark.parametrize("signame", ["SIGTERM", "SIGHUP"])
def test_sigterm_and_sighup_stop_the_robot_like_ctrl_c(signame, tmp_path, monkeypatch):
    from agents.cli import build_parser, deploy

    robots = []
    make = deploy.sim_robot

    def keep(*a, **k):
        robot = make(*a, **k)
        robot.inject("getActualQd", 100, lambda v: (os.kill(os.getpid(), getattr(signal, signame)), v)[1])
        robots.append(robot)
        return robot

    monkeypatch.setattr(deploy, "sim_robot", keep)
    before = signal.getsignal(getattr(signal, signame))
    log = tmp_path / "sig.npz"
    args = build_parser().parse_args(["deploy", "--sim", "--params", "table1", "--duration", "0.5", "--log", str(log)])
    assert deploy.run(args, clock=VirtualClock()) == exit_code_of(Status.INTERRUPTED)
    names = robots[0].names()
    assert names.count("speedStop") == 1 and names[-2:] == ["disconnect", "disconnect receive"]
    meta = json.loads(str(np.load(log)["meta"]))
    assert meta["status"] == "INTERRUPTED" and signame in meta["reason"] and meta["signal"] == signame
    assert len(np.load(log)["t"]) == names.count("speedJ")
    assert signal.getsignal(getattr(signal, signame)) == before  # the handler is put back


def test_a_second_ctrl_c_during_the_stop_still_finishes_it():
    def twice(r):
        r.inject("getActualQ", AT, KeyboardInterrupt())
        r.inject("speedStop", 0, KeyboardInterrupt())

    res, robot, _ = _run(setup=twice)
    assert res.status == Status.INTERRUPTED
    assert robot.names()[-4:] == ["speedStop", "stopScript", "disconnect", "disconnect receive"]
    assert any("speedStop: KeyboardInterrupt" in e for e in res.stop_errors)
    assert res.ticks == robot.names().count("speedJ")


# ------------------------------------------------------------------ the tuner's process
def test_a_tuner_stalled_200_ms_changes_no_cycle_and_no_command():
    """The same run with the tuner's process asleep for 200 ms in the middle: the same robot calls cycle by
    cycle (commands included), the same busy times (none of the tuner's work is in a cycle), the same log."""
    plain, robot_a, _ = _run(seconds=0.4)
    stalled, robot_b, _ = _run(seconds=0.4, tuner_stalls=((75, 0.2),))
    assert plain.status == stalled.status == Status.OK
    assert robot_a.calls == robot_b.calls
    np.testing.assert_array_equal(plain.busy_s, stalled.busy_s)
    for name in plain.arrays:
        np.testing.assert_array_equal(plain.arrays[name], stalled.arrays[name], err_msg=name)


def test_a_late_decision_is_not_applied_and_the_parameters_hold():
    env = _env(0.5)
    n = env.observation_space.shape[0]
    cfg = DeployConfig(duration=0.5, preflight_ticks=1, max_misses=10)
    ref, _, _ = _run(config=cfg, policy=LinearTanhPolicy(n, 5, seed=3), seconds=0.5, decision_wait=SHORT_WAIT)
    res, _, _ = _run(
        config=cfg,
        policy=LinearTanhPolicy(n, 5, seed=3),
        seconds=0.5,
        tuner_stalls=((55, 3 * SHORT_WAIT),),  # window 0's decision went out; window 1's comes too late
        decision_wait=SHORT_WAIT,
    )
    d = res.decision_delay
    assert ref.status == res.status == Status.OK and ref.misses == 0
    assert ref.tuner.applied_at == [d, 50 + d, 100 + d, 150 + d, 200 + d]
    assert 1 in res.tuner.missed and (100 + d) not in res.tuner.applied_at and res.misses < cfg.max_misses
    assert res.tuner.limiters[:2] == ref.tuner.limiters[:2]  # window 0's decision came in time
    # window 1's never came into force: window 0's held from 50 + d to the next decision in force
    assert min(t for t in res.tuner.applied_at if t > 50 + d) >= 150 + d
    assert len(res.tuner.applied_at) < len(ref.tuner.applied_at)


def test_max_misses_in_a_row_stop_the_robot():
    res, robot, _ = _run(seconds=0.5, tuner_stalls=((60, float("inf")),), decision_wait=SHORT_WAIT)
    assert res.status == Status.TUNER_MISSED and res.exit_code == exit_code_of(Status.TUNER_MISSED)
    assert _after_stop(robot) == [] and res.misses == 3


# ------------------------------------------------------------------ identify
def test_identify_refuses_a_moving_robot_before_arming_the_watchdog():
    from agents.deploy.identify import IdentifyError, identify, sim_plant

    plant = sim_plant(0.008, 0.0, seed=0)
    robot = plant._control.robot
    robot.inject("getActualQd", 0, lambda v: np.full(6, 0.05))
    with pytest.raises(IdentifyError, match="moves at 0.0500 rad/s"):
        identify(plant)
    assert "setWatchdog" not in robot.names() and "speedJ" not in robot.names()


def test_identify_warms_the_gravity_model_up_before_the_watchdog(monkeypatch):
    from agents.deploy import identify as ident

    plant = ident.sim_plant(0.008, 0.0, seed=0)
    robot = plant._control.robot
    seen = []

    class Seen(Exception):
        pass

    def first_estimate(self, q, c):
        seen.append(list(robot.names()))
        raise Seen  # the order up to the first gravity-model call is what this test reads

    monkeypatch.setattr(ident.SafetyEnvelope, "torque_estimate", first_estimate)
    with pytest.raises(Seen):
        ident.identify(plant)
    assert len(seen) == 1 and "setWatchdog" not in seen[0] and "speedJ" not in seen[0]


def test_cli_forks_the_tuner_before_it_connects_to_the_robot(tmp_path, monkeypatch):
    """ur_rtde starts threads when it connects; the tuner's process is forked before any of them exist."""
    from agents.cli import build_parser, deploy

    order = []
    make_robot, start = deploy.sim_robot, deploy.start_tuner
    monkeypatch.setattr(deploy, "sim_robot", lambda *a, **k: (order.append("robot"), make_robot(*a, **k))[1])
    monkeypatch.setattr(deploy, "start_tuner", lambda *a, **k: (order.append("tuner"), start(*a, **k))[1])
    args = build_parser().parse_args(
        ["deploy", "--sim", "--params", "table1", "--duration", "0.1", "--log", str(tmp_path / "r.npz")]
    )
    assert deploy.run(args, clock=VirtualClock()) == 0
    assert order == ["tuner", "robot"]


def test_the_loop_stops_when_speedj_returns_false():
    """loop.tick used to ignore speedJ's return value: a plant that refuses a command (without stopping
    itself) now ends the run."""
    from jerkadm_env.control.admittance import JerkLimitedAdmittance
    from jerkadm_env.loop.admittance_loop import AdmittanceLoop

    clock = VirtualClock()
    robot = _robot(experiment_config("exp1", duration=SHORT_SECONDS), 0, clock)
    plant = _plant(robot)
    plant.speedJ = lambda *a, **k: False  # refuses, and does not stop itself
    env = _env(SHORT_SECONDS)
    cfg = env._exp.cfg
    ctrl = JerkLimitedAdmittance(cfg.admittance(), cfg.limiter(), plant.control_period, n_dof=1)
    est = ForceEstimator(UR3E_TORQUE_CONSTANTS, 28.0, GravityModel())
    loop = AdmittanceLoop(plant, ctrl, est, (0,))
    loop.reset()
    assert loop.tick(0.0) is False and loop.status == Status.SPEEDJ_REFUSED
