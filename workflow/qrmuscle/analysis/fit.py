"""lmfit fits of the Hill hyperbola, Eq. 7 with kappa_v = 0 and F_AE,max fixed (as the paper)."""

from __future__ import annotations

import numpy as np

from ..physics.theory import hyperbola_force_N, hyperbola_velocity_m_s

# A parameter whose estimate lies within this relative distance of a bound is "at the bound".
AT_BOUND_REL = 1e-6
# A simulation-in-the-loop fit (structure, lever) describes its data when the residual variance
# is at most twice the data's own noise (reduced chi^2 <= REDCHI_MAX).
REDCHI_MAX = 2.0


def at_bound_names(values_bounds, rel=AT_BOUND_REL) -> str:
    """Names of the parameters whose value ends within ``rel`` (relative to the bound, or to
    the bound interval where the bound is 0) of a bound, joined by ``;``; empty if none.

    values_bounds: {name: (value, lower, upper)}.
    """
    names = []
    for name, (value, lo, hi) in values_bounds.items():
        width = abs(hi - lo)
        for b in (lo, hi):
            scale = abs(b) if b != 0 else width
            if np.isfinite(b) and abs(value - b) <= rel * scale:
                names.append(name)
                break
    return ";".join(names)


def fit_quality(success, values_bounds, n_points, n_free, r_squared, r_squared_min,
                at_bound_rel=AT_BOUND_REL):
    """Whether a fit is a result (issue 10): lmfit success, no parameter at a bound, at least
    one degree of freedom and R^2 above ``r_squared_min``; ``at_bound_rel``: how close to a
    bound (relative) counts as at it.

    Returns {at_bound, dof, trusted, trust_reason}; ``trust_reason`` names every failed
    condition ("" for a trusted fit), so tables and figures can say why instead of a number.
    """
    at_bound = at_bound_names(values_bounds, at_bound_rel)
    dof = int(n_points) - int(n_free)
    reasons = []
    if not success:
        reasons.append("fit did not converge")
    if at_bound:
        reasons.append(f"at bound: {at_bound}")
    if dof < 1:
        reasons.append(f"dof = {dof}")
    if not (np.isfinite(r_squared) and r_squared > r_squared_min):
        reasons.append(f"R^2 = {r_squared:.3g} <= {r_squared_min:g}")
    return {"at_bound": at_bound, "dof": dof, "trusted": not reasons,
            "trust_reason": "; ".join(reasons)}


def _eq7_velocity(force_N, D_PDE_max_N_s_m, R_PDE, F_max_N, kappa_v):
    return hyperbola_velocity_m_s(force_N, F_max_N, D_PDE_max_N_s_m, R_PDE, kappa_v)  # Eq. 7


def fit_hyperbola(force_N, velocity_m_s, F_max_N, D_PDE_max_init_N_s_m, R_PDE_init,
                  D_PDE_max_bounds_N_s_m, R_PDE_bounds, r_squared_min, kappa_v=0.0,
                  vary_F_max=False):
    """Fit v(F) of Eq. 7 to operating points; D_PDE,max and R_PDE free within bounds
    (``*_init``: start values; ``*_bounds``: (low, high)).

    Velocity is the dependent variable, ``force_N`` the independent one.  The callers pass
    the *measured* force of each operating point (``force_velocity``: the recorded F_CE at the
    QR_F read-out, the recorded F_CE at v_max in QR_M; the simulated F_SE for the numerical
    model), not the set load F_ext or the weight m g: the paper's Fig. 4 caption extracts
    "velocity and force at this time index", and at v_max F_CE = m g only where the load's
    acceleration vanishes (true for the model, not for a rig whose sensor and wire have mass).
    Returns a dict with estimates, standard errors (NaN when lmfit cannot estimate them),
    R^2 = 1 - SS_res/SS_tot of the velocities, the point count and the fit's quality
    (``fit_quality``: at_bound, dof, trusted, trust_reason).  ``r_squared_force_axis`` reads
    the same fitted curve along the other axis: 1 - SS_res/SS_tot of the forces, the
    residual of each point being its force minus Eq. 7's force at its velocity (the paper
    quotes an R^2 for its Eq. 7 fits without saying along which axis: reported, never
    judged).
    """
    F = np.asarray(force_N, dtype=float)
    v = np.asarray(velocity_m_s, dtype=float)
    from lmfit import Model  # imported here: 1 s that jobs which do not fit need not pay

    model = Model(_eq7_velocity, independent_vars=["force_N"])
    params = model.make_params()
    params["D_PDE_max_N_s_m"].set(value=D_PDE_max_init_N_s_m, min=D_PDE_max_bounds_N_s_m[0],
                                  max=D_PDE_max_bounds_N_s_m[1])
    params["R_PDE"].set(value=R_PDE_init, min=R_PDE_bounds[0], max=R_PDE_bounds[1])
    params["F_max_N"].set(value=F_max_N, vary=vary_F_max, min=0.5 * F_max_N, max=2.0 * F_max_N)
    params["kappa_v"].set(value=kappa_v, vary=False)
    result = model.fit(v, params, force_N=F)
    resid = v - result.best_fit
    ss_res = float(np.sum(resid**2))
    ss_tot = float(np.sum((v - v.mean()) ** 2))
    p = result.params
    r_squared = 1.0 - ss_res / ss_tot if ss_tot > 0 else np.nan
    F_curve = hyperbola_force_N(v, p["F_max_N"].value, p["D_PDE_max_N_s_m"].value,
                                p["R_PDE"].value, kappa_v)  # Eq. 7 solved for F
    ss_tot_F = float(np.sum((F - F.mean()) ** 2))
    r_squared_F = (1.0 - float(np.sum((F - F_curve) ** 2)) / ss_tot_F if ss_tot_F > 0
                   else np.nan)
    bounds = {"D_PDE_max_N_s_m": (p["D_PDE_max_N_s_m"].value, *D_PDE_max_bounds_N_s_m),
              "R_PDE": (p["R_PDE"].value, *R_PDE_bounds)}
    if vary_F_max:
        bounds["F_max_N"] = (p["F_max_N"].value, 0.5 * F_max_N, 2.0 * F_max_N)
    quality = fit_quality(result.success, bounds, len(v), len(bounds), r_squared, r_squared_min)

    def err(name):
        e = p[name].stderr
        return float(e) if e is not None and np.isfinite(e) else np.nan

    return {
        "D_PDE_max_N_s_m": float(p["D_PDE_max_N_s_m"].value),
        "R_PDE": float(p["R_PDE"].value),
        "F_max_N": float(p["F_max_N"].value),
        "D_stderr": err("D_PDE_max_N_s_m"),
        "R_stderr": err("R_PDE"),
        "F_max_stderr": err("F_max_N") if vary_F_max else 0.0,
        "F_max_free": bool(vary_F_max),
        "r_squared": r_squared,
        "r_squared_force_axis": r_squared_F,
        "rmse_m_s": float(np.sqrt(ss_res / max(len(v), 1))),
        "n_points": int(len(v)),
        "success": bool(result.success),
        **quality,
    }


# the flags of a points table that make a row no operating point of Eq. 7 (left out of the
# fits, counted): a negative force is no tension (rig.negative_tension); a QR_F point whose
# read-out window shows the SE slack or the force off the load (extract_recordings.
# qrf_read_out_flags) is no point of the isotonic (kappa_v = 0) relation
EXCLUDING_FLAGS = ("negative_tension", "read_out_flagged")


def left_out(points) -> dict:
    """{flag: number of rows it flags} for the EXCLUDING_FLAGS a points table has."""
    return {c: int(points[c].astype(bool).sum()) for c in EXCLUDING_FLAGS if c in points}


def fit_points(points):
    """The rows of a points table the fits use: none of EXCLUDING_FLAGS set."""
    keep = np.ones(len(points), dtype=bool)
    for c in EXCLUDING_FLAGS:
        if c in points:
            keep &= ~points[c].to_numpy(dtype=bool)
    return points[keep].reset_index(drop=True)


def force_velocity(points):
    """(force_N, velocity_m_s) arrays of a points table: QR_F points or QR_M F(v_max)."""
    if "v_max_m_s" in points:
        return points["force_at_vmax_N"].to_numpy(), points["v_max_m_s"].to_numpy()
    return points["force_N"].to_numpy(), points["velocity_m_s"].to_numpy()


def fit_table(datasets, par, fit_cfg, free_F_max=()):
    """One row per dataset: Eq. 7 fit with kappa_v = 0 and F_AE,max fixed at its nominal
    value (a second row ``<name>_Ffree`` for each name in ``free_F_max``), started at the
    nominal damper parameters."""
    import pandas as pd

    rows = []
    for name, pts in datasets.items():
        F, v = force_velocity(pts)
        for free in (False, True) if name in free_F_max else (False,):
            r = fit_hyperbola(
                F, v, float(par["F_max_N"]), float(par["D_PDE_max_N_s_m"]), float(par["R_PDE"]),
                fit_cfg["D_bounds_N_s_m"], fit_cfg["R_bounds"], fit_cfg["r_squared_min"],
                vary_F_max=free,
            )
            rows.append({"dataset": name + ("_Ffree" if free else ""), **r})
    return pd.DataFrame(rows)


def seed_fit_table(datasets, par, fit_cfg):
    """Eq. 7 fits of each dataset, one per seed (points with a ``seed`` column, one row per
    (dataset, seed); the report judges hardware rows on the median over seeds)."""
    import pandas as pd

    parts = []
    for name, pts in datasets.items():
        for seed, g in pts.groupby("seed", sort=True):
            t = fit_table({name: g}, par, fit_cfg)
            t.insert(1, "seed", int(seed))
            parts.append(t)
    return pd.concat(parts, ignore_index=True)


def hyperbola_start(force_N, velocity_m_s, F_max_N, D_PDE_max_bounds_N_s_m, R_PDE_bounds):
    """Start values (D_PDE,max, R_PDE) for a fit to points of unknown muscles.

    Eq. 7 is linear in Hill's A and B: -F v = A v + B (F_AE,max - F); their least-squares
    values give R_PDE = A/(A + F_AE,max) (Eq. 11) and D_PDE,max = (A + F_AE,max)/B (Eq. 12,
    kappa_v = 0).  Where they are not positive (too few or too scattered points) the start is
    R_PDE = 0.2 and the D_PDE,max whose unloaded speed B F_AE,max / A is the fastest point.
    Both are clipped into the fit bounds.
    """
    from ..physics.theory import derive_pde_parameters

    F = np.asarray(force_N, dtype=float)
    v = np.asarray(velocity_m_s, dtype=float)
    M = np.column_stack([v, F_max_N - F])
    (A, B), *_ = np.linalg.lstsq(M, -F * v, rcond=None)  # Eq. 7 rearranged
    if A > 0 and B > 0:
        R, D = derive_pde_parameters(F_max_N, A, B, 0.0)  # Eqs. 11-12
    else:
        R = 0.2
        D = F_max_N / (R * max(float(np.max(np.abs(v))), 1e-12))  # v(F=0) = -F_max/(D R)
    return (float(np.clip(D, *D_PDE_max_bounds_N_s_m)), float(np.clip(R, *R_PDE_bounds)))
