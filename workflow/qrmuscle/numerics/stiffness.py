"""Stiffness of a QR_M condition, predicted from its parameters before any integration.

The QR_M linearisation's rates come from ``physics.timescales.qrm_rates_1_s`` (its module
docstring derives them: a = k_SE dv1/dF, the SE relaxing through the PDE, b = k_SE / m).
Overdamped (a^2 > 4 b): a fast rate
(a + sqrt(a^2 - 4b)) / 2 and a slow one (a - sqrt(a^2 - 4b)) / 2; the run lasts ~ ln(1/tol)
slow time constants while an explicit Runge-Kutta method must keep h |lambda_fast| below its
stability limit (Dormand-Prince 5(4): ~3.3 on the negative real axis).  Their ratio predicts
the explicit step count: stiff = more steps than ``solver.stiff_steps`` (QR_M lanes then
run on Radau; the compiled sweep kernel, which has none, refuses more than
``solver.max_steps`` at parse time).  The isometric pre-phase before the release is not
integrated (its closed form, ``theory.isometric_se_extension_N``), so it costs no steps.
"""

from __future__ import annotations

import numpy as np

from ..physics.timescales import decay_time_s, qrm_rates_1_s

DOPRI5_STABILITY = 3.3  # |h lambda| limit of Dormand-Prince 5(4) on the negative real axis


def predicted_steps(F_max_N, R_PDE, D_PDE_max_N_s_m, k_SE_N_m, mass_kg, t_max_s,
                    convergence_tol, load_N=None):
    """Explicit Dormand-Prince steps a QR_M condition needs at least (stability bound only):
    the run after release until its oscillation has decayed to ``convergence_tol`` (or
    ``t_max_s``) at the fast rate's stability limit.  ``convergence_tol`` None (or 0)
    means no convergence stop (a run to the fixed horizon ``t_max_s``)."""
    fast, slow, _ = qrm_rates_1_s(F_max_N, R_PDE, D_PDE_max_N_s_m, k_SE_N_m, mass_kg, load_N)
    if convergence_tol:
        t_run = np.minimum(t_max_s, decay_time_s(slow, convergence_tol))
    else:
        t_run = np.broadcast_to(np.asarray(t_max_s, dtype=float), np.shape(fast))
    return fast * t_run / DOPRI5_STABILITY


def stiffness_message(name, k_SE_N_m, D_PDE_max_N_s_m, mass_kg, n_steps, limit,
                      key="solver.stiff_steps"):
    """The error text for a condition predicted stiff: what, how stiff, what to change."""
    return (
        f"{name}: QR_M mass_kg={mass_kg:.6g} is stiff: k_SE/D_PDE,max = "
        f"{k_SE_N_m / D_PDE_max_N_s_m:.4g} 1/s; the explicit solver needs >= {n_steps:.3g} "
        f"steps ({key} = {limit}); lower muscles.{name}.k_SE_N_m, use heavier masses, or "
        f"raise {key}"
    )
