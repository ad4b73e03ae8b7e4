"""Integrator benchmark: the batched DOPRI5 (``integrate.solve_batch``) against a SciPy loop.

The timed problem, the same for every method: QR_M after release (Eqs. 13, 15 with the SE
kink of Eq. 16) of one muscle from its isometric release state, one condition per mass,
integrated over a fixed window that holds every mass's first velocity minimum (the peak,
v_max), with v_max located as an event (the acceleration g - F_SE/m rises through 0).

* ``project``: all conditions in one call of the compiled QR_M kernel (``qrm_kernel``, the
  path the large sweeps take: the same Dormand-Prince 5(4), controller and events as
  ``solve_batch``, per lane, compiled by numba; its one-off compilation is timed separately);
* ``project_numpy``: all conditions in one ``solve_batch`` call (the generic numpy batch that
  the pipeline's protocols use), the SE kink as a terminal mode-switch event;
* ``solve_ivp_rk45``: SciPy's ``solve_ivp`` (RK45, the same Dormand-Prince pair), one call per
  condition with a v_max event, the kink left inside a plain-float right-hand side;
* reference: SciPy's DOP853 at rtol = atol = 1e-12, piecewise between located SE switches, run
  outside the timed region.

Wall times are the best of ``repeats`` runs (the machine is shared; the minimum is the least
disturbed run).  Errors are relative v_max errors against the reference, on at most
``max_reference`` evenly spaced conditions of each run (a lane's result does not depend on its
neighbours, so a subset measures the error of every size).
"""

from __future__ import annotations

import time

import numpy as np
from scipy.integrate import solve_ivp

from ..numerics import qrm_kernel
from ..physics import model
from ..numerics.integrate import Events, solve_batch
from ..protocols.quick_release import se_switch_g, switch_mode, isometric_prephase, lane_params
from .sweep import sweep_masses_kg as benchmark_masses_kg  # masses over the weight limit's range
from ..physics.theory import G_M_S2

COLUMNS = ("method", "n_conditions", "wall_s", "per_condition_s", "max_rel_err_vmax")
REFERENCE_TOL = 1e-12


def release_state(muscle, geometry, t_release_s):
    """State [y1, u, v2] at release (one lane of the isometric pre-phase), v2 = 0."""
    return isometric_prephase(muscle, geometry, t_release_s, 1)[0][0].copy()


def _vmax_events(t, y, p):
    g = np.empty((y.shape[0], 2))
    g[:, 0] = se_switch_g(y, p)  # SE kink (Eq. 16): terminal, switches the mode
    g[:, 1] = model.se_force_state_N(y, p) - p["mass_kg"] * G_M_S2  # accel. zero: v minimum
    return g


VMAX_EVENTS = Events(
    fun=_vmax_events, direction=(-1, -1), terminal=(True, False), on_terminal=switch_mode
)


def project_vmax_m_s(muscle, geometry, solver, y_release, masses_kg, window_s):
    """v_max per mass (most negative located velocity minimum), all masses in one batch."""
    masses_kg = np.asarray(masses_kg, dtype=float)
    n = masses_kg.size
    p = lane_params(muscle, geometry, n, mass_kg=masses_kg)
    res = solve_batch(
        model.rhs_qrm, 0.0, np.tile(y_release, (n, 1)), window_s, p, solver.rtol, solver.atol,
        events=VMAX_EVENTS, max_steps=solver.max_steps,
    )
    if np.any(res.status != 1):
        bad = int(np.nonzero(res.status != 1)[0][0])
        raise RuntimeError(f"benchmark lane mass_kg={masses_kg[bad]:.6g}: {res.message[bad]}")
    return lane_minima(res.event_lane, res.event_y[:, 2], n, res.event_index == 1)


def kernel_vmax_m_s(muscle, solver, y_release, masses_kg, window_s):
    """v_max per mass from the compiled QR_M kernel (``qrm_kernel``, what the sweeps use)."""
    r = qrm_kernel.qrm_lanes(muscle, y_release, masses_kg, window_s, solver.rtol, solver.atol,
                             max_steps=solver.max_steps)
    if np.any(r["status"] != 1):
        bad = int(np.nonzero(r["status"] != 1)[0][0])
        raise RuntimeError(f"benchmark lane mass_kg={masses_kg[bad]:.6g}: tolerance not met")
    return r["y_vmax"][:, 2]


def lane_minima(lane, values, n, select):
    """Per-lane minimum of the selected event values (NaN for a lane without any)."""
    out = np.full(n, np.inf)
    np.minimum.at(out, lane[select], values[select])
    return np.where(np.isfinite(out), out, np.nan)


def _scalar_constants(muscle):
    return (muscle.q_AE * muscle.F_max_N, muscle.F_max_N, muscle.D_PDE_max_N_s_m, muscle.R_PDE,
            muscle.k_SE_N_m)


def _qrm_rhs_float(F_AE, F_max, D_max, R, k, mass):
    """Plain-float QR_M right-hand side with the kink inside (fastest reasonable SciPy use)."""

    def rhs(t, y):
        F = y[1] if y[1] > 0.0 else 0.0  # Eq. 16
        v1 = (F - F_AE) / (D_max * ((1.0 - R) * F / F_max + R))  # Eqs. 5, 13
        return [v1, k * (y[2] - v1), G_M_S2 - F / mass]  # Eq. 15

    return rhs


def solve_ivp_vmax_m_s(muscle, y_release, masses_kg, window_s, rtol, atol):
    """v_max per mass by one ``solve_ivp`` RK45 call per mass with a v_max event."""
    c = _scalar_constants(muscle)
    out = np.empty(len(masses_kg))
    for i, m in enumerate(np.asarray(masses_kg, dtype=float)):
        mg = m * G_M_S2

        def vmin(t, y, mg=mg):
            return (y[1] if y[1] > 0.0 else 0.0) - mg

        vmin.direction = -1
        s = solve_ivp(_qrm_rhs_float(*c, m), (0.0, window_s), y_release, method="RK45",
                      rtol=rtol, atol=atol, events=vmin)
        if s.status != 0:
            raise RuntimeError(f"solve_ivp mass_kg={m:.6g}: {s.message}")
        v = np.reshape(s.y_events[0], (-1, 3))[:, 2]
        out[i] = v.min() if v.size else np.nan
    return out


def reference_vmax_m_s(muscle, y_release, mass_kg, window_s, tol=REFERENCE_TOL):
    """v_max of one mass by DOP853 at rtol = atol = tol, restarted at every SE switch."""
    F_AE, F_max, D_max, R, k = _scalar_constants(muscle)
    mg = mass_kg * G_M_S2

    def rhs_mode(taut):
        def rhs(t, y):
            F = taut * y[1]  # Eq. 16, branch fixed between located switches
            v1 = (F - F_AE) / (D_max * ((1.0 - R) * F / F_max + R))
            return [v1, k * (y[2] - v1), G_M_S2 - F / mass_kg]

        return rhs

    t, y, taut, v_min = 0.0, np.asarray(y_release, dtype=float), 1.0, []
    while t < window_s:
        def switch(t_, y_, taut=taut):
            return y_[1] if taut else -y_[1]

        switch.terminal, switch.direction = True, -1

        def vmin(t_, y_, taut=taut):
            return taut * y_[1] - mg

        vmin.direction = -1
        s = solve_ivp(rhs_mode(taut), (t, window_s), y, method="DOP853", rtol=tol, atol=tol,
                      events=[switch, vmin])
        v_min += list(np.reshape(s.y_events[1], (-1, 3))[:, 2])
        if s.status != 1:
            break
        t, y, taut = s.t_events[0][-1], s.y_events[0][-1].copy(), 1.0 - taut
    return min(v_min) if v_min else np.nan


def max_rel_error(values, masses_kg, muscle, y_release, window_s, max_reference):
    """Max |v - v_ref| / |v_ref| over at most ``max_reference`` evenly spaced conditions."""
    n = len(values)
    idx = np.unique(np.round(np.linspace(0, n - 1, min(n, max_reference))).astype(int))
    ref = np.array([reference_vmax_m_s(muscle, y_release, masses_kg[i], window_s) for i in idx])
    return float(np.max(np.abs(values[idx] - ref) / np.abs(ref)))


def best_wall_s(fn, repeats):
    """Result of fn() and the least wall time over ``repeats`` calls."""
    best, out = np.inf, None
    for _ in range(int(repeats)):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return out, best


def run_benchmark(muscle, geometry, solver, t_release_s, sizes, n_solve_ivp, window_s,
                  mass_fractions, repeats, max_reference, log=None):
    """The benchmark table: {column: list}, one row per (method, n_conditions)."""
    y_rel = release_state(muscle, geometry, t_release_s)
    rows = []

    def add(method, n, wall, err):
        rows.append((method, int(n), float(wall), float(wall) / n, err))
        if log:
            log(f"{method:>15s} n={n:>6d} wall={wall:.4g} s per={wall / n:.4g} s err={err:.3g}")

    t0 = time.perf_counter()
    kernel_vmax_m_s(muscle, solver, y_rel, np.array([0.5 * muscle.F_max_N / G_M_S2]), window_s)
    if log:  # once per process, outside the timed region (it does not grow with n)
        log(f"qrm_kernel compilation (numba): {time.perf_counter() - t0:.2f} s")
    for n in sizes:
        m = benchmark_masses_kg(muscle.F_max_N, n, *mass_fractions)
        v, wall = best_wall_s(lambda: kernel_vmax_m_s(muscle, solver, y_rel, m, window_s),
                              repeats)
        add("project", n, wall, max_rel_error(v, m, muscle, y_rel, window_s, max_reference))
    for n in sizes:
        m = benchmark_masses_kg(muscle.F_max_N, n, *mass_fractions)
        v, wall = best_wall_s(
            lambda: project_vmax_m_s(muscle, geometry, solver, y_rel, m, window_s), repeats
        )
        add("project_numpy", n, wall,
            max_rel_error(v, m, muscle, y_rel, window_s, max_reference))
    m = benchmark_masses_kg(muscle.F_max_N, n_solve_ivp, *mass_fractions)
    v, wall = best_wall_s(
        lambda: solve_ivp_vmax_m_s(muscle, y_rel, m, window_s, solver.rtol, solver.atol), repeats
    )
    add("solve_ivp_rk45", n_solve_ivp, wall,
        max_rel_error(v, m, muscle, y_rel, window_s, max_reference))
    return {c: [r[i] for r in rows] for i, c in enumerate(COLUMNS)}


def speedups(table):
    """Per-condition speed-up of each ``project`` row over the solve_ivp loop."""
    return speedups_of(table, "project")


def speedups_of(table, method):
    """Per-condition speed-up of the rows of ``method`` over the solve_ivp loop."""
    per = dict(zip(zip(table["method"], table["n_conditions"]), table["per_condition_s"]))
    ivp = [v for (meth, _), v in per.items() if meth == "solve_ivp_rk45"][0]
    return {n: ivp / v for (meth, n), v in per.items() if meth == method}


def format_table(table):
    """Plain-text table with the per-condition speed-up over solve_ivp."""
    sp = {m: speedups_of(table, m) for m in ("project", "project_numpy")}
    lines = [f"{'method':<15s} {'n':>6s} {'wall_s':>9s} {'per_cond_s':>11s} {'max_rel_err':>11s}"
             f" {'speed-up':>9s}"]
    for meth, n, w, pc, e in zip(*(table[c] for c in COLUMNS)):
        s = f"{sp[meth][n]:8.1f}x" if meth in sp else f"{'1.0x':>9s}"
        lines.append(f"{meth:<15s} {n:>6d} {w:>9.4f} {pc:>11.3e} {e:>11.2e} {s}")
    return "\n".join(lines)
