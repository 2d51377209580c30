"""The URPlant speedJ plant, checked against the behaviour the paper reports
(Sec. 4.2, Figs. 5-6) and against physics, not against its own formulas."""

import numpy as np
import pytest

from jerkadm_env.robots.sim.plant import (
    CONTROL_PERIOD,
    UR3E_MAX_SPEEDS,
    URPlant,
    measure_pole_stiffness,
)

T = CONTROL_PERIOD
Q_HOME = np.array([0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0])  # rad
JOINT = 0


def _plant(**kwargs):
    plant = URPlant("hand", **kwargs)
    plant.reset(Q_HOME)
    return plant


def _run(plant, command, acceleration, duration):
    """Send command(t) (rad/s, joint 0) for ``duration`` s; return arrays of
    time at the command (s), v, v_r after the period, v_s after the period."""
    rows = []
    for _ in range(int(round(duration / T))):
        t = plant.time
        v = np.zeros(6)
        v[JOINT] = command(t)
        plant.speedJ(v, acceleration)
        plant.advance()
        rows.append((t, v[JOINT], plant.getTargetQd()[JOINT], plant.getActualQd()[JOINT]))
    return np.array(rows).T


@pytest.mark.parametrize("deadtime", [0.004, 0.006, 0.008])
def test_deadtime_from_step_command(deadtime):
    plant = _plant(deadtime=deadtime)
    t_step = 0.1
    first_move = None
    for _ in range(100):
        v = np.zeros(6)
        if plant.time >= t_step - 1e-12:
            v[JOINT] = 0.2
        plant.speedJ(v, 10.0)
        plant.advance()
        if first_move is None and plant.getTargetQd()[JOINT] != 0.0:
            first_move = plant.time
    assert first_move == pytest.approx(t_step + deadtime, abs=1e-9)


@pytest.mark.parametrize("accel", [0.1, 1.0, 5.0, 10.0])
def test_target_velocity_rate_limited(accel):
    plant = _plant()

    def square(t):  # large steps both ways
        return 0.8 if (t % 0.6) < 0.3 else -0.8

    _, _, vr, _ = _run(plant, square, accel, 1.2)
    rate = np.abs(np.diff(np.concatenate([[0.0], vr]))) / T
    assert rate.max() <= accel * (1 + 1e-9)
    assert rate.max() >= 0.99 * accel  # the bound is reached, not just respected


def test_fig6a_sine_vs_follows_vr():
    # Fig. 6(a): sinusoidal v with A* = 0.1 rad/s^2; |dv/dt| peaks at 0.157 > A*.
    plant = _plant()
    t, v, vr, vs = _run(plant, lambda t: 0.5 * np.sin(2 * np.pi * 0.05 * t), 0.1, 20.0)
    settled = t > 1.0
    assert np.abs(vs - vr)[settled].max() < 0.005  # v_s follows v_r ...
    assert np.abs(v - vr).max() > 0.05  # ... which is not v where |dv/dt| > A*
    assert np.abs(np.diff(vr)).max() / T <= 0.1 * (1 + 1e-9)


def test_fig6b_parabola():
    # Fig. 6(b): v = min(0.5, (t-1)^2/40) with A* = 0.1 rad/s^2.
    plant = _plant()
    t, v, vr, vs = _run(plant, lambda t: min(0.5, (t - 1.0) ** 2 / 40.0), 0.1, 9.0)
    assert np.abs(vs - vr).max() < 0.005
    # v starts at 0.025 rad/s (v_r catches up within 0.25 s at A*); then until
    # t = 2.5 s |dv/dt| = |t-1|/20 < A*: v_r tracks v within a deadtime's worth.
    early = (t > 0.5) & (t < 2.5)
    assert np.abs(v - vr)[early].max() < 0.1 * 0.006 + 1e-3
    # Later |dv/dt| > A*: v_r falls behind v and climbs at exactly A*.
    assert (v - vr).max() > 0.1
    assert vr[-1] == pytest.approx(0.5, abs=1e-6) and vs[-1] == pytest.approx(0.5, abs=2e-3)


def test_fig6cd_delay_with_large_acceleration():
    # Fig. 6(c)/(d): A* = 10 rad/s^2, v_r is v shifted by the ~6 ms deadtime.
    plant = _plant()

    def ramp(t):  # 2 rad/s^2 < A*
        return 0.0 if t < 0.05 else min(0.3, 2.0 * (t - 0.05))

    t, v, vr, vs = _run(plant, ramp, 10.0, 0.4)
    # v_r after the period ending at t + T: compare with v commanded 6 ms earlier.
    lags = np.arange(0, 8)
    errors = [np.abs(vr[k:] - v[: len(v) - k]).max() for k in lags]
    best = lags[int(np.argmin(errors))]
    assert (best + 1) * T == pytest.approx(0.006)  # +1: vr is read one period after v is sent
    assert min(errors) < 1e-12
    assert np.abs(vs - vr).max() < 0.01  # and v_s stays close to v_r


def test_servo_holds_position_against_external_torque():
    plant = _plant()
    tau_ext = 20.0  # Nm on joint 0
    plant.data.qfrc_applied[JOINT] = tau_ext
    for _ in range(int(2.0 / T)):
        plant.speedJ(np.zeros(6), 0.5)
        plant.advance()
    error = plant.getActualQ()[JOINT] - Q_HOME[JOINT]
    assert abs(error) < 1e-6  # rad: integral action, no static droop
    assert plant.motor_torques()[JOINT] == pytest.approx(-tau_ext, abs=0.05)
    current = plant.getActualCurrent()[JOINT]
    assert current * 18.0 == pytest.approx(-tau_ext, abs=0.05)  # c = tau / k_t, k_t = 18 Nm/A
    assert not plant.isProtectiveStopped()


def test_servo_is_stiff_during_impact():
    # A sudden 20 Nm torque step deflects joint 0 by well under a milliradian.
    plant = _plant()
    plant.data.qfrc_applied[JOINT] = 20.0
    peak = 0.0
    for _ in range(int(0.3 / T)):
        plant.speedJ(np.zeros(6), 0.5)
        plant.advance()
        peak = max(peak, abs(plant.getActualQ()[JOINT] - Q_HOME[JOINT]))
    assert peak < 1e-3


def test_gravity_torque_holds_arm_and_leaves_state_alone():
    plant = _plant()
    before = plant.data.qpos.copy(), plant.data.qvel.copy(), plant.time
    q = np.array([0.3, -1.0, 0.8, -1.2, -1.5, 0.2])
    g = plant.gravity_torque(q)
    assert np.array_equal(plant.data.qpos, before[0]) and plant.time == before[2]
    # Physics: a fresh plant at q, servo holding, reads exactly that torque at rest.
    other = URPlant("hand", q0=q)
    for _ in range(50):
        other.speedJ(np.zeros(6))
        other.advance()
    np.testing.assert_allclose(other.motor_torques(), g, atol=1e-3)
    assert abs(g[1]) > 1.0  # shoulder carries the arm


@pytest.mark.parametrize("timestep", [0.001, 0.0003, 0.0007])
def test_bad_timestep_raises(timestep):
    with pytest.raises(ValueError):
        URPlant("hand", timestep=timestep)


def test_bad_deadtime_raises():
    with pytest.raises(ValueError):
        URPlant("hand", deadtime=0.00575)


def test_good_timestep_accepted():
    plant = URPlant("hand", timestep=0.00025)
    assert plant.n_substeps == 8


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_nonfinite_command_raises_and_leaves_state(bad):
    plant = _plant()
    for _ in range(10):
        plant.speedJ(np.full(6, 0.01), 1.0)
        plant.advance()
    state = (plant.getActualQ(), plant.getTargetQd(), plant.time)
    v = np.zeros(6)
    v[2] = bad
    with pytest.raises(ValueError):
        plant.speedJ(v, 1.0)
    with pytest.raises(ValueError):
        plant.speedJ(np.zeros(6), bad)
    np.testing.assert_array_equal(plant.getActualQ(), state[0])
    np.testing.assert_array_equal(plant.getTargetQd(), state[1])
    reference = _plant()
    for _ in range(10):
        reference.speedJ(np.full(6, 0.01), 1.0)
        reference.advance()
    for p in (plant, reference):
        p.speedJ(np.full(6, 0.01), 1.0)
        p.advance()
    np.testing.assert_array_equal(plant.getActualQ(), reference.getActualQ())


def test_speed_limit_protective_stop():
    plant = _plant()
    v = np.zeros(6)
    v[JOINT] = 1.2 * UR3E_MAX_SPEEDS[JOINT]
    accepted = []
    for _ in range(int(1.0 / T)):
        accepted.append(plant.speedJ(v, 10.0))
        plant.advance()
    assert plant.isProtectiveStopped()
    reason = plant.protective_stop_reason
    assert "joint 0" in reason and "speed" in reason and "rad/s" in reason
    assert accepted[0] and not accepted[-1]
    for _ in range(int(0.6 / T)):  # it brakes to rest and holds
        plant.advance()
    assert np.abs(plant.getActualQd()).max() < 1e-3
    assert np.abs(plant.getTargetQd()).max() == 0.0
    assert np.abs(plant.getActualQd()).max() <= UR3E_MAX_SPEEDS.max()
    plant.reset(Q_HOME)
    assert not plant.isProtectiveStopped() and plant.protective_stop_reason is None
    assert plant.speedJ(np.zeros(6))


def test_torque_limit_protective_stop():
    plant = _plant()
    plant.data.qfrc_applied[3] = 12.0  # Nm on wrist 1, whose limit is 9 Nm
    for _ in range(int(0.2 / T)):
        plant.speedJ(np.zeros(6))
        plant.advance()
    assert plant.isProtectiveStopped()
    reason = plant.protective_stop_reason
    assert "joint 3" in reason and "torque" in reason and "Nm" in reason
    assert np.abs(plant.motor_torques()).max() <= 54.0 + 1e-9


def test_pole_push_stops_on_torque_not_exception():
    # Driving the tool hard into the pole ends in a torque protective stop.
    plant = URPlant("pole")
    q0 = np.array([-2.67, -1.2, 1.2, -1.5708, -1.5708, 0.0])
    plant.reset(q0)
    tip = plant.ee_position()
    tangent = np.cross([0, 0, 1.0], tip)
    tangent /= np.linalg.norm(tangent)
    plant.set_pole_position(np.append((tip + 0.04 * tangent)[:2], 0.0))
    v = np.zeros(6)
    v[0] = 0.05
    touched = False
    for _ in range(int(2.0 / T)):
        plant.speedJ(v, 5.0)
        plant.advance()
        touched |= plant.ee_contact()
    assert touched and plant.isProtectiveStopped()
    assert "torque" in plant.protective_stop_reason


def test_pole_contact_stiffness():
    result = measure_pole_stiffness()
    assert not result["stopped"]
    assert 3e4 < result["stiffness"] < 8e4  # N/m, metal tool on an aluminium pole
    for secant in result["secant"]:  # linear spring through zero
        assert secant == pytest.approx(result["stiffness"], rel=0.05)


def test_hand_spring_moves_the_arm_and_release_is_force_free():
    plant = _plant()
    plant.set_hand_stiffness(800.0, 20.0)
    ee0 = plant.ee_position()
    plant.set_hand_target(ee0 + [0.0, 0.0, 0.01])
    plant.advance()
    assert np.linalg.norm(plant.hand_force()) == pytest.approx(8.0, rel=0.05)
    plant.set_hand_stiffness(0.0, 0.0)
    plant.set_hand_target(ee0 + [0.2, 0.2, 0.2])
    plant.advance()
    np.testing.assert_array_equal(plant.hand_force(), np.zeros(3))


def test_determinism():
    def trace():
        plant = _plant()
        plant.set_hand_stiffness(500.0, 10.0)
        ee0 = plant.ee_position()
        out = []
        for k in range(300):
            plant.set_hand_target(ee0 + [0.02 * np.sin(0.05 * k), 0.0, 0.0])
            plant.speedJ(0.1 * np.sin(0.02 * k) * np.ones(6), 2.0)
            plant.advance()
            out.append(
                np.concatenate([plant.getActualQ(), plant.getActualQd(), plant.getActualCurrent(), plant.getTargetQd()])
            )
        return np.array(out)

    np.testing.assert_array_equal(trace(), trace())
