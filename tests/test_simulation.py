"""The simulated UR3e loop: force estimate (34), tick order, experiments and
the paper's claims (short versions of ``jerkadm reproduce``)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from jerkadm_env.control.admittance import AdmittanceParams, JerkLimitedAdmittance, LimiterParams
from jerkadm_env.envs.measure import noise_window
from jerkadm_env.loop.admittance_loop import AdmittanceLoop
from jerkadm_env.metrics import band_rms, contact_losses
from jerkadm_env.paper.reproduce import experiment_metrics, measure_fig6
from jerkadm_env.robots.sensing import NOISE_BLOCK, ForceEstimator, deadzone, seeded_generator
from jerkadm_env.robots.sim.plant import URPlant
from jerkadm_env.tasks.experiment import HOME_POSE, experiment_config, run_experiment

T = 0.002


# ---------------------------------------------------------------- sensing (34)
@pytest.mark.parametrize("noise", [0.0, 0.02])
def test_force_estimate_recovers_external_torque_at_rest(noise):
    plant = URPlant("robot", joint_frictionloss=0.0)
    q0 = np.asarray(HOME_POSE)
    plant.reset(q0)
    tau_ext = np.array([12.0, -8.0, 5.0, 1.5, -1.2, 0.8])  # Nm, within the torque limits
    F = np.array([4.0, 6.0, 3.0, 1.0, 0.5, 0.4])
    est = ForceEstimator(
        plant.torque_constants, F, plant.gravity_torque, current_noise_std=noise, rng=np.random.default_rng(5)
    )
    plant.data.qfrc_applied[:6] = tau_ext
    for _ in range(1500):  # 3 s: the servo's integrator takes the load
        plant.speedJ(np.zeros(6), 5.0)
        plant.advance()
    f, tau_hat = est.estimate(plant.getActualCurrent(), plant.getActualQ())
    bound = 4 * noise * plant.torque_constants + 1e-3  # 4 sigma of the current noise, Nm
    np.testing.assert_array_less(np.abs(f - deadzone(tau_ext, F)), bound)
    np.testing.assert_allclose(plant.getActualQ(), q0, atol=1e-4)  # held stiffly


def test_the_current_noise_is_one_stream_whoever_draws_it():
    """Windows of current noise taken by the estimator (Python) and by the compiled window from the
    estimator's own state, in any mix, give the sequence the estimator alone gives, bit for bit,
    across block ends; it has the configured standard deviation per joint (A)."""
    std = np.array([0.01, 0.02, 0.04, 0.0, 0.03, 0.015])
    sizes = [1, 50, 50, 973, 2, 50, NOISE_BLOCK, 3 * NOISE_BLOCK + 5, 50, 1]

    def estimator():
        return ForceEstimator(
            np.ones(6), 0.0, lambda q: np.zeros(6), current_noise_std=std, rng=np.random.default_rng(9)
        )

    alone = estimator()
    expected = np.concatenate([alone.noise_rows(n).copy() for n in sizes])
    for compiled_at in ({0, 2, 4, 6}, {1, 3, 5, 7, 8, 9}, set(range(len(sizes)))):
        mixed = estimator()
        rows = []
        for i, n in enumerate(sizes):
            if i in compiled_at:
                rows.append(noise_window(mixed.rng, *mixed.noise_block(), n, np.zeros((n, 6))).copy())
            else:
                rows.append(mixed.noise_rows(n).copy())
        np.testing.assert_array_equal(np.concatenate(rows), expected)
    np.testing.assert_allclose(expected.std(axis=0), std, rtol=0.05)
    quiet = ForceEstimator(np.ones(6), 0.0, lambda q: np.zeros(6))
    np.testing.assert_array_equal(
        noise_window(quiet.rng, *quiet.noise_block(), 50, np.zeros((50, 6))), np.zeros((50, 6))
    )


def test_a_reseeded_generator_is_a_fresh_one_in_the_same_object():
    used = np.random.default_rng(3)
    used.standard_normal(17)
    again = seeded_generator(42, used)
    assert again is used
    np.testing.assert_array_equal(again.standard_normal(100), np.random.default_rng(42).standard_normal(100))
    with pytest.raises(TypeError, match="PCG64"):
        seeded_generator(1, np.random.Generator(np.random.MT19937(1)))


def test_deadzone_is_eq2():
    x = np.array([-10.0, -3.0, 0.0, 2.0, 7.5])
    np.testing.assert_array_equal(deadzone(x, np.full(5, 3.0)), [-7.0, 0.0, 0.0, 0.0, 4.5])


# ---------------------------------------------------------------- the loop talks only through the protocol
class FakeUR:
    """A pure-deadtime robot behind the ur_rtde-shaped calls; records the order of calls."""

    control_period = T
    protective_stop_reason = None

    def __init__(self, delay_ticks=3, stiffness=0.0):
        self.calls = []
        self.q = np.zeros(6)
        self.queue = [np.zeros(6)] * delay_ticks
        self.stiffness = stiffness
        self.sent = []

    def getActualQ(self):
        self.calls.append("q")
        return self.q.copy()

    def getActualQd(self):
        return self.queue[0].copy()

    def getActualCurrent(self):
        self.calls.append("c")
        # the motor holds against an environment pushing back with -stiffness q, A
        return self.stiffness * self.q / 18.0

    def getTargetQd(self):
        return self.queue[0].copy()

    def speedJ(self, qd, acceleration=0.5, time=0.0):
        self.calls.append("speedJ")
        self.sent.append(np.array(qd))
        self.queue = self.queue[1:] + [np.array(qd)]
        return True

    def isProtectiveStopped(self):
        return False

    def speedStop(self, a=10.0):
        self.speedJ(np.zeros(6), a)

    def advance(self):
        self.calls.append("advance")
        self.q = self.q + T * self.queue[0]


def _loop(plant, joints=(0, 2), deadzone_nm=0.0):
    ctrl = JerkLimitedAdmittance(AdmittanceParams.table1(), LimiterParams.table1(), T, n_dof=len(joints))
    est = ForceEstimator(np.full(6, 18.0), deadzone_nm, lambda q: np.zeros(6))
    return AdmittanceLoop(plant, ctrl, est, joints), ctrl


def test_tick_order_and_speedj_command():
    plant = FakeUR()
    loop, ctrl = _loop(plant)
    loop.reset()
    plant.calls.clear()
    plant.getActualCurrent = lambda: plant.calls.append("c") or np.array([1.0, 0, -0.5, 0, 0, 0])  # external load
    loop.tick(pd=np.zeros(2))
    assert plant.calls == ["q", "c", "speedJ", "advance"]
    sent = plant.sent[-1]
    np.testing.assert_allclose(sent[[0, 2]], ctrl.velocity)  # v = (q_k - q_{k-1})/T of the controller
    assert np.all(sent[[1, 3, 4, 5]] == 0.0)  # uncontrolled joints get speedJ 0
    assert sent[0] < 0 < sent[2]  # f = -k_c c moves the proxy against the current


def test_loop_runs_on_any_protocol_backend_and_logs_every_tick():
    plant = FakeUR(stiffness=5.0)
    loop, _ = _loop(plant)
    loop.reset()
    log = loop.run(2000, pd=np.array([0.1, -0.1]))
    assert log.ticks == 2000 and log.stop_reason is None
    assert log.q_cmd.shape == (2000, 2) and log.q.shape == (2000, 6)
    # Against a 5 Nm/rad environment the proxy (K = 1 Nm/rad) settles where K (pd - q) = Ke q.
    np.testing.assert_allclose(log.q_cmd[-1], np.array([0.1, -0.1]) * 1.0 / (1.0 + 5.0), rtol=1e-3)


def test_non_finite_readings_end_the_run_with_a_reason():
    plant = FakeUR()
    loop, ctrl = _loop(plant)
    loop.reset()
    plant.getActualCurrent = lambda: np.full(6, np.nan)
    log = loop.run(10, pd=np.zeros(2))
    assert log.ticks == 0 and "diverged" in log.stop_reason
    assert plant.sent == []  # nothing reached the robot
    assert ctrl.steps == 0  # nor the controller


# ---------------------------------------------------------------- experiments
def test_trace_shapes_phases_and_overrides():
    tr = run_experiment("exp2", "proposed", duration=2.0)
    n = len(tr.t)
    assert n == 1000 and tr.q.shape == (n, 6) and tr.q_cmd.shape == (n, 1)
    assert set(tr.phase) == {"approach", "contact"}
    assert tr.t[np.argmax(tr.contact)] == pytest.approx(1.6, abs=0.15)  # paper: "around t = 1.6 s"
    np.testing.assert_allclose(tr.pd[:500, 0], -2.67)
    assert tr.pd[-1, 0] == pytest.approx(-2.67 - 0.01 * (2.0 - T - 1.0))
    with pytest.raises(ValueError, match="unknown override"):
        experiment_config("exp1", stiffnes=3.0)
    with pytest.raises(ValueError, match="unknown experiment"):
        experiment_config("exp9")
    assert experiment_config("exp3").K == 0.0 and experiment_config("exp3").joints == tuple(range(6))


def test_exp1_phases():
    tr = run_experiment("exp1", "proposed", duration=7.0)
    assert list(dict.fromkeys(tr.phase)) == ["rest", "A", "B", "release"]


def test_same_seed_same_trace_and_seed_matters():
    a = run_experiment("exp2", "proposed", seed=3, duration=1.8)
    b = run_experiment("exp2", "proposed", seed=3, duration=1.8)
    c = run_experiment("exp2", "proposed", seed=4, duration=1.8)
    for field in ("q", "tau_motor", "q_cmd", "f"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
    assert not np.array_equal(a.tau_motor, c.tau_motor)  # the current noise is seeded


def test_deadtime_in_the_loop_equals_the_configured_one():
    for deadtime in (0.004, 0.006, 0.008):
        tr = run_experiment("exp1", "proposed", deadtime=deadtime, duration=2.0)
        first_cmd = int(np.flatnonzero(tr.v_cmd[:, 0] != 0)[0])
        first_vr = int(np.flatnonzero(tr.target_qd[:, 0] != 0)[0])
        # speedJ at tick k (time kT) is in force, as getTargetQd reports, from kT + deadtime
        assert (first_vr - first_cmd) * T == pytest.approx(deadtime)


def test_fig6_measured_deadtime_and_acceleration_limit():
    fig6 = measure_fig6(deadtime=0.006)
    assert fig6["deadtime_measured_s"] == pytest.approx(0.006, abs=1e-9)
    assert fig6["vr_max_rate_rad_s2"] <= 0.1 + 1e-9
    assert fig6["vs_minus_vr_rms_rad_s"] < 0.05 * fig6["v_rms_rad_s"]


# ---------------------------------------------------------------- the paper's claims
@pytest.fixture(scope="module")
def exp1():
    return {v: experiment_metrics(run_experiment("exp1", v)) for v in ("simple", "proposed")}


def test_claim_exp1_cP_vibrates_less_in_periods_A_and_B(exp1):
    p, s = exp1["proposed"], exp1["simple"]
    assert p["A"]["vib_tau_Nm"] < s["A"]["vib_tau_Nm"]
    assert p["A"]["vib_acc_rad_s2"] < s["A"]["vib_acc_rad_s2"]
    assert p["B"]["vib_acc_rad_s2"] < 0.5 * s["B"]["vib_acc_rad_s2"]  # "much smaller ... especially in a"
    assert p["B"]["vib_tau_Nm"] < s["B"]["vib_tau_Nm"]


def test_claim_exp1_both_return_smoothly_to_pd(exp1):
    for m in exp1.values():
        assert m["stop_reason"] is None
        assert m["final_error_rad"] < 0.01
        assert m["release"]["vib_acc_rad_s2"] < 0.5


def test_claim_exp2_cN_bounces_cP_keeps_contact():
    p = run_experiment("exp2", "proposed")
    s = run_experiment("exp2", "simple")
    assert contact_losses(s.contact) >= 1
    assert contact_losses(p.contact) == 0
    assert p.stop_reason is None


def test_claim_exp3_cP_vibrates_less():
    m = {v: experiment_metrics(run_experiment("exp3", v)) for v in ("simple", "proposed")}
    assert m["proposed"]["stop_reason"] is None
    assert m["proposed"]["circle"]["vib_tau_Nm"] < m["simple"]["circle"]["vib_tau_Nm"]


def test_claim_plain_admittance_unstable_in_contact():
    lin = run_experiment("exp2", "linear")
    prop = run_experiment("exp2", "proposed")
    vib = {k: band_rms(tr.a_cmd[tr.mask("contact")], T).sum() for k, tr in (("lin", lin), ("prop", prop))}
    assert lin.stop_reason is not None or vib["lin"] > 5 * vib["prop"]


def test_each_experiment_is_a_task_class_in_the_registry():
    """One Task subclass per experiment, found by name; a config is refused by another task's class."""
    from jerkadm_env.tasks.task import TASKS, CircleTask, HandGuideTask, PoleContactTask, make_task

    assert {"exp1": HandGuideTask, "exp2": PoleContactTask, "exp3": CircleTask} == TASKS
    for name, cls in TASKS.items():
        task = make_task(experiment_config(name), 0.002)
        assert type(task) is cls and task.ticks == round(experiment_config(name).duration / 0.002)
    assert [cls.contact_task for cls in TASKS.values()] == [False, True, False]
    with pytest.raises(ValueError, match="PoleContactTask runs 'exp2'"):
        PoleContactTask(experiment_config("exp1"), 0.002)
    with pytest.raises(ValueError, match="no task for experiment"):
        make_task(dataclasses.replace(experiment_config("exp1"), name="exp9"), 0.002)
