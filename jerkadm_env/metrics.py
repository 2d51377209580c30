"""Vibration, responsiveness, contact and safety: pure functions of traces.

The vibration metric
--------------------
The paper judges vibration by eye and ear in the time traces of the motor
torque f_hat_c = k_c c and of the commanded acceleration a (Figs. 8-10):
the robot's own motion (a hand pushing, a slow approach) lies below a few Hz,
the chatter the jerk limiter suppresses lies at tens of Hz. jerkadm measures
vibration as the **band-limited RMS above** ``CHATTER_CUTOFF_HZ`` (10 Hz),
up to the Nyquist frequency of the 2 ms control period (250 Hz): the RMS of
the part of the signal whose spectrum lies in that band (Parseval on the
real FFT of the segment, unwindowed, so that the figure equals the
time-domain RMS of the ideally band-passed signal).
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "CHATTER_CUTOFF_HZ",
    "VIBRATION_CUTOFF_HZ",
    "band_rms",
    "detrend_linear",
    "contact_losses",
    "spectral_centroid",
]

#: Lower edge of the band in which the metrics (and the paper's figures) measure chatter, Hz (see
#: module doc). The env's reward looks lower (``DEFAULT_REWARD_VIBRATION_CUTOFF_HZ``, 2 Hz).
CHATTER_CUTOFF_HZ = 10.0
#: The old name of ``CHATTER_CUTOFF_HZ``.
VIBRATION_CUTOFF_HZ = CHATTER_CUTOFF_HZ
#: Contact shorter or gaps shorter than this many ticks are merged (debounce).
CONTACT_DEBOUNCE_TICKS = 2


def detrend_linear(x: np.ndarray) -> np.ndarray:
    """``x`` minus its least-squares straight line along axis 0."""
    x = np.asarray(x, dtype=np.float64)
    n = x.shape[0]
    t = np.arange(n, dtype=np.float64) - (n - 1) / 2.0
    t = t[(...,) + (None,) * (x.ndim - 1)]
    mean = x.mean(axis=0)
    slope = (t * (x - mean)).sum(axis=0) / max(float((t * t).sum()), 1e-300)
    return x - mean - slope * t


def band_rms(
    x: np.ndarray,
    dt: float,
    f_lo: float = CHATTER_CUTOFF_HZ,
    f_hi: float | None = None,
    *,
    detrend: str = "mean",
) -> np.ndarray:
    """RMS of the part of ``x`` whose frequency lies in [f_lo, f_hi] Hz.

    Args:
        x: samples along axis 0, shape (n,) or (n, ...); any unit.
        dt: sample period, s.
        f_lo: lower band edge, Hz.
        f_hi: upper band edge, Hz (default: Nyquist).
        detrend: "mean" removes the mean; "linear" also a straight-line
            trend, so that a slow ramp inside a short window (shorter than
            1/f_lo) is not counted as vibration.

    Returns:
        The band RMS per trailing index, in the unit of ``x``; 0 for fewer
        than 2 samples.
    """
    x = np.asarray(x, dtype=np.float64)
    n = x.shape[0]
    if n < 2:
        return np.zeros(x.shape[1:])
    if detrend == "linear":
        x = detrend_linear(x)
    elif detrend == "mean":
        x = x - x.mean(axis=0)
    else:
        raise ValueError(f"detrend must be 'mean' or 'linear', got {detrend!r}")
    spec = np.fft.rfft(x, axis=0)
    freqs = np.fft.rfftfreq(n, dt)
    hi = np.inf if f_hi is None else f_hi
    band = (freqs >= f_lo) & (freqs <= hi)
    # one-sided power: double every bin but DC and (for even n) Nyquist
    weight = np.full(freqs.shape, 2.0)
    weight[0] = 1.0
    if n % 2 == 0:
        weight[-1] = 1.0
    power = (weight * band)[(...,) + (None,) * (x.ndim - 1)] * np.abs(spec) ** 2
    return np.sqrt(power.sum(axis=0)) / n


def spectral_centroid(x: np.ndarray, dt: float, f_lo: float = CHATTER_CUTOFF_HZ) -> np.ndarray:
    """Power-weighted mean frequency of ``x`` above ``f_lo``, Hz (0 where there is no power)."""
    x = np.asarray(x, dtype=np.float64)
    n = x.shape[0]
    if n < 2:
        return np.zeros(x.shape[1:])
    spec = np.abs(np.fft.rfft(x - x.mean(axis=0), axis=0)) ** 2
    freqs = np.fft.rfftfreq(n, dt)
    band = (freqs >= f_lo)[(...,) + (None,) * (x.ndim - 1)]
    power = spec * band
    total = power.sum(axis=0)
    fr = freqs[(...,) + (None,) * (x.ndim - 1)]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(total > 0, (power * fr).sum(axis=0) / np.where(total > 0, total, 1.0), 0.0)


def contact_losses(contact: np.ndarray, debounce: int = CONTACT_DEBOUNCE_TICKS) -> int:
    """Number of times contact was lost after it was first made (bounces).

    Gaps of fewer than ``debounce`` ticks are not counted (numerical chatter of
    the contact solver).
    """
    c = np.asarray(contact, dtype=bool)
    if not c.any():
        return 0
    c = c[int(np.argmax(c)) :]
    losses = 0
    gap = 0
    for touching in c:
        if touching:
            if gap >= debounce:
                losses += 1
            gap = 0
        else:
            gap += 1
    if gap >= debounce:
        losses += 1  # the run ended out of contact
    return losses
