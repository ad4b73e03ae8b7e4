"""The muscle's own time scales, one home each (Eqs. 5, 13, 15, 16): the isometric rise's
time constant D_PDE,max / k_SE, the QR_M linearisation's decay rates, a QR_M release's time to
its peak velocity, and the time its oscillation needs to decay to a tolerance.  Every protocol,
study and check reads them here instead of writing its own.

Linearised about the QR_M steady state (F_SE = the load L), Eqs. 13, 15, 16 in (F_SE, v2) are
dF/dt = k_SE (v2 - v1(F)), dv2/dt = g - F / m, with dv1/dF the PDE's slope
(``model.y1_rate_slope_m_s_N``, D_PDE,max / d(L)^2 at q_AE = 1): lambda^2 + a lambda + b = 0,
a = k_SE dv1/dF (the SE relaxing through the PDE), b = k_SE / m (the spring-mass oscillation).
"""

from __future__ import annotations

import numpy as np

from . import model
from .theory import G_M_S2

PEAK_SLOW_TIME_CONSTANTS = 3.0  # overdamped: v_max is the approach's limit, 95 % after 3 tau


def isometric_time_constant_s(D_PDE_max_N_s_m, k_SE_N_m):
    """D_PDE,max / k_SE (s): the isometric rise's time constant near F_max (Eqs. 5, 13, 16:
    F_SE relaxes to F_max at the rate k_SE / d_PDE(F) -> k_SE / D_PDE,max)."""
    return D_PDE_max_N_s_m / k_SE_N_m


def qrm_rates_1_s(F_max_N, R_PDE, D_PDE_max_N_s_m, k_SE_N_m, mass_kg, load_N=None):
    """(fast, slow) decay rates (1/s, real parts) of the QR_M linearisation at its steady
    state, and whether it is overdamped (a^2 > 4 b; the module docstring)."""
    m = np.asarray(mass_kg, dtype=float)
    L = m * G_M_S2 if load_N is None else np.asarray(load_N, dtype=float)
    a = k_SE_N_m * model.y1_rate_slope_m_s_N(L, 1.0, F_max_N, D_PDE_max_N_s_m, R_PDE)
    b = k_SE_N_m / m
    disc = a * a - 4.0 * b
    over = disc > 0
    root = np.sqrt(np.where(over, disc, 0.0))
    fast = np.where(over, 0.5 * (a + root), np.sqrt(b))  # underdamped: |lambda| = sqrt(b)
    slow = np.where(over, 0.5 * (a - root), 0.5 * a)  # underdamped: Re lambda = a / 2
    return fast, slow, over


def qrm_time_to_peak_s(F_max_N, R_PDE, D_PDE_max_N_s_m, k_SE_N_m, mass_kg):
    """Time (s) from a QR_M release to the peak shortening velocity, per mass: underdamped,
    half the spring-mass period pi sqrt(m / k_SE) (the kappa_v = 1 limit, Eq. A11);
    overdamped, PEAK_SLOW_TIME_CONSTANTS slow time constants of the approach (95 % of its
    limit, which is then v_max)."""
    m = np.asarray(mass_kg, dtype=float)
    _, slow, over = qrm_rates_1_s(F_max_N, R_PDE, D_PDE_max_N_s_m, k_SE_N_m, m)
    return np.where(over, PEAK_SLOW_TIME_CONSTANTS / slow, np.pi * np.sqrt(m / k_SE_N_m))


def decay_time_s(slow_rate_1_s, tolerance):
    """Time (s) for an oscillation decaying at ``slow_rate_1_s`` to fall from 2 to
    ``tolerance`` (relative): ln(2 / tol) / rate."""
    return np.log(2.0 / tolerance) / slow_rate_1_s


def ceil_significant(x, digits=2):
    """``x`` > 0 rounded up to ``digits`` significant digits (4.964 -> 5.0, 0.9056 -> 0.91)."""
    x = float(x)
    e = int(np.floor(np.log10(x))) - (digits - 1)
    if e >= 0:
        return float(np.ceil(x / 10.0**e - 1e-9) * 10.0**e)
    return float(np.ceil(x * 10.0**-e - 1e-9) / 10.0**-e)  # / 10^|e|: 50 / 10 is 5.0 exactly


def rig_release_s(t_release_s, D_PDE_max_N_s_m, k_SE_N_m, n_time_scales, record_before_s):
    """The emulated rig's isometric pre-phase (s) before its release command: ``n_time_scales``
    x D_PDE,max / k_SE (``isometric_time_constant_s``: the force is then within
    e^-n_time_scales of its plateau), rounded up to two significant digits, at least the
    recording's pre-trigger window ``record_before_s`` and at most ``t_release_s`` (the
    paper's 3 s).  A lab holds a fast muscle tetanic no longer than it needs (fatigue); the rig
    then emulates no more of it: 20 x a mouse EDL's 0.029 s is 0.59 s, the rat's 3.2 s is cut
    to t_release_s = 3.0 s, its recordings unchanged.  ``n_time_scales`` None: t_release_s."""
    if n_time_scales is None:
        return float(t_release_s)
    t = ceil_significant(n_time_scales * isometric_time_constant_s(D_PDE_max_N_s_m, k_SE_N_m))
    return float(min(float(t_release_s), max(float(record_before_s), t)))


def qrm_convergence_horizon_s(F_max_N, R_PDE, D_PDE_max_N_s_m, k_SE_N_m, mass_kg, tolerance,
                              n_time_scales):
    """The fixed time after a QR_M release at which convergence is judged without a stop rule:
    ``n_time_scales`` times the slowest mass's decay time to ``tolerance`` (``decay_time_s``
    of the linearisation's slow rate), rounded up to two significant digits (a round time in
    the reproduction table, never shorter).  In the muscle's own time scale, so every muscle
    is judged after the same number of decay times (the rat's 3.6: 5.0 s; a mouse EDL's:
    0.91 s)."""
    _, slow, _ = qrm_rates_1_s(F_max_N, R_PDE, D_PDE_max_N_s_m, k_SE_N_m, mass_kg)
    return ceil_significant(n_time_scales * np.max(decay_time_s(slow, tolerance)))
