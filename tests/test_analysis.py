"""The describing function (30) and harmonic balance (33) held to the paper.

References are written here from the paper and ERRATA, not taken from the
module: the z-domain transfer function of (24a) and the continuous one of
(31) are written out below, (30) is evaluated literally on controller output
produced in the test, and the harmonic-balance prediction is checked against
a closed-loop simulation (controller + 3-tick deadtime + stiff spring) run
here.
"""

from __future__ import annotations

import numpy as np
import pytest

from jerkadm_env.control.admittance import AdmittanceParams, JerkLimitedAdmittance, LimiterParams
from jerkadm_env.control.analysis import (
    continuous_transfer_function,
    delay_plant,
    describing_function,
    harmonic_balance,
    linear_transfer_function,
)

T = 0.002  # s
ADM = AdmittanceParams.table1()
LIM = LimiterParams.table1()
W5 = 2 * np.pi * 5.0  # rad/s
DEADTIME_TICKS = 3  # 6 ms, the UR3e speedJ deadtime (ERRATA)


def errata_z_tf(omega, M=0.0625, B=0.5, K=1.0, dt=T):
    """ERRATA: T^2 / ((M + BT + KT^2) - (2M + BT) z^-1 + M z^-2), z = exp(j w T)."""
    z = np.exp(1j * np.asarray(omega) * dt)
    return dt**2 / ((M + B * dt + K * dt**2) - (2 * M + B * dt) / z + M / z**2)


def paper_31(omega, M=0.0625, B=0.5, K=1.0):
    """Right-hand side of (31)."""
    return 1.0 / (K - M * omega**2 + 1j * B * omega)


# ---------------------------------------------------------------- (31)
def test_small_signal_limit_is_the_z_domain_tf_at_5hz():
    psi = describing_function(1e-4, W5)
    assert np.abs(psi) == pytest.approx(0.015833, abs=5e-7)  # ERRATA number
    np.testing.assert_allclose(psi, errata_z_tf(W5), rtol=1e-6)
    np.testing.assert_allclose(linear_transfer_function(W5, ADM, T), errata_z_tf(W5), rtol=1e-12)
    # The continuous (31) is 0.015953: the gap is the implicit-Euler discretisation.
    cont = paper_31(W5)
    assert np.abs(cont) == pytest.approx(0.015953, abs=5e-7)
    np.testing.assert_allclose(continuous_transfer_function(W5, ADM), cont, rtol=1e-12)
    assert np.abs(cont) - np.abs(psi) == pytest.approx(0.015953 - 0.015833, abs=1e-6)


def test_describing_function_is_eq_30_on_whole_periods():
    # At 5 Hz a period is exactly 100 ticks: evaluate (30) literally on a run
    # of the controller made here, in the saturated regime too.
    n_settle, n_period = 2500, 100
    for U in (1e-3, 3.0, 30.0):
        ctrl = JerkLimitedAdmittance(ADM, LIM, T)
        k = np.arange(n_settle + 2 * n_period)
        q = np.array([ctrl.step(U * np.cos(kk * W5 * T), 0.0)[0] for kk in k])
        sl = slice(n_settle, n_settle + 2 * n_period)
        kk = k[sl]
        eq30 = np.sum(q[sl] * (np.cos(kk * W5 * T) - 1j * np.sin(kk * W5 * T))) / (U * np.sum(np.cos(kk * W5 * T) ** 2))
        psi = describing_function(U, W5, settle_time=n_settle * T, periods=2)
        np.testing.assert_allclose(psi, eq30, rtol=1e-9)


def test_linear_variant_equals_z_tf_for_any_amplitude():
    f_hz = np.array([0.3, 1.0, 2.7, 5.0, 13.7, 40.0, 110.0])
    w = 2 * np.pi * f_hz
    U = np.array([1e-3, 1.0, 1e3])[:, None]
    psi = describing_function(U, w[None, :], variant="linear")
    assert psi.shape == (3, f_hz.size)
    ref = np.broadcast_to(errata_z_tf(w), psi.shape)
    np.testing.assert_allclose(np.abs(psi), np.abs(ref), rtol=1e-6)
    np.testing.assert_allclose(np.angle(psi), np.angle(ref), atol=1e-6)


# ---------------------------------------------------------------- (32)
@pytest.mark.parametrize("f_hz", [0.66, 2.0, 5.0])
def test_magnitude_decreases_with_amplitude(f_hz):
    U = np.logspace(-3, 2.5, 23)  # Nm: unsaturated .. deeply saturated
    mag = np.abs(describing_function(U, 2 * np.pi * f_hz))
    # Unsaturated end: the linear value (31) in discrete time.
    assert mag[0] == pytest.approx(np.abs(errata_z_tf(2 * np.pi * f_hz)), rel=1e-6)
    # Non-increasing (to the 0.5 % jitter of tick-quantised switching) ...
    assert np.all(np.diff(mag) <= 5e-3 * mag[:-1])
    # ... and strictly smaller once saturated: the output amplitude is bounded.
    assert mag[-1] < 0.05 * mag[0]


# ---------------------------------------------------------------- (33)
def closed_loop(Ke, variant, n_steps, q_kick=1e-3):
    """Controller, deadtime plant p_k = q_{k-3}, environment f_k = -Ke p_k.

    Starts at rest with a small initial command q_kick (rad). Returns the
    force history f (n_steps, batch) in Nm; stops early (returning the rows
    so far) if the command overflows.
    """
    Ke = np.atleast_1d(np.asarray(Ke, float))
    ctrl = JerkLimitedAdmittance(ADM, LIM, T, variant=variant)
    ctrl.reset(np.full((Ke.size, 1), q_kick))
    q_hist = [np.full(Ke.size, q_kick)] * DEADTIME_TICKS  # q_{k-3}, q_{k-2}, q_{k-1}
    f = np.zeros((n_steps, Ke.size))
    with np.errstate(over="ignore", invalid="ignore"):
        for k in range(n_steps):
            f[k] = -Ke * q_hist[-DEADTIME_TICKS]
            try:
                q = ctrl.step(f[k][:, None], 0.0)[:, 0].copy()
            except ValueError:  # non-finite: the loop diverged
                return f[: k + 1]
            q_hist = q_hist[1:] + [q]
    return f


def measure_cycle(f):
    """Frequency (Hz, from zero crossings) and fundamental amplitude (Nm, least squares)."""
    x = f - f.mean()
    up = np.flatnonzero((x[:-1] < 0) & (x[1:] >= 0))
    # sub-sample crossing instants
    t_up = (up + x[up] / (x[up] - x[up + 1])) * T
    freq = (len(t_up) - 1) / (t_up[-1] - t_up[0])
    t = np.arange(len(f)) * T
    w = 2 * np.pi * freq
    basis = np.stack([np.cos(w * t), np.sin(w * t), np.ones_like(t)], 1)
    coef = np.linalg.lstsq(basis, f, rcond=None)[0]
    return freq, float(np.hypot(coef[0], coef[1])), float((f.max() - f.min()) / 2)


KE_STIFF = 200.0  # Nm/rad: above the linear stability limit (~126 Nm/rad at ~7.1 Hz)


def test_linear_loop_diverges_with_stiff_environment():
    f = closed_loop(KE_STIFF, "linear", 5000)[:, 0]
    assert len(f) == 5000
    # peak |f| in successive 1 s windows grows geometrically, without bound
    peaks = np.max(np.abs(f.reshape(10, 500)), axis=1)
    assert np.all(peaks[2:] > 1.5 * peaks[1:-1])
    assert peaks[-1] > 1e6 * peaks[0]
    # and the proposed controller stays bounded in the same loop
    f_p = closed_loop(KE_STIFF, "proposed", 3000)
    assert np.all(np.isfinite(f_p)) and np.max(np.abs(f_p)) < 1e3


def test_harmonic_balance_predicts_the_closed_loop_limit_cycle():
    sim = closed_loop(KE_STIFF, "proposed", 12_500)[:, 0]
    steady = sim[-5000:]  # the last 10 s, after 15 s of growth and settling
    freq_sim, amp_sim, peak_sim = measure_cycle(steady)
    # it is a limit cycle: the amplitude no longer changes
    _, amp_earlier, _ = measure_cycle(sim[-7500:-2500])
    assert amp_earlier == pytest.approx(amp_sim, rel=0.02)

    lc = harmonic_balance(
        delay_plant(DEADTIME_TICKS * T, T),
        KE_STIFF,
        omega_grid=2 * np.pi * np.logspace(np.log10(0.3), np.log10(20.0), 18),
        U_grid=np.logspace(-2, 3.5, 12),
    )
    assert lc is not None
    assert lc.residual < 1e-2
    assert lc.frequency_hz == pytest.approx(lc.omega / (2 * np.pi))
    # Measured: U 70.2 Nm vs fundamental 69.7 (peak 68.4) Nm; 0.657 vs 0.658 Hz.
    # The cycle is a velocity-limited one (q ~ 0.35 rad, |v| reaching V), the
    # force nearly sinusoidal, so the describing function is accurate here;
    # 10 % and 5 % leave room for the method's approximation elsewhere.
    assert pytest.approx(amp_sim, rel=0.10) == lc.U
    assert lc.frequency_hz == pytest.approx(freq_sim, rel=0.05)


def test_no_limit_cycle_with_soft_environment():
    Ke = 5.0  # Nm/rad
    P = delay_plant(DEADTIME_TICKS * T, T)
    assert harmonic_balance(P, Ke) is None
    # the loop is indeed stable: a kick dies out
    f = closed_loop(Ke, "proposed", 4000, q_kick=0.05)[:, 0]
    assert np.max(np.abs(f[-500:])) < 1e-3 * np.max(np.abs(f[:500]))


def test_delay_plant_is_a_three_tick_delay():
    w = 2 * np.pi * np.array([0.5, 7.0, 60.0])
    np.testing.assert_allclose(delay_plant(0.006, T)(w), np.exp(1j * w * T) ** -3, rtol=1e-12)
    with pytest.raises(ValueError):
        delay_plant(0.006, T)(np.array([2 * np.pi * 300.0]))  # beyond Nyquist (250 Hz)
