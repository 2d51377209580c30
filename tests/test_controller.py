"""The controller held to the paper: eqs. (5), (7)-(8), (24), (28).

Every reference here is written from the paper's equations, not from the
module: implicit Euler of (5) is solved as one banded linear system, the
region (8) is checked from finite differences (10)-(12) of the returned
positions, and the projection (24l) is checked by brute force over a grid of
candidate jerks.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from jerkadm_env.control.admittance import (
    AdmittanceParams,
    Bound,
    JerkLimitedAdmittance,
    LimiterParams,
    check_condition_28,
)

T = 0.002  # s, the UR e-series control period
TABLE1_ADM = AdmittanceParams.table1()
TABLE1_LIM = LimiterParams.table1()

HYPO = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


# ---------------------------------------------------------------- references
def proj(x, lo, hi):
    """Eq. (1)."""
    return np.minimum(np.maximum(x, lo), hi)


def jerk_interval(a, lim: LimiterParams):
    """J(a) of eq. (7c)."""
    lower = proj(-lim.Js - lim.H * a, -lim.J, -lim.Jy)
    upper = proj(lim.Js - lim.H * a, lim.Jy, lim.J)
    return lower, upper


def implicit_euler_5(f, pd, adm, q0, fd=0.0, dt=T):
    """Implicit (backward) Euler of (5), from rest at q0, as one linear solve.

    Unknowns e_1..e_N with e = q - pd; e_0 = e_{-1} = q0 - pd_0 (at rest).
    Row k: M (e_k - 2 e_{k-1} + e_{k-2}) / T^2 + B (e_k - e_{k-1}) / T + K e_k = f_k + fd_k.
    """
    f = np.asarray(f, float)
    n = len(f)
    pd = np.broadcast_to(np.asarray(pd, float), (n,))
    M, B, K = float(adm.M), float(adm.B), float(adm.K)
    a0 = M / dt**2 + B / dt + K
    a1 = -2 * M / dt**2 - B / dt
    a2 = M / dt**2
    mat = np.zeros((n, n))
    rhs = np.asarray(f + fd, float).copy()
    e0 = q0 - pd[0]
    for k in range(n):
        mat[k, k] = a0
        if k >= 1:
            mat[k, k - 1] = a1
        else:
            rhs[k] -= a1 * e0
        if k >= 2:
            mat[k, k - 2] = a2
        else:
            rhs[k] -= a2 * e0
    return np.linalg.solve(mat, rhs) + pd


def run(ctrl, forces, pd=0.0, fd=0.0):
    """Step through forces (N, n_dof); returns q (N, n_dof) plus histories."""
    out = {"q": [], "jstar": [], "empty": []}
    for k, f in enumerate(forces):
        pdk = pd[k] if np.ndim(pd) else pd
        out["q"].append(ctrl.step(f, pdk, fd).copy())
        out["jstar"].append(ctrl.jerk_star)
    return {key: np.asarray(val) for key, val in out.items() if val}


def finite_differences(q, q0):
    """(10)-(12) of the paper from a position sequence preceded by rest at q0."""
    hist = np.concatenate([np.full((3,) + q.shape[1:], q0), q])
    v = (hist[3:] - hist[2:-1]) / T
    a = (hist[3:] - 2 * hist[2:-1] + hist[1:-2]) / T**2
    j = (hist[3:] - 3 * hist[2:-1] + 3 * hist[1:-2] - hist[:-3]) / T**3
    return v, a, j


# ---------------------------------------------------------------- strategies
@st.composite
def limiter_28(draw):
    """Random limiter parameters that satisfy condition (28)."""
    V = draw(st.floats(0.1, 5.0))
    A = draw(st.floats(0.5, 50.0))
    J = draw(st.floats(20.0, 5000.0))
    p_min = max(A / J - T, 1e-4)
    P = p_min * draw(st.floats(1.0, 3.0))
    H = draw(st.floats(1.0, 20.0)) / P
    Js = draw(st.floats(1.0, 5000.0))
    Jy = J * draw(st.floats(0.01, 1.0))
    return LimiterParams(V=V, A=A, J=J, P=P, H=H, Js=Js, Jy=Jy)


@st.composite
def admittance(draw):
    M = draw(st.floats(0.005, 1.0))
    B = draw(st.floats(0.0, 5.0))
    K = draw(st.floats(0.0, 20.0))
    return AdmittanceParams(M=M, B=B, K=K)


def force_sequences(n=150, n_dof=1):
    """Random forces in Nm: held segments (sustained pushes that reach the
    velocity limit) and single ticks, with +-1e3 spikes among ordinary values."""
    value = st.one_of(st.floats(-20.0, 20.0), st.sampled_from([-1e3, 1e3, 0.0]))
    segment = st.tuples(st.lists(value, min_size=n_dof, max_size=n_dof), st.integers(1, 120))
    return st.lists(segment, min_size=1, max_size=40).map(
        lambda segs: np.resize(np.repeat([v for v, _ in segs], [d for _, d in segs], axis=0), (n, n_dof))
    )


# ---------------------------------------------------------------- linear variant
def test_linear_equals_implicit_euler_of_eq5():
    rng = np.random.default_rng(0)
    n = 400
    f = rng.normal(0.0, 3.0, n)
    fd = 0.7
    pd = 0.3 + 0.1 * np.sin(np.arange(n) * 0.01)
    adm = AdmittanceParams(M=0.2, B=1.3, K=4.0)
    ctrl = JerkLimitedAdmittance(adm, TABLE1_LIM, T, variant="linear")
    ctrl.reset(0.3, pd0=pd[0])
    q = run(ctrl, f[:, None], pd=pd, fd=fd)["q"][:, 0]
    ref = implicit_euler_5(f, pd, adm, q0=0.3, fd=fd)
    np.testing.assert_allclose(q, ref, rtol=0, atol=1e-10)


def test_linear_step_force_settles_at_pd_plus_force_over_k():
    adm = TABLE1_ADM
    f, fd, pd = 2.0, 0.5, -0.4
    ctrl = JerkLimitedAdmittance(adm, TABLE1_LIM, T, variant="linear")
    ctrl.reset(pd)
    for _ in range(int(10.0 / T)):  # 40 time constants of 2M/B = 0.25 s
        q = ctrl.step(f, pd, fd)
    assert q[0] == pytest.approx(pd + (f + fd) / float(adm.K), abs=1e-9)


def test_linear_critical_damping_does_not_overshoot():
    adm = TABLE1_ADM  # B^2 = 4 K M (Table 1)
    assert float(adm.B) ** 2 == pytest.approx(4 * float(adm.K) * float(adm.M))
    ctrl = JerkLimitedAdmittance(adm, TABLE1_LIM, T, variant="linear")
    q = run(ctrl, np.full((3000, 1), 1.0))["q"][:, 0]
    target = 1.0 / float(adm.K)
    assert np.all(np.diff(q) >= -1e-15)  # monotone approach
    assert q.max() <= target + 1e-12  # never past the equilibrium
    assert q[-1] == pytest.approx(target, rel=1e-6)


def test_rest_stays_at_rest():
    for variant in ("proposed", "simple", "linear"):
        ctrl = JerkLimitedAdmittance(TABLE1_ADM, TABLE1_LIM, T, n_dof=6, variant=variant)
        q0 = np.linspace(-2.0, 2.0, 6)
        ctrl.reset(q0)
        for _ in range(50):
            q = ctrl.step(np.zeros(6), q0)
        np.testing.assert_array_equal(q, q0)


# ---------------------------------------------------------------- proposed variant: region (8)
def assert_region_8(q, q0, lim, *, constant_jerk=False):
    v, a, j = finite_differences(q, q0)
    tol_j = 1e-6 * max(1.0, float(np.max(lim.J)))
    assert np.all(np.abs(v + lim.P * a) <= lim.V + 1e-9), "|v + P a| <= V broken"
    assert np.all(np.abs(a) <= lim.A + 1e-9), "|a| <= A broken"
    if constant_jerk:
        lower, upper = -lim.J, lim.J
    else:
        lower, upper = jerk_interval(a, lim)
    assert np.all(j >= lower - tol_j) and np.all(j <= upper + tol_j), "j in J(a) broken"


@HYPO
@given(lim=limiter_28(), adm=admittance(), forces=force_sequences())
def test_proposed_state_stays_in_region_8(lim, adm, forces):
    ctrl = JerkLimitedAdmittance(adm, lim, T, variant="proposed")
    q0 = 0.25
    ctrl.reset(q0)
    q = run(ctrl, forces)["q"]
    assert np.all(np.isfinite(q))
    assert_region_8(q, q0, lim)
    assert ctrl.empty_set_count == 0  # (28) keeps L_k non-empty from rest


@HYPO
@given(lim=limiter_28(), adm=admittance(), forces=force_sequences())
def test_simple_state_stays_in_region_8_with_constant_jerk_interval(lim, adm, forces):
    ctrl = JerkLimitedAdmittance(adm, lim, T, variant="simple")
    q = run(ctrl, forces)["q"]
    assert_region_8(q, 0.0, lim, constant_jerk=True)
    assert ctrl.empty_set_count == 0


def test_table1_region_8_under_6dof_batch_spikes():
    rng = np.random.default_rng(3)
    n = 2000
    forces = rng.normal(0.0, 30.0, (n, 8, 6))
    forces[rng.random((n, 8, 6)) < 0.01] = 1e3
    ctrl = JerkLimitedAdmittance(TABLE1_ADM, TABLE1_LIM, T, n_dof=6)
    ctrl.reset(np.zeros((8, 6)))
    q = np.asarray([ctrl.step(f, 0.0).copy() for f in forces])
    assert_region_8(q, 0.0, TABLE1_LIM)
    assert ctrl.empty_set_count == 0


# ---------------------------------------------------------------- projection (24l)
def reference_jstar(hist, pd_hist, f, fd, adm):
    """j* from (5) solved for the new position by implicit Euler, then (12)."""
    q1, q2, q3 = hist[-1], hist[-2], hist[-3]
    pd, pd1, pd2 = pd_hist
    M, B, K = float(adm.M), float(adm.B), float(adm.K)
    e1, e2 = q1 - pd1, q2 - pd2
    # M (e - 2 e1 + e2)/T^2 + B (e - e1)/T + K e = f + fd, solved for e
    e = (f + fd + M * (2 * e1 - e2) / T**2 + B * e1 / T) / (M / T**2 + B / T + K)
    qstar = pd + e
    return (qstar - 3 * q1 + 3 * q2 - q3) / T**3


def feasible(jc, hist, lim):
    """Which candidate jerks jc leave the next state inside (8)."""
    q1, q2, q3 = hist[-1], hist[-2], hist[-3]
    qn = 3 * q1 - 3 * q2 + q3 + T**3 * jc
    v = (qn - q1) / T
    a = (qn - 2 * q1 + q2) / T**2
    lo, hi = jerk_interval(a, lim)
    return (np.abs(v + lim.P * a) <= lim.V) & (np.abs(a) <= lim.A) & (jc >= lo) & (jc <= hi)


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(lim=limiter_28(), adm=admittance(), forces=force_sequences(n=60))
def test_jerk_is_the_feasible_jerk_nearest_to_jstar(lim, adm, forces):
    ctrl = JerkLimitedAdmittance(adm, lim, T)
    J = float(lim.J)
    grid = np.linspace(-1.001 * J, 1.001 * J, 200_001)
    step = grid[1] - grid[0]
    hist = [0.0, 0.0, 0.0]
    for f in forces[:, 0]:
        js_ref = reference_jstar(hist, (0.0, 0.0, 0.0), f, 0.0, adm)
        q = float(ctrl.step(f, 0.0)[0])
        assert float(ctrl.jerk_star[0]) == pytest.approx(js_ref, rel=1e-7, abs=1e-6 * J)
        ok = feasible(grid, hist, lim)
        assert ok.any()
        best = grid[ok][np.argmin(np.abs(grid[ok] - js_ref))]
        j = (q - 3 * hist[-1] + 3 * hist[-2] - hist[-3]) / T**3
        assert abs(j - best) <= step + 1e-6 * J
        hist.append(q)


# ---------------------------------------------------------------- unconstrained, simple
def test_unconstrained_proposed_equals_linear():
    n = 3000
    t = np.arange(n) * T
    f = 0.05 * np.sin(2 * np.pi * 1.0 * t) + 0.03 * np.sin(2 * np.pi * 0.3 * t)
    pd = 0.1 * np.sin(np.pi * 0.2 * t) ** 4  # starts with zero velocity, acceleration, jerk
    outs = {}
    for variant in ("proposed", "linear"):
        ctrl = JerkLimitedAdmittance(TABLE1_ADM, TABLE1_LIM, T, variant=variant)
        res = []
        for k in range(n):
            res.append(ctrl.step(f[k], pd[k])[0])
            if variant == "proposed":
                assert ctrl.active_bound[0] == Bound.NONE
        outs[variant] = np.asarray(res)
    np.testing.assert_allclose(outs["proposed"], outs["linear"], rtol=0, atol=1e-13)


@HYPO
@given(lim=limiter_28(), adm=admittance(), forces=force_sequences())
def test_simple_equals_proposed_with_constant_jerk_interval(lim, adm, forces):
    # With Jy = J, (7c) gives J(a) = [-J, J] for every a.
    constant = lim.replace(Jy=lim.J)
    a = JerkLimitedAdmittance(adm, lim, T, variant="simple")
    b = JerkLimitedAdmittance(adm, constant, T, variant="proposed")
    qa = run(a, forces)["q"]
    qb = run(b, forces)["q"]
    np.testing.assert_array_equal(qa, qb)


def test_simple_and_proposed_differ_at_high_acceleration():
    # cP lowers the jerk bound to Jy at high acceleration; cN does not.
    forces = np.full((200, 1), 50.0)
    qs = {
        v: run(JerkLimitedAdmittance(TABLE1_ADM, TABLE1_LIM, T, variant=v), forces)["q"] for v in ("simple", "proposed")
    }
    _, a_p, j_p = finite_differences(qs["proposed"], 0.0)
    _, a_s, j_s = finite_differences(qs["simple"], 0.0)
    assert np.max(np.abs(j_s)) == pytest.approx(300.0, rel=1e-6)
    # For a > (Js - Jy)/H the upper bound of J(a) is Jy = 30 rad/s^3.
    high = a_p[:, 0] > (TABLE1_LIM.Js - TABLE1_LIM.Jy) / TABLE1_LIM.H
    assert high.any() and np.all(j_p[high, 0] <= 30.0 + 1e-4)
    assert np.max(j_s[a_s[:, 0] > 1.0, 0]) == pytest.approx(300.0, rel=1e-6)


# ---------------------------------------------------------------- condition (28)
def test_condition_28_violations_raise_with_numbers():
    with pytest.raises(ValueError, match=r"\(28\).*P >= A/J - T") as exc:
        JerkLimitedAdmittance(TABLE1_ADM, TABLE1_LIM.replace(P=0.01), T)
    assert "0.014667" in str(exc.value) and "0.01" in str(exc.value)
    with pytest.raises(ValueError, match=r"\(28\).*H >= 1/P") as exc:
        check_condition_28(TABLE1_LIM.replace(H=50.0), T)
    assert "66.66" in str(exc.value)
    check_condition_28(TABLE1_LIM, T)  # Table 1 satisfies (28)
    # cN does not use H: only its P part applies.
    JerkLimitedAdmittance(TABLE1_ADM, TABLE1_LIM.replace(H=1.0), T, variant="simple")
    ctrl = JerkLimitedAdmittance(TABLE1_ADM, TABLE1_LIM, T)
    with pytest.raises(ValueError, match=r"\(28\)"):
        ctrl.set_limiter(TABLE1_LIM.replace(J=30.0))
    assert float(ctrl.limiter.J) == 300.0  # the old parameters stay


def test_breaking_condition_28_empties_L_but_stays_finite_and_safe():
    broken = TABLE1_LIM.replace(J=30.0, Jy=30.0, P=0.002, H=10.0)  # A/J - T = 0.165 s > P
    with pytest.raises(ValueError):
        check_condition_28(broken, T)
    ctrl = JerkLimitedAdmittance(TABLE1_ADM, broken, T, enforce_condition_28=False)
    # sustained pushes drive the proxy into the velocity limit, where (27) fails
    forces = np.concatenate([np.full(600, 1e3), np.full(600, -1e3)] * 2)[:, None]
    q = run(ctrl, forces)["q"]
    assert ctrl.empty_set_count > 0  # L_k was empty: (28) matters
    assert np.all(np.isfinite(q))
    v, a, _ = finite_differences(q, 0.0)
    assert np.all(np.abs(a) <= broken.A + 1e-9)  # acceleration safety kept first
    assert np.max(np.abs(v)) <= 1.01 * float(broken.V)  # then velocity safety


def test_set_limiter_mid_motion_keeps_state_and_recovers():
    ctrl = JerkLimitedAdmittance(TABLE1_ADM, TABLE1_LIM, T)
    for _ in range(50):
        ctrl.step(200.0, 0.0)
    a_before, v_before = ctrl.acceleration, ctrl.velocity
    assert abs(a_before[0]) > 1.0
    tight = TABLE1_LIM.replace(A=0.5, V=0.2, J=50.0, Jy=5.0, P=0.01, H=200.0)
    ctrl.set_limiter(tight)  # satisfies (28), but the state is outside the new (8)
    np.testing.assert_array_equal(ctrl.acceleration, a_before)  # state kept
    np.testing.assert_array_equal(ctrl.velocity, v_before)
    qs = [ctrl.step(200.0, 0.0).copy() for _ in range(2000)]
    assert np.all(np.isfinite(qs))
    assert ctrl.empty_set_count > 0  # ERRATA item 8 happened
    assert abs(ctrl.acceleration[0]) <= 0.5 + 1e-9
    assert abs(ctrl.velocity[0] + 0.01 * ctrl.acceleration[0]) <= 0.2 + 1e-9  # back inside (8)


# ---------------------------------------------------------------- API behaviour
def test_active_bound_codes():
    ctrl = JerkLimitedAdmittance(TABLE1_ADM, TABLE1_LIM, T)
    ctrl.step(1e3, 0.0)
    assert ctrl.active_bound[0] == Bound.JERK_UPPER
    ctrl.reset(0.0)
    ctrl.step(-1e3, 0.0)
    assert ctrl.active_bound[0] == Bound.JERK_LOWER
    ctrl.reset(0.0)
    codes = set()
    for _ in range(2000):
        ctrl.step(1e3, 0.0)
        codes.add(int(ctrl.active_bound[0]))
    assert {Bound.ACCELERATION_UPPER, Bound.VELOCITY_UPPER} <= codes
    assert abs(ctrl.velocity[0] - 1.5) < 1e-6  # converged to V


def test_nan_and_inf_are_rejected_and_harm_nothing():
    ctrl = JerkLimitedAdmittance(TABLE1_ADM, TABLE1_LIM, T, n_dof=2)
    twin = JerkLimitedAdmittance(TABLE1_ADM, TABLE1_LIM, T, n_dof=2)
    for c in (ctrl, twin):
        c.step([3.0, -1.0], 0.0)
    for bad in ([np.nan, 0.0], [0.0, np.inf]):
        with pytest.raises(ValueError, match="finite"):
            ctrl.step(bad, 0.0)
    with pytest.raises(ValueError, match="finite"):
        ctrl.step([0.0, 0.0], np.nan)
    with pytest.raises(ValueError, match="finite"):
        ctrl.step([0.0, 0.0], 0.0, fd=-np.inf)
    np.testing.assert_array_equal(ctrl.step([1.0, 1.0], 0.0), twin.step([1.0, 1.0], 0.0))


@pytest.mark.parametrize(
    "field,value",
    [("V", -1.0), ("A", 0.0), ("J", np.nan), ("P", np.inf), ("H", -3.0), ("Js", 0.0), ("Jy", 400.0)],
)
def test_invalid_limiter_params_raise(field, value):
    with pytest.raises(ValueError, match=field):
        TABLE1_LIM.replace(**{field: value})


def test_invalid_admittance_params_raise():
    with pytest.raises(ValueError, match="M"):
        AdmittanceParams(M=0.0, B=1.0, K=1.0)
    with pytest.raises(ValueError, match="B"):
        AdmittanceParams(M=1.0, B=-1.0, K=1.0)
    AdmittanceParams(M=1.0, B=1.0, K=0.0)  # K = 0 is Experiment III


def test_table1_values():
    lim, adm = LimiterParams.table1(), AdmittanceParams.table1()
    assert (float(lim.V), float(lim.A), float(lim.J), float(lim.P)) == (1.5, 5.0, 300.0, 0.015)
    assert (float(lim.H), float(lim.Js), float(lim.Jy)) == (3000.0, 500.0, 30.0)
    assert (float(adm.M), float(adm.B), float(adm.K)) == (0.0625, 0.5, 1.0)


def test_batch_equals_independent_controllers_with_per_joint_params():
    rng = np.random.default_rng(7)
    lim = TABLE1_LIM.replace(J=np.array([300.0, 200.0, 500.0]), Jy=np.array([30.0, 20.0, 100.0]), P=0.03)
    adm = TABLE1_ADM.replace(K=np.array([1.0, 0.0, 3.0]))
    forces = rng.normal(0, 40, (500, 4, 3))
    batch = JerkLimitedAdmittance(adm, lim, T, n_dof=3)
    batch.reset(np.zeros((4, 3)))
    qb = np.asarray([batch.step(f, 0.0).copy() for f in forces])
    for e in range(4):
        for jnt in range(3):
            single = JerkLimitedAdmittance(
                adm.replace(K=float(adm.K[jnt])),
                lim.replace(J=float(lim.J[jnt]), Jy=float(lim.Jy[jnt])),
                T,
            )
            qs = np.asarray([single.step(f, 0.0)[0] for f in forces[:, e, jnt]])
            np.testing.assert_array_equal(qb[:, e, jnt], qs)


def test_per_env_limiter_params_in_a_batch():
    lim = TABLE1_LIM.replace(J=np.array([[300.0], [100.0]]), Jy=np.array([[30.0], [10.0]]), P=0.05)
    ctrl = JerkLimitedAdmittance(TABLE1_ADM, lim, T, n_dof=2, batch_shape=(2,))
    for _ in range(5):
        ctrl.step(np.full((2, 2), 1e3), 0.0)
    j = ctrl.jerk
    assert np.all(j[0] > j[1])
    with pytest.raises(ValueError, match="broadcast"):
        ctrl.reset(np.zeros((3, 2)))


def test_ideal_admittance_window_equals_the_linear_variant():
    from jerkadm_env.control.admittance import IdealAdmittance

    rng = np.random.default_rng(9)
    adm = TABLE1_ADM.replace(K=np.array([1.0, 0.0, 4.0]), B=np.array([0.5, 0.8, 0.1]))
    ideal = IdealAdmittance(adm, T, n_dof=3)
    lin = JerkLimitedAdmittance(adm, TABLE1_LIM, T, n_dof=3, variant="linear")
    for n in (1, 7, 50, 50):
        q0, v0, pd_prev = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
        f = rng.normal(0, 20, (n, 3))
        pd = pd_prev + np.cumsum(rng.normal(0, 1e-3, (n, 3)), axis=0)
        lin.reset(q0, pd_prev, v0=v0)
        ref = np.array([lin.step(f[k], pd[k], 0.3).copy() for k in range(n)])
        np.testing.assert_allclose(ideal.response(f, pd, q0, v0, pd_prev, fd=0.3), ref, rtol=0, atol=1e-9)
    # mid-run, with the desired position ramping: the window continues the controller exactly
    ramp = -0.01 * T * np.arange(400)[:, None] * np.ones(3)
    lin.reset(np.zeros(3))
    for k in range(300):
        lin.step(np.zeros(3), ramp[k])
    q0, v0 = lin.position, lin.velocity
    ref = np.array([lin.step(np.zeros(3), ramp[k]).copy() for k in range(300, 350)])
    got = ideal.response(np.zeros((50, 3)), ramp[300:350], q0, v0, ramp[299], ramp[298])
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-9)


def test_a_limiter_parameter_of_another_shape_than_the_joints_is_refused_by_name():
    """Per-joint parameters broadcast to the state (n_dof,) or are refused, naming the parameter and both shapes."""
    from jerkadm_env.control.admittance import AdmittanceParams, JerkLimitedAdmittance, LimiterParams

    table1 = LimiterParams.table1()
    for ok in (np.array([300.0]), np.array([300.0, 400.0]), 300.0):
        JerkLimitedAdmittance(AdmittanceParams.table1(), table1.replace(J=ok), 0.002, n_dof=2)
    with pytest.raises(ValueError, match=r"J of shape \(3,\) does not broadcast to the state shape \(2,\)"):
        JerkLimitedAdmittance(
            AdmittanceParams.table1(), table1.replace(J=np.array([300.0, 400.0, 500.0])), 0.002, n_dof=2
        )


@pytest.mark.parametrize("backend", ["numpy", "compiled"])
def test_a_refused_reset_leaves_the_controller_as_it_was(backend):
    """A reset refused for its values or for a parameter that does not fit its shape changes nothing.

    The controller keeps its state, and a step after the refusal is the step without it. A misfit
    limiter set directly (not through set_limiter) is refused by the next reset, at the same shape too.
    """
    ctrl = JerkLimitedAdmittance(TABLE1_ADM, TABLE1_LIM, T, n_dof=6, backend=backend)
    twin = JerkLimitedAdmittance(TABLE1_ADM, TABLE1_LIM, T, n_dof=6, backend=backend)
    for c in (ctrl, twin):
        c.reset(np.zeros(6))
        for _ in range(20):
            c.step(np.full(6, 5.0), np.zeros(6))  # 5 Nm on every joint: moving
    with pytest.raises(ValueError, match="must be finite"):
        ctrl.reset(np.zeros(6), v0=np.full(6, np.nan))
    with pytest.raises(ValueError, match="must be finite"):
        ctrl.reset(np.zeros((4, 6)), a0=np.inf)
    misfit = TABLE1_LIM.replace(V=np.array([1.0, 1.5, 2.0]))
    ctrl.limiter = misfit
    for shape in ((6,), (4, 6)):
        with pytest.raises(ValueError, match=r"limiter parameter V of shape \(3,\) does not broadcast"):
            ctrl.reset(np.zeros(shape))
    ctrl.limiter = TABLE1_LIM
    assert ctrl.shape == (6,) and ctrl.steps == twin.steps == 20
    for _ in range(30):
        np.testing.assert_array_equal(ctrl.step(np.full(6, 5.0), np.zeros(6)), twin.step(np.full(6, 5.0), np.zeros(6)))
    assert np.abs(ctrl.velocity).max() > 0.0  # still moving: the comparison is of a live state
