"""The reward's definition, held by behaviour: each part of each term is checked against an
independent measurement of a real episode's trace, so dropping or rescaling any part
(f_hat_c or a in the vibration term, the tracking error in the responsiveness term) fails.

The vibration term is recomputed here with a plain FFT of the trace (not jerkadm's metrics);
the tracking error uses plain admittance, whose command *is* the ideal proxy (5) (the
linear variant is implicit Euler of (5), started from the same state), so the error is
the measured minus the commanded position, with no ideal-proxy code involved.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import jerkadm_env  # noqa: F401
from jerkadm_env.controller import LimiterParams

#: What the reward's docstring says, restated as numbers of the test.
WINDOW_S, CUTOFF_HZ = 0.5, 2.0  # s of history, Hz
TAU_UNIT, ACC_UNIT, ERR_UNIT = 1.0, 1.0, 0.01  # Nm, rad/s^2, rad
#: Agreement asked of the independent measurement (relative).
REL = 0.03
#: Each part must be at least this share of the term at the steps checked, so a dropped
#: part (or one scaled by 2) moves the term by far more than REL.
MIN_SHARE = 0.2


def _band_rms(x: np.ndarray, dt: float) -> float:
    """RMS of x above CUTOFF_HZ after removing a straight line (plain numpy)."""
    t = np.arange(len(x))
    x = x - np.polyval(np.polyfit(t, x, 1), t)
    spec = np.fft.rfft(x)
    f = np.fft.rfftfreq(len(x), dt)
    w = np.full(f.shape, 2.0)
    w[0] = 1.0
    if len(x) % 2 == 0:
        w[-1] = 1.0
    band = f >= CUTOFF_HZ
    return float(np.sqrt(np.sum(w[band] * np.abs(spec[band]) ** 2)) / len(x))


def _episode(env_id, limiter=None, steps=None, **kw):
    env = gym.make(env_id, disable_env_checker=True, record_trace=True, randomize=False, **kw)
    env.reset(seed=0)
    action = env.unwrapped.params_to_action(limiter or LimiterParams.table1())
    infos = []
    while True:
        _, _, term, trunc, info = env.step(action)
        infos.append(info)
        if term or trunc or (steps and len(infos) >= steps):
            break
    return env.unwrapped.episode_trace(), infos, env.unwrapped.ticks_per_step


@pytest.fixture(scope="module")
def chattering_contact():
    """Plain admittance on the pole: a and f_hat_c both chatter, by different amounts."""
    return _episode("jerkadm/PoleContact-v0", variant="linear")


def test_vibration_term_is_the_mean_of_both_band_rms_in_their_units(chattering_contact):
    trace, infos, n = chattering_contact
    dt, keep = trace.dt, int(round(WINDOW_S / trace.dt))
    checked = 0
    for k, info in enumerate(infos):
        end = (k + 1) * n
        if end < keep:
            continue
        tau = _band_rms(trace.tau_motor[end - keep : end, trace.joints[0]], dt) / TAU_UNIT
        acc = _band_rms(trace.a_cmd[end - keep : end, 0], dt) / ACC_UNIT
        if min(tau, acc) < MIN_SHARE * (tau + acc):
            continue
        assert -info["reward_vibration"] == pytest.approx((tau + acc) / 2.0, rel=REL), f"step {k}"
        checked += 1
    assert checked >= 5  # the episode must exercise both parts


def test_a_chatter_without_f_hat_c_chatter_costs_and_vice_versa():
    """An episode that chatters in f_hat_c but not in a (current noise under the deadzone, at rest)
    costs exactly its f_hat_c part; plain admittance on the pole adds a's part on top."""
    trace, infos, n = _episode("jerkadm/HandGuide-v0", steps=6, overrides={"current_noise_std": 0.2})
    keep = int(round(WINDOW_S / trace.dt))
    end = 6 * n
    tau = _band_rms(trace.tau_motor[end - keep : end, trace.joints[0]], trace.dt)
    acc = _band_rms(trace.a_cmd[end - keep : end, 0], trace.dt)
    assert acc < 1e-3 * tau  # a is still: the deadzone (28 Nm) hides the noise from the admittance
    assert -infos[-1]["reward_vibration"] == pytest.approx(tau / TAU_UNIT / 2.0, rel=REL)


@pytest.mark.parametrize("env_id", ["jerkadm/HandGuide-v0", "jerkadm/PoleContact-v0"])
def test_responsiveness_is_the_rms_distance_to_the_ideal_proxy_in_centiradians(env_id):
    """Plain admittance: the command is the ideal proxy, so the term is -RMS(measured q -
    commanded q) / 0.01 rad over each window (the robot lags by the deadtime). In hand guiding
    p_d stays put; on the pole p_d ramps, so a proxy that took p_d's history a tick stale fails."""
    trace, infos, n = _episode(env_id, variant="linear")
    j = trace.joints[0]
    checked = 0
    for k, info in enumerate(infos):
        window = slice(k * n, (k + 1) * n)
        err = float(np.sqrt(np.mean((trace.q[window, j] - trace.q_cmd[window, 0]) ** 2)))
        if err < 1e-4:  # at rest both are ~0: nothing to check
            continue
        assert -info["reward_responsiveness"] == pytest.approx(err / ERR_UNIT, rel=REL), f"step {k}"
        checked += 1
    assert checked >= 10
