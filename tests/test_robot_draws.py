"""The robot's unknowns: each new draw (servo bandwidth, friction, armature, payload, gravity-model
error) reaches the plant and changes its physics as physics says, from the env's seed; and the
decision contract (``decision_delay``): a step's parameters take effect at exactly that tick."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import jerkadm_env  # noqa: F401
from jerkadm_env.control.admittance import LimiterParams
from jerkadm_env.robots.gravity import GravityModel
from jerkadm_env.robots.sim.plant import (
    UR3E_ARMATURE,
    UR3E_COULOMB_FRICTION,
    UR3E_VISCOUS_FRICTION,
    URPlant,
)
from jerkadm_env.tasks.task import HOME_POSE, RANDOMIZATION, check_mixture, check_ranges, draw_config

T = 0.002  # s
ROBOT_FIELDS = tuple(RANDOMIZATION["robot"])


def _hold(plant: URPlant, q0, seconds: float, qd=None, acceleration: float = 1000.0) -> np.ndarray:
    """Run ``seconds`` of speedJ(qd) from rest at q0; the motor torques (n, 6), Nm."""
    plant.reset(np.asarray(q0, dtype=float))
    qd = np.zeros(6) if qd is None else np.asarray(qd, dtype=float)
    rows = []
    for _ in range(int(round(seconds / T))):
        plant.speedJ(qd, acceleration)
        plant.advance()
        rows.append(plant.motor_torques())
    return np.array(rows)


def test_the_model_holds_the_drive_train_constants():
    plant = URPlant("robot")
    np.testing.assert_array_equal(plant.model.dof_frictionloss[:6], UR3E_COULOMB_FRICTION)
    np.testing.assert_array_equal(plant.model.dof_damping[:6], UR3E_VISCOUS_FRICTION)
    np.testing.assert_array_equal(plant.model.dof_armature[:6], UR3E_ARMATURE)


def test_a_payload_loads_the_joints_by_its_gravity_torque():
    """Held at rest, the servo's torque rises by the payload's gravity torque, as the DH gravity
    model (an independent implementation) computes it; moving only its CoM changes it."""
    q0 = np.array(HOME_POSE)
    plant = URPlant("robot")
    bare = _hold(plant, q0, 0.5)[-1]
    plant.set_payload(0.4, 0.05)
    loaded = _hold(plant, q0, 0.5)[-1]
    expected = GravityModel(0.4, (0.0, 0.0, 0.05)).torque(q0) - GravityModel().torque(q0)
    assert np.max(np.abs(expected[1:3])) > 1.0  # the shoulder and elbow carry it (Nm)
    np.testing.assert_allclose(loaded - bare, expected, atol=2e-3)
    plant.set_payload(0.4, 0.0)
    moved = _hold(plant, q0, 0.5)[-1]
    assert np.max(np.abs(moved - loaded)) > 1e-2
    plant.set_payload(0.0, 0.0)  # and back: exactly the bare robot
    np.testing.assert_array_equal(_hold(plant, q0, 0.5)[-1], bare)


def test_friction_scales_the_torque_of_a_steady_motion():
    """Joint 0 (vertical axis, no gravity) at a constant 0.3 rad/s: doubling the Coulomb and the
    viscous friction adds F_c + b v to its torque."""
    v = 0.3
    qd = np.array([v, 0, 0, 0, 0, 0])
    plant = URPlant("robot")
    base = _hold(plant, HOME_POSE, 0.6, qd)[-50:, 0].mean()
    plant.set_friction(2.0, 2.0)
    doubled = _hold(plant, HOME_POSE, 0.6, qd)[-50:, 0].mean()
    assert doubled - base == pytest.approx(UR3E_COULOMB_FRICTION[0] + UR3E_VISCOUS_FRICTION[0] * v, rel=0.02)


def test_armature_adds_torque_in_proportion_to_acceleration():
    """Joint 0 accelerating at 2 rad/s^2 (A*): 1.5 x the rotor inertia adds 0.5 J_rotor x 2 rad/s^2."""
    acc = 2.0
    qd = np.array([1.0, 0, 0, 0, 0, 0])
    plant = URPlant("robot", joint_frictionloss=0.0, joint_damping=0.0)

    def accelerating():
        tau = _hold(plant, HOME_POSE, 0.3, qd, acceleration=acc)
        return tau[60:120, 0].mean()  # mid-ramp (the ramp lasts 0.5 s; the deadtime 6 ms)

    base = accelerating()
    plant.set_armature_scale(1.5)
    assert accelerating() - base == pytest.approx(0.5 * UR3E_ARMATURE[0] * acc, rel=0.03)


def _rise_time(bandwidth_hz: float) -> float:
    """Time (s) from the target velocity's step until the measured velocity of joint 0 reaches 63 %."""
    plant = URPlant("robot", deadtime=0.0)
    plant.set_servo_bandwidth(bandwidth_hz)
    plant.reset(np.array(HOME_POSE))
    step = 0.05
    for k in range(200):
        plant.speedJ(np.array([step, 0, 0, 0, 0, 0]), 1e6)  # v_r steps within one period
        plant.advance()
        if plant.getActualQd()[0] >= (1.0 - math.exp(-1.0)) * step:
            return (k + 1) * T
    raise AssertionError("joint 0 never followed the step")


def test_a_slower_servo_follows_a_velocity_step_later():
    """The servo's triple pole at w: the step's rise time scales as 1 / w."""
    slow, fast = _rise_time(12.5), _rise_time(50.0)
    assert slow > fast
    assert slow / fast == pytest.approx(4.0, rel=0.3)  # the 2 ms grid rounds each time


def test_each_robot_draw_reaches_the_plant_from_the_seed():
    """Every new field is drawn, lies in its range, differs between seeds, and is what the env's
    plant and force estimate run with; the same seed draws the same robot."""
    env = gym.make("jerkadm/PoleContact-v0").unwrapped
    cfgs = []
    for seed in (0, 1, 2):
        env.reset(seed=seed)
        cfg, plant, est = env.experiment.cfg, env.experiment.plant, env.experiment.estimator
        for key in ROBOT_FIELDS:
            lo, hi = RANDOMIZATION["robot"][key]
            assert lo <= getattr(cfg, key) <= hi, key
        np.testing.assert_allclose(plant.model.dof_frictionloss[:6], UR3E_COULOMB_FRICTION * cfg.coulomb_scale)
        np.testing.assert_allclose(plant.model.dof_damping[:6], UR3E_VISCOUS_FRICTION * cfg.viscous_scale)
        np.testing.assert_allclose(plant.model.dof_armature[:6], UR3E_ARMATURE * cfg.armature_scale)
        fresh = URPlant("pole")
        fresh.set_servo_bandwidth(cfg.servo_bandwidth)
        np.testing.assert_array_equal(plant.servo_kp, fresh.servo_kp)
        assert plant.model.body("payload").mass[0] == cfg.payload_mass
        assert est.gravity.payload_mass == cfg.payload_mass and np.all(est.gravity_scale == cfg.gravity_scale)
        cfgs.append(cfg)
    for key in ROBOT_FIELDS:
        assert len({getattr(c, key) for c in cfgs}) == 3, key
    env.reset(seed=1)
    assert env.experiment.cfg == cfgs[1]


def test_ranges_replace_the_draws_and_bad_ranges_are_refused():
    rng = np.random.default_rng(0)
    cfg = draw_config("exp2", rng, ranges={"servo_bandwidth": (18.0, 18.0), "coulomb_scale": (1.5, 1.6)})
    assert cfg.servo_bandwidth == pytest.approx(18.0) and 1.5 <= cfg.coulomb_scale <= 1.6
    env = gym.make("jerkadm/PoleContact-v0", randomization={"payload_mass": (0.2, 0.2)}).unwrapped
    env.reset(seed=4)
    assert env.experiment.plant.model.body("payload").mass[0] == pytest.approx(0.2)
    with pytest.raises(ValueError, match="not a drawn field"):
        check_ranges({"servo_bandwith": (10.0, 20.0)})
    with pytest.raises(ValueError, match="low <= high"):
        check_ranges({"coulomb_scale": (2.0, 1.0)})
    with pytest.raises(ValueError, match="low > 0"):
        check_ranges({"servo_bandwidth": (0.0, 10.0)})
    with pytest.raises(ValueError, match="finite"):
        gym.make("jerkadm/PoleContact-v0", randomization={"deadtime": (0.004, math.nan)})


SLOW_STIFF = {"servo_bandwidth": (12.0, 12.0), "pole_stiffness_scale": (1.8, 1.8)}


def test_a_mixture_draws_each_component_at_its_weight_and_it_reaches_the_plant():
    """Weights 3:1; the components' ranges replace only their own fields (the friction stays in
    the env's ``randomization``); each episode's servo is its component's, in the plant too; the
    same seed gives the same episode, in the vector env's sub-envs as in single envs."""
    mix = [{"weight": 3, "randomization": SLOW_STIFF}, {"weight": 1.0, "randomization": {"servo_bandwidth": [30, 30]}}]
    kwargs = {"randomization": {"coulomb_scale": (1.5, 1.6)}, "randomization_mix": mix}
    env = gym.make("jerkadm/PoleContact-v0", **kwargs).unwrapped
    n, slow = 400, 0
    for seed in range(n):
        env.reset(seed=seed)
        cfg = env.experiment.cfg
        assert 1.5 <= cfg.coulomb_scale <= 1.6
        if cfg.servo_bandwidth == pytest.approx(12.0):
            slow += 1
            assert cfg.pole_stiffness_scale == pytest.approx(1.8)
        else:
            assert cfg.servo_bandwidth == pytest.approx(30.0) and cfg.pole_stiffness_scale != pytest.approx(1.8)
    sigma = math.sqrt(0.75 * 0.25 / n)
    assert abs(slow / n - 0.75) < 4.0 * sigma
    reference = URPlant("robot")
    for seed in range(6):
        env.reset(seed=seed)
        reference.set_servo_bandwidth(env.experiment.cfg.servo_bandwidth)
        np.testing.assert_array_equal(env.experiment.plant.servo_kp, reference.servo_kp)
    vec = gym.make_vec("jerkadm/PoleContact-v0", num_envs=3, vectorization_mode="vector_entry_point", **kwargs)
    vec.reset(seed=7)
    for i, sub in enumerate(vec.unwrapped.envs):
        env.reset(seed=7 + i)
        assert sub.experiment.cfg == env.experiment.cfg
    vec.close()


def test_bad_mixtures_are_refused_by_name():
    assert check_mixture(None) == ()
    assert [p for p, _ in check_mixture([{"weight": 1}, {"weight": 3}])] == [0.25, 0.75]
    assert [p for p, _ in check_mixture([{"weight": 1e308}, {"weight": 1e308}])] == [0.5, 0.5]
    for bad, match in (
        ({"weight": 1}, "non-empty list"),
        ([], "non-empty list"),
        ([{"randomization": {}}], r"randomization_mix\[0\]"),
        ([{"weight": 1}, {"weight": 0.0}], r"randomization_mix\[1\].weight"),
        ([{"weight": math.nan}], "finite"),
        ([{"weight": "heavy"}], "number"),
        ([{"weight": True}], "number"),
        ([{"weight": 1, "randomization": [["servo_bandwidth", 10, 20]]}], "mapping"),
        ([{"weight": 1, "randomization": None}], "mapping"),
        ([{"weight": 1, "ranges": {}}], r"randomization_mix\[0\]"),
        ([{"weight": 1, "randomization": {"servo_bandwith": (10, 20)}}], r"randomization_mix\[0\]: .*not a drawn"),
    ):
        with pytest.raises(ValueError, match=match):
            check_mixture(bad)
    with pytest.raises(ValueError, match="low <= high"):
        gym.make("jerkadm/PoleContact-v0", randomization_mix=[{"weight": 1, "randomization": {"deadtime": (2, 1)}}])


def test_plant_setters_refuse_bad_values():
    plant = URPlant("robot")
    for call in (
        lambda: plant.set_servo_bandwidth(0.0),
        lambda: plant.set_servo_bandwidth(math.inf),
        lambda: plant.set_friction(-1.0, 1.0),
        lambda: plant.set_friction(1.0, math.nan),
        lambda: plant.set_armature_scale(0.0),
        lambda: plant.set_payload(-0.1),
        lambda: plant.set_payload(0.1, math.nan),
    ):
        with pytest.raises(ValueError):
            call()


# ---------------------------------------------------------------- the decision contract
#: Steps of Table 1 before the window looked at: on the pole, in contact, the jerk bound acting.
WARMUP = 17


def _window_after(limiter: LimiterParams, decision_delay: int, compiled: bool):
    """The window of ``limiter`` after WARMUP steps of Table 1 on the pole: its jerk (rad/s^3), the
    ticks of the window at which the reference tick set the controller's limiter (the compiled
    window switches inside its one call) and the limiter in force after the window."""
    env = gym.make(
        "jerkadm/PoleContact-v0", randomize=False, record_trace=True, decision_delay=decision_delay, compiled=compiled
    ).unwrapped
    env.reset(seed=0)
    table1 = env.params_to_action(LimiterParams.table1())
    for _ in range(WARMUP):
        env.step(table1)
    exp, n = env.experiment, env.ticks_per_step
    set_at: list[int] = []
    original = exp.controller.set_limiter

    def spy(lim):
        set_at.append(exp.k - WARMUP * n)
        original(lim)

    exp.controller.set_limiter = spy
    env.step(env.params_to_action(limiter))
    window = slice(WARMUP * n, (WARMUP + 1) * n)
    return env.episode_trace().j_cmd[window, 0], set_at, exp.controller.limiter


@pytest.mark.parametrize("compiled", [True, False])
@pytest.mark.parametrize("delay", [0, 4, 10])
def test_a_decision_takes_effect_at_exactly_its_tick(delay, compiled):
    """The window of a new setting equals the window that kept the old one up to tick
    ``delay``; the limiter is set before that tick, and from it the new one acts (the reference
    tick by tick and the compiled window alike)."""
    new = LimiterParams.table1().replace(J=30.0, Jy=30.0, Js=10.0, P=0.2)
    same, _, _ = _window_after(LimiterParams.table1(), delay, compiled)
    changed, set_at, in_force = _window_after(new, delay, compiled)
    assert set_at == ([] if compiled else [delay])
    assert float(in_force.J) == 30.0 and float(in_force.P) == pytest.approx(0.2, rel=1e-6)  # float32 actions
    np.testing.assert_array_equal(same[:delay], changed[:delay])
    assert np.any(same[delay:] != changed[delay:])
    assert np.max(np.abs(changed[delay + 1 :])) <= 30.0 + 1e-9  # the new J bounds every later tick


@pytest.mark.parametrize("bad", [-1, 50, 2.5, True, "10"])
def test_a_decision_delay_outside_the_window_is_refused(bad):
    with pytest.raises((ValueError, TypeError), match="decision_delay"):
        gym.make("jerkadm/PoleContact-v0", decision_delay=bad)


def test_the_default_decision_delay_fits_a_short_window():
    """The default is 10 ticks; a window of 2 ticks applies its decision at its last tick instead of refusing."""
    assert gym.make("jerkadm/PoleContact-v0").unwrapped.decision_delay == 10
    assert gym.make("jerkadm/PoleContact-v0", ticks_per_step=2).unwrapped.decision_delay == 1


def test_observe_plant_appends_noisy_estimates_and_leaves_the_episode_as_it_is():
    """The identified servo bandwidth and friction, as observed: near the drawn values, the same episode."""
    from jerkadm_env.envs.tuning_env import PLANT_ESTIMATE_SIGMA, PLANT_OBSERVATION

    plain = gym.make("jerkadm/PoleContact-v0").unwrapped
    aware = gym.make("jerkadm/PoleContact-v0", observe_plant=True).unwrapped
    n = len(PLANT_OBSERVATION)
    assert aware.observation_space.shape[0] == plain.observation_space.shape[0] + n
    assert aware.obs_layout["plant"] == list(PLANT_OBSERVATION) and "plant" not in plain.obs_layout
    errors = {name: [] for name in PLANT_OBSERVATION}
    rng = np.random.default_rng(3)
    for seed in range(40):
        o_plain, _ = plain.reset(seed=seed)
        o_aware, _ = aware.reset(seed=seed)
        np.testing.assert_array_equal(o_aware[:-n], o_plain)
        cfg = aware.experiment.cfg
        true = {"servo_bandwidth": math.log(cfg.servo_bandwidth / 25.0), "coulomb_scale": math.log(cfg.coulomb_scale)}
        for i, name in enumerate(PLANT_OBSERVATION):
            errors[name].append(float(o_aware[-n + i]) - true[name])
        if seed < 3:  # the rest of the episode too: the same rewards, the estimates held
            for _ in range(5):
                a = rng.uniform(-1, 1, 5)
                s_plain, s_aware = plain.step(a), aware.step(a)
                np.testing.assert_array_equal(s_aware[0][:-n], s_plain[0])
                np.testing.assert_array_equal(s_aware[0][-n:], o_aware[-n:])
                assert s_aware[1] == s_plain[1]
    for name, err in errors.items():  # the estimates' error: unbiased, of the configured spread
        sigma = PLANT_ESTIMATE_SIGMA[name]
        assert abs(np.mean(err)) < 3 * sigma / math.sqrt(len(err)), name
        assert 0.6 * sigma < np.std(err) < 1.5 * sigma, name
    again = gym.make("jerkadm/PoleContact-v0", observe_plant=True).unwrapped
    np.testing.assert_array_equal(again.reset(seed=7)[0], aware.reset(seed=7)[0])  # seeded


def test_observe_plant_is_refused_with_a_preference_and_deploy_feeds_the_identified_values():
    """deploy's tuner sees the plant config's values where the env saw its estimates of the same plant."""
    from agents.deploy.tuner import Tuner
    from jerkadm_env.envs.tuning_env import PLANT_ESTIMATE_SIGMA, PLANT_OBSERVATION

    with pytest.raises(ValueError, match="observe_plant"):
        gym.make("jerkadm/PoleContact-v0", observe_plant=True, preference=0.5)
    identified = {"servo_bandwidth": 18.0, "coulomb_scale": 1.4}
    env = gym.make("jerkadm/PoleContact-v0", observe_plant=True, randomize=False, overrides=identified).unwrapped
    with pytest.raises(ValueError, match="--plant-config"):
        Tuner(None, env, [0])
    with pytest.raises(ValueError, match="servo_bandwidth"):
        Tuner(None, env, [0], {"coulomb_scale": 1.0})
    tuner = Tuner(None, env, [0], identified)
    seen = tuner.observe(None, env.control_period)
    n = len(PLANT_OBSERVATION)
    for seed in range(5):
        obs, _ = env.reset(seed=seed)
        assert seen.shape == obs.shape and seen.dtype == obs.dtype
        np.testing.assert_array_equal(seen[:-n], obs[:-n])
        for i, name in enumerate(PLANT_OBSERVATION):  # the env's estimate: the same value, with its error
            assert abs(float(obs[-n + i]) - float(seen[-n + i])) < 4 * PLANT_ESTIMATE_SIGMA[name], name
