"""Stiffness of a QR_M condition, predicted from its parameters before any integration.

Linearised about the steady state (F_SE = the load L, dy2/dt = v_ss on the kappa_v = 0
hyperbola), the QR_M system of Eqs. 13, 15, 16 in (F_SE, v2) is

    dF/dt = k_SE (v2 - v1(F)),   dv2/dt = g - F / m,   dv1/dF = D_PDE,max / d_PDE(F)^2

(Eq. 13 with Eq. 5: d/dF [(F - F_max) / d(F)] = D / d^2), so its eigenvalues solve
lambda^2 + a lambda + b = 0 with a = k_SE D / d(L)^2 (the SE relaxing through the PDE) and
b = k_SE / m (the spring-mass oscillation).  Overdamped (a^2 > 4 b): a fast rate
(a + sqrt(a^2 - 4b)) / 2 and a slow one (a - sqrt(a^2 - 4b)) / 2; the run lasts ~ ln(1/tol)
slow time constants while an explicit Runge-Kutta method must keep h |lambda_fast| below its
stability limit (Dormand-Prince 5(4): ~3.3 on the negative real axis).  Their ratio predicts
the explicit step count: stiff = more steps than ``solver.stiff_steps`` (QR_M lanes and
pre-phases then run on Radau; the compiled sweep kernel, which has none, refuses more than
``solver.max_steps`` at parse time).
"""

from __future__ import annotations

import numpy as np

from ..physics.theory import G_M_S2

DOPRI5_STABILITY = 3.3  # |h lambda| limit of Dormand-Prince 5(4) on the negative real axis


def eigenrates_1_s(F_max_N, R_PDE, D_PDE_max_N_s_m, k_SE_N_m, mass_kg, load_N=None):
    """(fast, slow) decay rates (1/s, real parts) of the QR_M linearisation at its steady
    state, and whether it is overdamped (see the module docstring)."""
    m = np.asarray(mass_kg, dtype=float)
    L = m * G_M_S2 if load_N is None else np.asarray(load_N, dtype=float)
    d = D_PDE_max_N_s_m * ((1.0 - R_PDE) * L / F_max_N + R_PDE)  # Eq. 5 at F = L
    a = k_SE_N_m * D_PDE_max_N_s_m / d**2
    b = k_SE_N_m / m
    disc = a * a - 4.0 * b
    over = disc > 0
    root = np.sqrt(np.where(over, disc, 0.0))
    fast = np.where(over, 0.5 * (a + root), np.sqrt(b))  # underdamped: |lambda| = sqrt(b)
    slow = np.where(over, 0.5 * (a - root), 0.5 * a)  # underdamped: Re lambda = a / 2
    return fast, slow, over


def predicted_steps(F_max_N, R_PDE, D_PDE_max_N_s_m, k_SE_N_m, mass_kg, t_max_s,
                    convergence_tol, t_release_s=0.0, load_N=None):
    """Explicit Dormand-Prince steps a QR_M condition needs at least (stability bound only):
    the isometric pre-phase (rate k_SE / D_PDE,max near F_max, ``t_release_s`` long) plus the
    run after release until its oscillation has decayed to ``convergence_tol`` (or
    ``t_max_s``) at the fast rate's stability limit.  ``convergence_tol`` None (or 0)
    means no convergence stop (a run to the fixed horizon ``t_max_s``)."""
    fast, slow, _ = eigenrates_1_s(F_max_N, R_PDE, D_PDE_max_N_s_m, k_SE_N_m, mass_kg, load_N)
    if convergence_tol:
        t_run = np.minimum(t_max_s, np.log(2.0 / convergence_tol) / slow)
    else:
        t_run = np.broadcast_to(np.asarray(t_max_s, dtype=float), np.shape(fast))
    return (predicted_prephase_steps(k_SE_N_m, D_PDE_max_N_s_m, t_release_s)
            + fast * t_run / DOPRI5_STABILITY)


def predicted_prephase_steps(k_SE_N_m, D_PDE_max_N_s_m, t_hold_s):
    """Explicit steps of the isometric pre-phase (held CE): F_SE relaxes to F_max at the rate
    k_SE / d_PDE(F) -> k_SE / D_PDE,max (Eqs. 5, 13), for ``t_hold_s``."""
    return np.asarray(k_SE_N_m / D_PDE_max_N_s_m * t_hold_s) / DOPRI5_STABILITY


def stiffness_message(name, k_SE_N_m, D_PDE_max_N_s_m, mass_kg, n_steps, limit,
                      key="solver.stiff_steps"):
    """The error text for a condition predicted stiff: what, how stiff, what to change."""
    return (
        f"{name}: QR_M mass_kg={mass_kg:.6g} is stiff: k_SE/D_PDE,max = "
        f"{k_SE_N_m / D_PDE_max_N_s_m:.4g} 1/s; the explicit solver needs >= {n_steps:.3g} "
        f"steps ({key} = {limit}); lower muscles.{name}.k_SE_N_m, use heavier masses, or "
        f"raise {key}"
    )
