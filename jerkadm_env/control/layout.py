"""The controller kernel's array layout: the rows of its state and coefficient arrays.

The numpy reference (:func:`jerkadm_env.control.admittance.step_reference`) and its compiled
twin (:mod:`jerkadm_env.control.compiled`) index the same plain arrays by these rows, so both
import them from here.
"""

from __future__ import annotations

# --- the kernel's array layout -------------------------------------------------
# State rows (each of the state shape (..., n_dof)); units in the comments.
S_Q = 0  # q_{k-1}, rad
S_V = 1  # v_{k-1}, rad/s
S_A = 2  # a_{k-1}, rad/s^2
S_PD = 3  # p_{d,k-1}, rad
S_DPD = 4  # -c2 (p_{d,k-1} - p_{d,k-2}) / T^3, rad/s^3
S_JERK = 5  # j_{k-1}, rad/s^3
S_JSTAR = 6  # j*_{k-1}, rad/s^3
S_LO = 7  # lower end of L_{k-1}, rad/s^3
S_HI = 8  # upper end of L_{k-1}, rad/s^3
S_VPREV = 9  # v_{k-2}: the velocity the last step started from, rad/s
S_APREV = 10  # a_{k-2}, rad/s^2
N_STATE = 11
#: Names of the state rows, in order.
STATE_ROWS = ("q", "v", "a", "pd", "dpd_term", "jerk", "jerk_star", "lo", "hi", "v_prev", "a_prev")

# Coefficient rows: what _set_admittance and set_limiter derive from M, B, K,
# the limiter and T (see JerkLimitedAdmittance._set_admittance).
C_DPD1 = 0  # -c2 / T^3, 1/s^3
C_E1 = 1  # -K T^2 / den / T^3, 1/s^3
C_U = 2  # T^2 / den / T^3, rad/(Nm s^3)
C_V1 = 3  # (c2 - 1) / T^2, 1/s^2
C_INV_T3 = 4  # 1 / T^3, 1/s^3
C_NEG_INV_T = 5  # -1 / T, 1/s
C_T = 6  # T, s
C_VV = 7  # -1 / (T^2 + P T), 1/s^2
C_VA = 8  # -(T + P) / (T^2 + P T), 1/s
C_VOFF = 9  # V / (T^2 + P T), rad/s^3
C_AOFF = 10  # A / T, rad/s^3
C_JA = 11  # -H / (1 + H T), 1/s
C_JOFF = 12  # Js / (1 + H T), rad/s^3
C_J = 13  # J, rad/s^3
C_JY = 14  # J_y, rad/s^3
N_COEFFS = 15

# The controller's tally (JerkLimitedAdmittance.tally, int64): the steps since its reset and, of
# them, those taken by the empty-L_k rule. Compiled windows add to it in place.
TALLY_STEPS = 0
TALLY_EMPTY = 1
N_TALLY = 2
# The experiment's clock (Experiment.clock, int64): the ticks run so far and the episode's ticks.
CLOCK_K = 0
CLOCK_TICKS = 1

#: Variant codes of the kernel.
VARIANT_CODES = {"proposed": 0, "simple": 1, "linear": 2}
#: Status of a step that met a non-finite input or command (the state is untouched).
STEP_NONFINITE = -1
