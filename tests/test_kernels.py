"""The compiled controller step against the numpy reference (to 1e-12)."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_controller import admittance, force_sequences, limiter_28

from jerkadm_env.control.admittance import AdmittanceParams, JerkLimitedAdmittance, LimiterParams

T = 0.002
TOL = 1e-12


def _pair(adm, lim, variant, n_dof=1, **kw):
    return [
        JerkLimitedAdmittance(adm, lim, T, n_dof=n_dof, variant=variant, backend=b, **kw) for b in ("numpy", "compiled")
    ]


def _assert_same(ref, cmp):
    scale = np.maximum(1.0, np.abs(ref.state))
    finite = np.isfinite(ref.state)
    np.testing.assert_array_equal(finite, np.isfinite(cmp.state))
    with np.errstate(invalid="ignore"):  # inf - inf in the linear variant's bounds
        err = np.where(finite, np.abs(ref.state - cmp.state) / scale, 0.0)
    assert err.max() <= TOL
    assert ref.empty_set_count == cmp.empty_set_count


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    lim=limiter_28(),
    adm=admittance(),
    forces=force_sequences(n=150, n_dof=2),
    variant=st.sampled_from(["proposed", "simple", "linear"]),
    pd_rate=st.floats(-0.5, 0.5),
    fd=st.floats(-5.0, 5.0),
)
def test_compiled_step_equals_reference(lim, adm, forces, variant, pd_rate, fd):
    ref, cmp = _pair(adm, lim, variant, n_dof=2)
    for c in (ref, cmp):
        c.reset(np.array([0.1, -0.2]))
    for k, f in enumerate(forces):
        pd = np.array([0.1, -0.2]) + pd_rate * k * T
        q_ref = ref.step(f, pd, fd)
        q_cmp = cmp.step(f, pd, fd)
        assert np.all(np.abs(q_ref - q_cmp) <= TOL * np.maximum(1.0, np.abs(q_ref)))
    _assert_same(ref, cmp)
    np.testing.assert_array_equal(ref.active_bound, cmp.active_bound)


@settings(max_examples=15, deadline=None)
@given(lim=limiter_28(), adm=admittance(), forces=force_sequences(n=200))
def test_compiled_step_equals_reference_after_set_limiter_mid_motion(lim, adm, forces):
    """ERRATA item 8: the empty-L_k rule, in both backends."""
    ref, cmp = _pair(adm, LimiterParams.table1(), "proposed")
    for k, f in enumerate(forces):
        if k == 100:
            for c in (ref, cmp):
                c.set_limiter(lim)
        ref.step(f, 0.0)
        cmp.step(f, 0.0)
    _assert_same(ref, cmp)


def test_compiled_batch_and_broadcasting_equal_reference():
    rng = np.random.default_rng(3)
    ref, cmp = _pair(AdmittanceParams.table1(), LimiterParams.table1(), "proposed", n_dof=6, batch_shape=(4,))
    for _ in range(300):
        f = rng.normal(0.0, 40.0, (4, 6))
        pd = rng.normal(0.0, 0.01, 6)  # per joint, broadcast over the batch
        ref.step(f, pd, 1.0)
        cmp.step(f, pd, 1.0)
    _assert_same(ref, cmp)
    assert ref.empty_set_count == 0


def test_compiled_rejects_nonfinite_input_and_keeps_state():
    _, cmp = _pair(AdmittanceParams.table1(), LimiterParams.table1(), "proposed", n_dof=3)
    cmp.step(np.array([5.0, 1.0, -2.0]), 0.0)
    before = cmp.state.copy()
    for bad in (np.array([np.nan, 0.0, 0.0]), np.array([0.0, np.inf, 0.0])):
        with pytest.raises(ValueError, match="non-finite"):
            cmp.step(bad, 0.0)
    with pytest.raises(ValueError, match="non-finite"):
        cmp.step(0.0, 0.0, fd=-np.inf)
    np.testing.assert_array_equal(cmp.state, before)
    with pytest.raises(ValueError, match="shape"):
        cmp.step(np.zeros(2), 0.0)
