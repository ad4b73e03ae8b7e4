"""The states in between: quick releases against mixed loads (a mass plus a constant force).

The paper's model "predicts all contraction states in between" the isotonic (QR_F, kappa_v = 0)
and the spring-mass (kappa_v = 1) limits.  Here the CE is released against a mass m together
with a constant force F_load (Eq. 15 with F_load added to m g, ``model.rhs_qrm``), over a grid
of masses and total loads, all lanes in one batched integration.  Per condition the operating
point at the peak shortening velocity: v_max, F_CE and kappa_v there (Eq. 3).

Which limit is which (checked by the grid, not assumed): the gearing ratio at v_max is set by
how fast the load can follow the SE's recoil.  A light mass with a large constant force lets the
SE recoil before the PDE moves (kappa_v -> 1, the first velocity peak is a spring-mass peak);
a heavy mass whose weight is mostly balanced (F_load < 0, a constant assisting force) makes the
release slow and overdamped, the SE relaxes quasi-statically and the peak velocity is the
asymptote on the kappa_v = 0 hyperbola (kappa_v -> 0).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..physics import model
from ..protocols.quick_release import EVENT_VMAX, simulate_qrm
from ..physics.theory import G_M_S2, hyperbola_residual
from .sweep import first_per_lane_min


class ManifoldError(ValueError):
    """A mixed-load condition outside its physical bounds, or a failed extraction."""


def load_grid(masses_kg, load_fractions, F_max_N):
    """Grid of (mass_kg, F_load_N): every mass with every total load fraction.

    The total load m g + F_load = fraction * F_AE,max must lie in (0, F_AE,max): below zero
    the SE would go slack, at F_AE,max the CE would not shorten.  F_load may be negative
    (a constant force assisting the shortening, e.g. a counterweight's pull on a carriage).
    """
    masses_kg = np.asarray(masses_kg, dtype=float)
    fr = np.asarray(load_fractions, dtype=float)
    if np.any(masses_kg <= 0):
        raise ManifoldError(f"beyond.manifold.masses_kg must be > 0, got {masses_kg.tolist()}")
    if np.any(fr <= 0) or np.any(fr >= 1):
        raise ManifoldError(
            f"beyond.manifold.load_fractions must lie in (0, 1), got {fr.tolist()}"
        )
    M, Fr = np.meshgrid(masses_kg, fr, indexing="ij")
    M, total = M.ravel(), Fr.ravel() * F_max_N
    return M, total - M * G_M_S2  # F_load_N = total load - weight


def peak_states(res):
    """Per lane the state at the peak shortening velocity and how it was found.

    Returns (states (n, 3), t_s (n,), kind (n,) of "interior" | "asymptotic", n_minima).
    "interior": the most negative of the located velocity minima (acceleration zero, event
    ``EVENT_VMAX``); "asymptotic": no minimum faster than the end point (an overdamped
    release approaches its steady velocity monotonically), so v_max is the converged end
    state, within the convergence tolerance of the kappa_v = 0 hyperbola.
    """
    n = res.mass_kg.size
    states = res.state_end.copy()
    t_s = res.t_end_s.copy()
    kind = np.full(n, "asymptotic", dtype=object)
    sel = np.flatnonzero(res.event_kind == EVENT_VMAX)
    lane = np.asarray(res.event_mass_index)[sel]
    n_min = np.bincount(lane, minlength=n).astype(np.int64)
    # per lane its most negative minimum (of equal ones the first in event order)
    j = first_per_lane_min(lane, res.event_y[sel, 2], n)
    i = np.flatnonzero(j >= 0)
    k = sel[j[i]]
    inner = res.event_y[k, 2] <= res.state_end[i, 2]
    i, k = i[inner], k[inner]
    states[i], t_s[i], kind[i] = res.event_y[k], res.event_t[k], "interior"
    return states, t_s, kind, n_min


def manifold_points(res, muscle, t_max_s=None):
    """Operating points at v_max of a mixed-load QR_M batch (one row per condition).

    Columns: mass_kg, F_load_N, total_load_N, t_vmax_s, v_max_m_s, force_at_vmax_N,
    y1_velocity_m_s, kappa_at_vmax (Eq. 3), peak, n_velocity_minima, the relative residual
    of Eq. 7 on the point's own kappa_v hyperbola (an identity of Eqs. 3, 7, 13), the SE
    force at release, force_release_N, and ``converged`` / ``reason`` (a point that reached
    ``t_max_s`` or has kappa_v outside [0, 1) is flagged, not fatal).
    """
    states, t_s, kind, n_min = peak_states(res)
    p = res.params
    F = model.se_force_exact_N(states)  # Eq. 16
    v1 = model.y1_rate_m_s(F, p)  # Eq. 13
    v2 = states[:, 2]
    kappa = model.kappa_v(v1, v2)  # Eq. 3
    # flagged, not fatal: a point that did not converge, or whose kappa_v at v_max lies
    # outside [0, 1) (no hyperbola, Eq. 7), is a row with converged False and its reason
    reason = np.full(res.mass_kg.size, "", dtype=object)
    if t_max_s is not None:
        late = res.t_end_s >= t_max_s
        reason[late] = f"did not converge within t_max_s = {t_max_s:.6g} s"
    bad = ~np.isfinite(kappa) | (kappa < 0) | (kappa >= 1)
    for i in np.nonzero(bad)[0]:
        reason[i] = "; ".join(r for r in (reason[i], f"kappa_v at v_max = {kappa[i]:.6g} "
                                          "outside [0, 1)") if r)
    with np.errstate(invalid="ignore", divide="ignore"):
        resid = hyperbola_residual(F, v2, muscle.F_max_N, p["D_PDE_max_N_s_m"], p["R_PDE"],
                                   np.where(bad, np.nan, kappa))
    return pd.DataFrame(
        {
            "mass_kg": res.mass_kg,
            "F_load_N": p["F_load_N"],
            "total_load_N": model.qrm_load_N(p),
            "t_vmax_s": t_s,
            "v_max_m_s": v2,
            "force_at_vmax_N": F,
            "y1_velocity_m_s": v1,
            "kappa_at_vmax": kappa,
            "peak": kind,
            "n_velocity_minima": n_min,
            "hyperbola_residual": resid,
            "force_release_N": model.se_force_exact_N(res.state_release),
            "t_end_s": res.t_end_s,
            "converged": reason == "",
            "reason": reason,
        }
    )


def horizon_s(muscle, M, F_load, convergence_tol, n_time_scales):
    """The grid's integration length from the muscle's own time scales: ``n_time_scales``
    times the longest decay time ln(2 / tol) / rate_slow of the conditions' linearisations
    (``physics.timescales`` at the total load: sqrt(m / k) and D / k set the rates)."""
    from ..physics.timescales import decay_time_s, qrm_rates_1_s

    _, slow, _ = qrm_rates_1_s(muscle.F_max_N, muscle.R_PDE, muscle.D_PDE_max_N_s_m,
                               muscle.k_SE_N_m, M, M * G_M_S2 + F_load)
    return float(n_time_scales * np.max(decay_time_s(slow, convergence_tol)))


def simulate_manifold(muscle, geometry, solver, masses_kg, load_fractions, t_release_s,
                      convergence_tol, t_max_time_scales):
    """Mixed-load quick releases over the grid, one batched integration; returns points
    (conditions that do not converge within the horizon are flagged rows)."""
    M, F_load = load_grid(masses_kg, load_fractions, muscle.F_max_N)
    t_max_s = horizon_s(muscle, M, F_load, convergence_tol, t_max_time_scales)
    res = simulate_qrm(
        muscle, geometry, solver, M, t_release_s, t_max_s, [], convergence_tol=convergence_tol,
        t_max_s=t_max_s, dt_pre_s=t_release_s, F_load_N=F_load,
    )
    return manifold_points(res, muscle, t_max_s)
