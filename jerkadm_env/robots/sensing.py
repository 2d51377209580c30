"""The force estimate of eq. (34), from motor current and a gravity model.

    f_hat_c = k_c c                                   (34a)
    f       = dzn_[-F, F](-f_hat_c + f_g(q_s))        (34b)

c is the motor current (A) that getActualCurrent reports (ERRATA item 5),
k_c the estimated torque constant (Nm/A), q_s the measured joint angle (rad,
getActualQ), f_g(q) the gravity torque (Nm) that the motors must supply to
hold the arm at q, and F the per-joint deadzone (Nm). The deadzone hides the
current noise and the torque spent on the arm's own inertia and friction.

The estimator can add seeded Gaussian noise to the current (a real UR's
current readings are noisy) and a calibration error to the gravity model
(the paper's f_g comes from "precalibrated weight distribution").
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

__all__ = ["ForceEstimator", "deadzone", "seeded_generator"]

#: Current-noise samples drawn from the generator at once (readings).
NOISE_BLOCK = 1024


def seeded_generator(seed: int, reuse: np.random.Generator | None = None) -> np.random.Generator:
    """``np.random.default_rng(seed)``, or ``reuse`` set to that state (the same stream, the same object).

    A compiled window that holds a generator keeps holding it when the next episode reseeds it.
    """
    if reuse is None:
        return np.random.default_rng(seed)
    if type(reuse.bit_generator) is not np.random.PCG64:
        raise TypeError(f"reuse must be a PCG64 Generator (default_rng's), got {type(reuse.bit_generator).__name__}")
    reuse.bit_generator.state = np.random.PCG64(seed).state
    return reuse


def deadzone(x: np.ndarray, width: np.ndarray) -> np.ndarray:
    """dzn_[-F, F](x) of eq. (2): x - proj_[-F, F](x) (same units as x)."""
    return x - np.minimum(np.maximum(x, -width), width)


class ForceEstimator:
    """Eq. (34) for all joints of a robot.

    Args:
        torque_constants: k_c per joint, Nm/A (the paper's estimates for UR3e
            are 18, 18, 9.5, 4, 4, 4).
        deadzone: F per joint, Nm (scalar or per joint).
        gravity: callable q (rad) -> gravity torque f_g(q) (Nm): a
            :class:`jerkadm_env.robots.gravity.GravityModel` (the robot description,
            for the simulator and a real robot alike; the compiled tick needs
            one) or any other callable.
        current_noise_std: standard deviation of additive Gaussian current
            noise, A (scalar or per joint; 0 disables it).
        gravity_scale: multiplicative calibration error of the gravity model,
            dimensionless (1 = exact; scalar or per joint).
        rng: the random generator for the noise (seeded by the caller).
    """

    def __init__(
        self,
        torque_constants: np.ndarray,
        deadzone: float | np.ndarray,
        gravity: Callable[[np.ndarray], np.ndarray],
        *,
        current_noise_std: float | np.ndarray = 0.0,
        gravity_scale: float | np.ndarray = 1.0,
        rng: np.random.Generator | None = None,
    ) -> None:
        self.torque_constants = np.asarray(torque_constants, dtype=np.float64)
        n = self.torque_constants.shape[-1]
        self.deadzone = np.broadcast_to(np.asarray(deadzone, dtype=np.float64), (n,)).copy()
        self.current_noise_std = np.broadcast_to(np.asarray(current_noise_std, dtype=np.float64), (n,)).copy()
        self.gravity_scale = np.broadcast_to(np.asarray(gravity_scale, dtype=np.float64), (n,)).copy()
        for name, arr in (
            ("torque_constants", self.torque_constants),
            ("deadzone", self.deadzone),
            ("current_noise_std", self.current_noise_std),
            ("gravity_scale", self.gravity_scale),
        ):
            if not (np.isfinite(arr).all() and (arr >= 0).all()):
                raise ValueError(f"{name} must be finite and non-negative, got {arr!r}")
        if (self.torque_constants == 0).any():
            raise ValueError("torque_constants must be positive")
        self.gravity = gravity
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self._noisy = bool((self.current_noise_std > 0).any())
        # the block drawn, refilled in place (a compiled window draws into it too: :meth:`noise_block`)
        self._noise = np.zeros((NOISE_BLOCK if self._noisy else 0, n))
        self._noise_pos = np.full(1, len(self._noise), dtype=np.int64)  # [the next row]: at the end, none drawn yet
        self._scaled = bool((self.gravity_scale != 1.0).any())

    def measured_current(self, current: np.ndarray) -> np.ndarray:
        """The current as read, with the configured noise added, A.

        The noise is drawn from ``rng`` in blocks of ``NOISE_BLOCK`` readings
        (the same sequence as one draw per reading, and cheaper per tick).
        """
        if not self._noisy:
            return np.asarray(current, dtype=np.float64)
        return current + self.noise_rows(1)[0]

    @property
    def noisy(self) -> bool:
        """Whether the readings carry current noise (a standard deviation above 0 somewhere)."""
        return self._noisy

    def noise_block(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(block, position, std): the noise state a compiled window draws from itself, with ``rng``.

        ``block`` (NOISE_BLOCK, joints) holds the noise drawn, A; ``position`` [the next row] (the
        block's end before the first draw); a new block is ``rng.standard_normal`` of its shape
        times ``std``, in place (:func:`jerkadm_env.envs.measure.noise_window` does the same
        compiled). Both ways take the same sequence from the same state.
        """
        return self._noise, self._noise_pos, self.current_noise_std

    def noise_rows(self, n: int) -> np.ndarray:
        """The next ``n`` readings' current noise, A, shape (n, joints).

        The same sequence whether taken one reading at a time or a window at once (read it, do not
        write, and use it before the next call: it may be a view of the block, which is refilled in place).
        """
        width = self.current_noise_std.shape[0]
        if not self._noisy:
            return np.zeros((n, width))
        pos, end = self._noise_pos, len(self._noise)
        nxt = int(pos[0])
        if nxt + n <= end:  # inside the block: a view
            pos[0] = nxt + n
            return self._noise[nxt : nxt + n]
        out = np.empty((n, width))
        done = 0
        while done < n:
            if nxt >= end:
                self.rng.standard_normal(out=self._noise)
                self._noise *= self.current_noise_std
                nxt = 0
            take = min(n - done, end - nxt)
            out[done : done + take] = self._noise[nxt : nxt + take]
            nxt += take
            done += take
        pos[0] = nxt
        return out

    def estimate(self, current: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return (f, f_hat_c): the admittance input f (Nm) and the motor torque estimate k_c c (Nm).

        Args:
            current: motor currents c, A (getActualCurrent).
            q: measured joint angles q_s, rad (getActualQ).
        """
        tau_motor = self.torque_constants * self.measured_current(current)  # (34a)
        raw = self.gravity(q)
        if self._scaled:
            raw = raw * self.gravity_scale
        raw -= tau_motor
        return deadzone(raw, self.deadzone), tau_motor  # (34b)
