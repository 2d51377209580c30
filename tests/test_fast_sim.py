"""The compiled control window against the reference tick, and the gravity model against MuJoCo."""

import numpy as np
import pytest

from jerkadm_env.control.status import Status
from jerkadm_env.robots.gravity import GravityModel
from jerkadm_env.robots.kinematics import UR3E_DH_A, UR3E_LINK_COMS, UR3E_LINK_MASSES
from jerkadm_env.robots.sim.plant import URPlant
from jerkadm_env.tasks.experiment import Experiment, experiment_config

#: Per-tick agreement required over the first second (rad, rad/s, Nm; see the issue's criterion).
FIRST_SECOND_TOL = 1e-9
FIELDS = ("q", "qd", "q_cmd", "v_cmd", "a_cmd", "j_cmd", "f", "tau_motor", "target_qd")


def _both(name, variant="proposed", seed=0, windows=None, **overrides):
    out = []
    for compiled in (False, True):
        exp = Experiment(experiment_config(name, **overrides), variant, seed=seed, compiled=compiled)
        if windows:  # window by window, as the env runs it
            logs = [exp.run(windows) for _ in range(-(-exp.ticks // windows))]
            arrays = {k: np.concatenate([lg.arrays[k][: lg.ticks] for lg in logs]) for k in logs[0].arrays}
            from jerkadm_env.loop.admittance_loop import LoopLog

            log = LoopLog(arrays, sum(lg.ticks for lg in logs), logs[-1].stop_reason, logs[-1].status)
        else:
            log = exp.run()
        out.append((exp, exp.trace(log)))
    return out


@pytest.mark.parametrize(
    "name,variant,windows",
    [("exp2", "proposed", 50), ("exp2", "simple", None), ("exp1", "proposed", 50), ("exp3", "linear", 25)],
)
def test_compiled_window_equals_reference_tick(name, variant, windows):
    (ref_exp, ref), (cmp_exp, cmp) = _both(name, variant, seed=3, windows=windows)
    assert len(ref.t) == len(cmp.t) > 1000
    assert ref.status == cmp.status and ref.stop_reason == cmp.stop_reason
    first = int(round(1.0 / ref.dt))
    for field in FIELDS:
        a, b = getattr(ref, field), getattr(cmp, field)
        assert np.max(np.abs(a[:first] - b[:first])) <= FIRST_SECOND_TOL, field
        np.testing.assert_allclose(b, a, rtol=1e-6, atol=1e-9, err_msg=field)
    np.testing.assert_array_equal(ref.bound, cmp.bound)
    np.testing.assert_array_equal(ref.contact, cmp.contact)
    np.testing.assert_array_equal(ref.phase, cmp.phase)
    if ref.hand_force is not None:
        np.testing.assert_allclose(cmp.hand_force, ref.hand_force, atol=1e-9)
    assert ref_exp.controller.steps == cmp_exp.controller.steps
    assert ref_exp.controller.empty_set_count == cmp_exp.controller.empty_set_count


def test_compiled_window_stops_where_the_reference_stops():
    """A stiff, lightly damped hand drives cP into joint 0's torque limit (README): same tick, same reason."""
    (_, ref), (_, cmp) = _both("exp1", seed=1, push_stiffness=1500.0, push_damping=20.0)
    assert ref.status == cmp.status == Status.PROTECTIVE_STOP
    assert len(ref.t) == len(cmp.t) < 4500
    assert ref.stop_reason == cmp.stop_reason and "torque limit" in cmp.stop_reason
    np.testing.assert_array_equal(ref.q, cmp.q)


def test_gravity_model_from_the_description_equals_mujoco_inverse_dynamics():
    plant, model = URPlant("robot"), GravityModel()
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = rng.uniform(-np.pi, np.pi, 6)
        np.testing.assert_allclose(model(q), plant.gravity_torque(q), atol=1e-9)


def test_gravity_model_payload():
    q = np.array([0.3, -1.2, 1.0, -1.5, 0.4, 0.0])
    # a payload at link 6's centre of mass weighs like a heavier link 6
    c6 = UR3E_LINK_COMS[5]
    heavier = UR3E_LINK_MASSES.copy()
    heavier[5] += 0.5
    np.testing.assert_allclose(GravityModel(0.5, c6)(q), GravityModel(link_masses=heavier)(q), atol=1e-12)
    # joint 0 turns about the vertical: gravity never loads it
    assert abs(GravityModel(2.0, (0.1, 0.0, 0.05))(q)[0]) < 1e-12
    # arm stretched horizontally (q = 0): 1 kg at the flange loads the shoulder (joint 1)
    # with m g times the horizontal reach a2 + a3 of upper arm and forearm
    extra = GravityModel(1.0)(np.zeros(6)) - GravityModel()(np.zeros(6))
    assert abs(extra[1]) == pytest.approx(9.81 * abs(UR3E_DH_A[1] + UR3E_DH_A[2]), rel=1e-9)
    with pytest.raises(ValueError, match="payload_mass"):
        GravityModel(-1.0)


def test_a_reused_plant_plays_an_episode_exactly_as_a_new_one():
    """The env keeps its plant across resets (restore_world); the episode of a seed must not
    depend on which episodes came before it (Mixed: hand scenes with and without grip springs)."""
    from jerkadm_env.envs import JerkAdmittanceTuningEnv

    def episode(env, seed):
        obs, _ = env.reset(seed=seed)
        rows = [obs]
        for _ in range(15):
            obs, r, term, trunc, _ = env.step(np.full(5, 0.3, np.float32))
            rows.append(np.append(obs, r))
            if term or trunc:
                break
        return rows

    fresh = episode(JerkAdmittanceTuningEnv("mixed"), 11)
    used = JerkAdmittanceTuningEnv("mixed")
    for s in (1, 2, 3, 4):  # other experiments, other deadtimes, other pole stiffnesses
        episode(used, s)
    again = episode(used, 11)
    assert len(fresh) == len(again)
    for a, b in zip(fresh, again, strict=True):
        np.testing.assert_array_equal(a, b)


def test_window_features_are_the_metrics_of_each_window():
    """The batched, compiled features equal the metrics module's definitions, window by window."""
    from jerkadm_env.envs.measure import vibration_band_rms, window_features
    from jerkadm_env.metrics import band_rms, spectral_centroid

    rng = np.random.default_rng(0)
    B, n, c, T = 3, 50, 2, 0.002
    tau, v, a, j, qd, f = (rng.normal(size=(B, n, c)) for _ in range(6))
    bound = rng.integers(-3, 4, (B, n, c)).astype(np.int8)
    V = np.array([1.5, 1.0, 2.0])
    out = window_features(tau, v, a, j, qd, bound, f, V=V, A=5.0, dt=T)
    rms = lambda x: np.sqrt(np.mean(x**2, axis=0))  # noqa: E731
    for b in range(B):
        code = np.abs(bound[b].astype(int))
        ref = np.stack(
            [
                tau[b].mean(0) / 10,
                tau[b].std(0) / 10,
                band_rms(tau[b], T, detrend="linear"),
                spectral_centroid(tau[b], T) * 2 * T,
                rms(v[b]) / V[b],
                rms(a[b]) / 5.0,
                band_rms(a[b], T, detrend="linear") / 5.0,
                rms(j[b]) / 3000.0,
                rms(qd[b]) / V[b],
                (code == 1).mean(0),
                (code == 2).mean(0),
                (code == 3).mean(0),
                f[b].mean(0) / 10,
            ],
            axis=1,
        )
        np.testing.assert_allclose(out[b], ref, rtol=1e-12, atol=1e-15)
    hist_tau, hist_a = rng.normal(size=(B, 250, c)), rng.normal(size=(B, 250, c))
    vib_tau, vib_a = vibration_band_rms(hist_tau, hist_a, T, 2.0)
    for b in range(B):
        np.testing.assert_allclose(vib_tau[b], band_rms(hist_tau[b], T, 2.0, detrend="linear"), rtol=1e-12)
        np.testing.assert_allclose(vib_a[b], band_rms(hist_a[b], T, 2.0, detrend="linear"), rtol=1e-12)


@pytest.mark.parametrize("n, cutoff", [(50, 2.0), (37, 20.0)])
def test_measure_window_is_the_metrics_of_each_window(n, cutoff):
    """The env's one-call measurement (features, the trailing vibration band, the ideal admittance's
    error) equals the metrics module's definitions and IdealAdmittance's response to 1e-12,
    window after window, as its history fills and slides (a cutoff of 20 Hz leaves bins below it)."""
    from jerkadm_env.control.admittance import IdealAdmittance
    from jerkadm_env.control.params import AdmittanceParams
    from jerkadm_env.envs.measure import METRIC_ROWS, N_FEATURES, measure_window
    from jerkadm_env.metrics import band_rms, spectral_centroid

    rng = np.random.default_rng(1)
    T, V, A, keep = 0.002, 1.5, 5.0, 120
    joints = np.array([1, 4])
    c = len(joints)
    adm = AdmittanceParams(M=np.array([0.0625, 0.2]), B=np.array([0.5, 1.0]), K=np.array([1.0, 0.0]))
    ideal = IdealAdmittance(adm, T, n_dof=c)
    hist = (np.zeros((keep, c)), np.zeros((keep, c)), np.zeros(1, dtype=np.int64))
    past_tau, past_a = np.zeros((0, c)), np.zeros((0, c))
    rms = lambda x: np.sqrt(np.mean(x**2, axis=0))  # noqa: E731
    for _ in range(5):
        tau6, qd6, q6 = (rng.normal(size=(n, 6)) for _ in range(3))
        t = np.arange(n)[:, None] * T
        tau6 += 3.0 + 40.0 * t  # a trend and an offset, which the band must not count
        v, a, j, f, pd = (rng.normal(size=(n, c)) for _ in range(5))
        bound = rng.integers(-3, 4, (n, c)).astype(np.int8)
        before = rng.normal(size=(4, c))
        feats, metrics = np.zeros((c, N_FEATURES)), np.zeros(len(METRIC_ROWS))
        measure_window(
            n, tau6, v, a, j, qd6, bound, f, q6, pd, joints, V, A, T, *hist, cutoff, ideal.coefficients, before,
            feats, metrics,
        )  # fmt: skip
        tau = tau6[:, joints]
        code = np.abs(bound.astype(int))
        ref = np.stack(
            [
                tau.mean(0) / 10, tau.std(0) / 10, band_rms(tau, T, detrend="linear"),
                spectral_centroid(tau, T) * 2 * T, rms(v) / V, rms(a) / A, band_rms(a, T, detrend="linear") / A,
                rms(j) / 3000.0, rms(qd6[:, joints]) / V, (code == 1).mean(0), (code == 2).mean(0),
                (code == 3).mean(0), f.mean(0) / 10,
            ],
            axis=1,
        )  # fmt: skip
        np.testing.assert_allclose(feats, ref, rtol=1e-12, atol=1e-12)
        past_tau, past_a = np.concatenate([past_tau, tau])[-keep:], np.concatenate([past_a, a])[-keep:]
        assert hist[2][0] == len(past_tau)
        vib_tau = band_rms(past_tau, T, cutoff, detrend="linear")
        vib_a = band_rms(past_a, T, cutoff, detrend="linear")
        q_ideal = ideal.response(f, pd, before[0], before[1], before[2], before[3])
        err = np.sqrt(np.mean((q6[:, joints] - q_ideal) ** 2, axis=0))
        expected = {
            "vibration": -np.mean(vib_tau + vib_a) / 2.0,
            "responsiveness": -np.mean(err) / 0.01,
            "vib_tau_Nm": np.mean(vib_tau),
            "vib_acc_rad_s2": np.mean(vib_a),
            "resp_err_rad": np.mean(err),
        }
        np.testing.assert_allclose(metrics, [expected[k] for k in METRIC_ROWS], rtol=1e-12, atol=1e-12)


def test_compiled_observation_is_observation_vector():
    """The env's compiled observation equals observation_vector bit for bit, NaN and inf included."""
    from jerkadm_env.envs.measure import N_FEATURES, observation_into
    from jerkadm_env.envs.tuning_env import OBS_CLIP, observation_vector

    rng = np.random.default_rng(2)
    for joints, w in ((np.array([0]), None), (np.arange(6), 0.3), (np.array([2, 5]), None)):
        feats = rng.normal(scale=20.0, size=(len(joints), N_FEATURES))
        feats[0, 3], feats[-1, 5], feats[0, 7] = np.nan, np.inf, -np.inf
        for u in (rng.uniform(0, 1, 5), rng.uniform(0, 1, 30)):
            for measured in (True, False):
                size = 6 * N_FEATURES + 6 + len(u) + (w is not None)
                out = np.empty(size, dtype=np.float32)
                observation_into(feats, measured, joints, u, np.nan if w is None else w, OBS_CLIP, out)
                ref = observation_vector(feats if measured else None, joints, u, w)
                np.testing.assert_array_equal(out, ref)


@pytest.mark.parametrize("scenario,kwargs", [("pole_contact", {}), ("hand_guide", {"observe_plant": True})])
def test_one_call_env_step_equals_the_step_in_separate_calls(monkeypatch, scenario, kwargs):
    """The env step's one compiled call (window, measurement, observation) gives the numbers of the separate calls.

    ``record_trace`` keeps every window's log, so that env runs the window, its measurement and the
    observation as separate calls (run_window, measure_window, observation_into); the other env
    runs the windows without world events as one call of env_window. Same seed, same actions: the
    same observations, rewards, ends and infos, bit for bit, across episodes.
    """
    from jerkadm_env.envs import tuning_env
    from jerkadm_env.envs.tuning_env import JerkAdmittanceTuningEnv

    calls = []
    one_call = tuning_env.env_window
    monkeypatch.setattr(tuning_env, "env_window", lambda *a: calls.append(1) or one_call(*a))
    envs = [JerkAdmittanceTuningEnv(scenario, record_trace=trace, **kwargs) for trace in (True, False)]
    rng = np.random.default_rng(4)
    results = [[env.reset(seed=11)[0]] for env in envs]
    for _ in range(2 * envs[0].max_episode_steps):
        action = rng.uniform(-1.0, 1.0, envs[0].action_space.shape)
        for env, out in zip(envs, results, strict=True):
            step = env.step(action)
            out.append(step)
            if step[2] or step[3]:
                out.append(env.reset()[0])
    assert len(calls) > envs[0].max_episode_steps  # the one-call path ran (not only the first windows)
    traced, fast = results
    assert len(traced) == len(fast)
    for a, b in zip(traced, fast, strict=True):
        if isinstance(a, np.ndarray):
            np.testing.assert_array_equal(a, b)
            continue
        np.testing.assert_array_equal(a[0], b[0])
        assert a[1:4] == b[1:4]
        assert a[4].keys() == b[4].keys()
        for key in a[4]:
            assert a[4][key] == b[4][key] or (a[4][key] != a[4][key] and b[4][key] != b[4][key]), key
