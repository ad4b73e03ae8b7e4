"""Compiled QR_M kernel for large sweeps: the batched Dormand-Prince 5(4) of ``integrate.py``
specialised to the quick release against a mass (Eqs. 13, 15, 16), one compiled loop per lane.

Why a second path: ``integrate.solve_batch`` takes any Python right-hand side and event
functions, so every batch step costs a fixed ~0.4 ms of interpreter work whatever the batch
size; a batch of 1000 conditions pays more for that than for its arithmetic.  Large QR_M sweeps
(``sweep.qrm_sweep_points``, the benchmark's ``project`` method) need only the located events
of one known right-hand side, so here the same method runs compiled (numba):

* the same tableau, error norm (RMS of err / (atol + rtol max(|y|, |y_new|))), step controller
  (safety 0.9, factors 0.2-10, no growth right after a rejection) and starting step (Hairer,
  Norsett & Wanner, as SciPy) as ``integrate.py``, applied per lane: the controller and the
  starting step are the same source (``integrate.step_factor``, ``starting_step_guess``,
  ``starting_step``), compiled here with a scalar ``integrate.select``;
* events on Shampine's quartic dense output, located by Anderson-Bjorck regula falsi to a
  bracket of 2.3e-16 of the step: the SE kink (Eq. 16) as a terminal event that switches the
  SE's mode and restarts there, every velocity minimum (the acceleration g - F_SE/m rises
  through 0: F_SE - m g falls through 0), and optionally the convergence criterion of
  ``protocols.simulate_qrm`` (oscillation energy about the steady state) as a terminal event.

The tests compare it with SciPy's DOP853 at rtol 1e-12 and with ``solve_batch`` on the same
problem.  Compilation takes about 3 s; numba caches the machine code in ``__pycache__`` beside
this file (written to a temporary file and renamed, so parallel chunk jobs do not corrupt it),
and later processes load it in well under a second.  The default run does not use this module.
"""

from __future__ import annotations

import numpy as np

from .integrate import (
    DP_A,
    DP_B,
    DP_C,
    DP_E,
    DP_P,
    ROOT_XTOL,
    select,
    starting_step,
    starting_step_guess,
    step_factor,
)
from ..physics.theory import G_M_S2

STATUS_OK, STATUS_FAILED = 1, -1

_A_ARR = np.zeros((7, 6))
for _i, _row in enumerate(DP_A):
    _A_ARR[_i, : len(_row)] = _row
_C_ARR = np.zeros(7)
_C_ARR[:6] = DP_C
_C_ARR[6] = 1.0
_B_ARR = np.zeros(7)
_B_ARR[:6] = DP_B
_E_ARR = np.asarray(DP_E, dtype=float)
_P_ARR = np.asarray(DP_P, dtype=float)


def _rhs(y, taut, F_AE, F_max, D_max, R, k, mass, out):
    """QR_M right-hand side of one lane (Eqs. 13, 15, 16): state (y1, u = F_SE if taut, v2)."""
    F = taut * y[1]  # Eq. 16, branch chosen by the mode
    v1 = (F - F_AE) / (D_max * ((1.0 - R) * F / F_max + R))  # Eq. 13 with Eq. 5
    out[0] = v1
    out[1] = k * (y[2] - v1)  # d/dt k (y2 - y1 - l_SE0)
    out[2] = G_M_S2 - F / mass  # Eq. 15


def _events(y, taut, mass, k, v_ss, conv_tol, out):
    """Event functions: SE switch, velocity minimum, convergence (as protocols._qrm_event_fun)."""
    F = taut * y[1]
    mg = mass * G_M_S2
    out[0] = y[1] if taut > 0.5 else -y[1]
    out[1] = F - mg
    e_osc = 0.5 * mass * (y[2] - v_ss) ** 2 + 0.5 * (F - mg) ** 2 / k
    out[2] = np.sqrt(2.0 * e_osc / mass) - conv_tol * abs(v_ss)


def _rms3(a, b, c):
    return np.sqrt((a * a + b * b + c * c) / 3.0)


def _interp(y0, h, Q, x, out):
    """Dense output y(t0 + x h) = y0 + h x (Q0 + x (Q1 + x (Q2 + x Q3)))."""
    for j in range(3):
        acc = Q[j, 3] * x
        acc += Q[j, 2]
        acc *= x
        acc += Q[j, 1]
        acc *= x
        acc += Q[j, 0]
        out[j] = y0[j] + acc * (h * x)


def _dense_coeffs(K, P, Q):
    """Shampine's dense-output coefficients of the step, Q = K^T P (3, 4), in place."""
    for j in range(3):
        for c in range(4):
            acc = 0.0
            for q in range(7):
                acc += K[q, j] * P[q, c]
            Q[j, c] = acc


def _root(y0, h, Q, taut, mass, k, v_ss, conv_tol, which, g_lo, g_hi, ytmp, gtmp):
    """First point x in (0, 1] at or past the root of event ``which`` (g_lo > 0 >= g_hi)."""
    lo, hi, f_lo, f_hi = 0.0, 1.0, g_lo, g_hi
    side = 0
    eps = 0.25 * ROOT_XTOL
    for it in range(100):
        if not (hi - lo > ROOT_XTOL and f_hi != 0.0):
            break
        mid = 0.5 * (lo + hi)
        if it < 30:
            x = hi - f_hi * ((hi - lo) / (f_hi - f_lo))
            x = min(max(x, lo + eps), hi - eps)
            if not (x > lo and x < hi):
                x = mid
        else:
            x = mid
        _interp(y0, h, Q, x, ytmp)
        _events(ytmp, taut, mass, k, v_ss, conv_tol, gtmp)
        g = gtmp[which]
        if not np.isfinite(g):
            break
        if g <= 0.0:
            if side == 1:
                m = 1.0 - g / f_hi
                f_lo = f_lo * (m if m > 0.0 else 0.5)
            hi, f_hi, side = x, g, 1
        else:
            if side == -1:
                m = 1.0 - g / f_lo
                f_hi = f_hi * (m if m > 0.0 else 0.5)
            lo, f_lo, side = x, g, -1
    return hi


def _qrm_lanes(y_release, mass, v_ss, F_AE, F_max, D_max, R, k, t_end, rtol, atol, conv_tol,
               max_steps, h_max, A, Cc, Bb, Ee, P):
    """Every lane from the release state to t_end (or convergence); returns per-lane arrays."""
    n = mass.size
    out_vmax = np.full((n, 4), np.nan)  # t, y1, u, v2 at the most negative velocity minimum
    out_end = np.full((n, 4), np.nan)  # t, y1, u, v2 where the lane stopped
    n_min = np.zeros(n, dtype=np.int64)
    converged = np.zeros(n, dtype=np.bool_)
    status = np.zeros(n, dtype=np.int64)
    K = np.empty((7, 3))
    y = np.empty(3)
    y_new = np.empty(3)
    ys = np.empty(3)
    f = np.empty(3)
    f1 = np.empty(3)
    Q = np.empty((3, 4))
    g_old = np.empty(3)
    g_new = np.empty(3)
    ytmp = np.empty(3)
    gtmp = np.empty(3)
    use_conv = conv_tol > 0.0
    for lane in range(n):
        m = mass[lane]
        vs = v_ss[lane]
        for j in range(3):
            y[j] = y_release[j]
        t = 0.0
        taut = 1.0
        _rhs(y, taut, F_AE, F_max, D_max, R, k, m, f)
        # starting step (Hairer, Norsett & Wanner; as integrate._initial_step)
        s0 = atol + abs(y[0]) * rtol
        s1 = atol + abs(y[1]) * rtol
        s2 = atol + abs(y[2]) * rtol
        d0 = _rms3(y[0] / s0, y[1] / s1, y[2] / s2)
        d1 = _rms3(f[0] / s0, f[1] / s1, f[2] / s2)
        h0 = min(starting_step_guess(d0, d1), t_end - t)
        for j in range(3):
            ys[j] = y[j] + h0 * f[j]
        _rhs(ys, taut, F_AE, F_max, D_max, R, k, m, f1)
        d2 = _rms3((f1[0] - f[0]) / s0, (f1[1] - f[1]) / s1, (f1[2] - f[2]) / s2) / h0
        h = starting_step(h0, d1, d2, t_end - t)
        _events(y, taut, m, k, vs, conv_tol, g_old)
        best_v = np.inf
        rejected_before = False
        steps = 0
        done = False
        while not done:
            if steps >= max_steps:
                status[lane] = STATUS_FAILED
                break
            h = min(min(h, t_end - t), h_max[lane])  # h_max: as solve_batch's max_step
            if h < 10 * max(abs(t) * 2.220446049250313e-16, 5e-324):
                status[lane] = STATUS_FAILED
                break
            for j in range(3):
                K[0, j] = f[j]
            for s in range(1, 6):
                for j in range(3):
                    acc = 0.0
                    for q in range(s):
                        acc += A[s, q] * K[q, j]
                    ys[j] = y[j] + h * acc
                _rhs(ys, taut, F_AE, F_max, D_max, R, k, m, K[s])
            for j in range(3):
                acc = 0.0
                for q in range(6):
                    acc += Bb[q] * K[q, j]
                y_new[j] = y[j] + h * acc
            _rhs(y_new, taut, F_AE, F_max, D_max, R, k, m, K[6])
            en2 = 0.0
            finite = True
            for j in range(3):
                acc = 0.0
                for q in range(7):
                    acc += Ee[q] * K[q, j]
                sc = atol + rtol * max(abs(y[j]), abs(y_new[j]))
                e = h * acc / sc
                en2 += e * e
                if not np.isfinite(y_new[j]):
                    finite = False
            en = np.sqrt(en2 / 3.0)
            finite = finite and np.isfinite(en)
            accepted = finite and en <= 1.0
            h_next = h * step_factor(en, finite, rejected_before)  # the controller of integrate
            rejected_before = not accepted
            if not accepted:
                h = h_next
                steps += 1
                continue
            steps += 1
            # events in this step (direction -1: from > 0 to <= 0)
            _events(y_new, taut, m, k, vs, conv_tol, g_new)
            x_cut = 2.0
            term = -1
            crossed_vmax = g_old[1] > 0.0 and g_new[1] <= 0.0
            crossed_switch = g_old[0] > 0.0 and g_new[0] <= 0.0
            crossed_conv = use_conv and g_old[2] > 0.0 and g_new[2] <= 0.0
            if crossed_vmax or crossed_switch or crossed_conv:
                _dense_coeffs(K, P, Q)
            for e in (0, 2):
                if (e == 0 and crossed_switch) or (e == 2 and crossed_conv):
                    x = _root(y, h, Q, taut, m, k, vs, conv_tol, e, g_old[e], g_new[e], ytmp,
                              gtmp)
                    if x < x_cut:
                        x_cut, term = x, e
            if crossed_vmax:
                x = _root(y, h, Q, taut, m, k, vs, conv_tol, 1, g_old[1], g_new[1], ytmp, gtmp)
                if x <= x_cut:
                    _interp(y, h, Q, x, ytmp)
                    n_min[lane] += 1
                    if ytmp[2] < best_v:
                        best_v = ytmp[2]
                        out_vmax[lane, 0] = t + x * h
                        for j in range(3):
                            out_vmax[lane, 1 + j] = ytmp[j]
            if term >= 0:
                _interp(y, h, Q, x_cut, ytmp)
                t = t + x_cut * h
                for j in range(3):
                    y[j] = ytmp[j]
                if term == 2:
                    converged[lane] = True
                    done = True
                else:  # the SE kink: switch the mode, restart from the located state
                    taut = 1.0 - taut
                    _rhs(y, taut, F_AE, F_max, D_max, R, k, m, f)
                    _events(y, taut, m, k, vs, conv_tol, g_old)
                    for e in range(3):
                        if g_old[e] == 0.0:
                            g_old[e] = 1e-300  # on the surface: a later fall is still seen
            else:
                t = t + h
                for j in range(3):
                    y[j] = y_new[j]
                    f[j] = K[6, j]
                    g_old[j] = g_new[j]
                if t >= t_end:
                    done = True
            h = h_next
        if status[lane] == 0:
            status[lane] = STATUS_OK
        out_end[lane, 0] = t
        for j in range(3):
            out_end[lane, 1 + j] = y[j]
    return out_vmax, out_end, n_min, converged, status


_compiled = {}


def _register_select():
    """numba implementation of ``integrate.select`` on scalars (a branch), so the compiled
    lane loop runs the same controller and starting-step source as ``solve_batch``."""
    from numba import types
    from numba.extending import overload

    @overload(select)
    def _select_scalar(cond, a, b):
        if isinstance(cond, types.Boolean):
            return lambda cond, a, b: a if cond else b
        return None


def _kernel():
    """The compiled lane loop (compiled on first use in a process)."""
    if "qrm" not in _compiled:
        from numba import njit  # pinned in environment.txt; imported only when a sweep runs

        _register_select()
        jit = njit(cache=True, fastmath=False)
        g = globals()
        for name in ("_rhs", "_events", "_rms3", "_interp", "_dense_coeffs", "_root",
                     "step_factor", "starting_step_guess", "starting_step"):
            g[name] = jit(g[name])
        _compiled["qrm"] = jit(_qrm_lanes)
    return _compiled["qrm"]


def qrm_lanes(muscle, y_release, mass_kg, t_end_s, rtol, atol, convergence_tol=0.0,
              v_ss_m_s=None, max_steps=500_000, max_step_s=None):
    """QR_M of every mass from one release state [y1, u, v2]: located velocity minima, the SE
    switches as restarts, optionally the convergence stop.

    Returns a dict of per-mass arrays: ``t_vmax_s`` and ``y_vmax`` (n, 3) at the most negative
    velocity minimum (NaN if none), ``n_velocity_minima``, ``t_end_s``, ``y_end`` (n, 3),
    ``converged`` and ``status`` (1 finished, -1 tolerance not met within max_steps).
    ``max_step_s`` (scalar or per mass): step bound, as ``solve_batch``'s ``max_step``.
    """
    mass_kg = np.ascontiguousarray(mass_kg, dtype=float)
    v_ss = (np.zeros_like(mass_kg) if v_ss_m_s is None
            else np.ascontiguousarray(np.broadcast_to(v_ss_m_s, mass_kg.shape), dtype=float))
    h_max = np.ascontiguousarray(np.broadcast_to(
        np.inf if max_step_s is None else max_step_s, mass_kg.shape), dtype=float)
    fn = _kernel()
    vm, end, n_min, conv, status = fn(
        np.ascontiguousarray(y_release, dtype=float), mass_kg, v_ss,
        float(muscle.q_AE * muscle.F_max_N), float(muscle.F_max_N),
        float(muscle.D_PDE_max_N_s_m), float(muscle.R_PDE), float(muscle.k_SE_N_m),
        float(t_end_s), float(rtol), float(atol), float(convergence_tol), int(max_steps),
        h_max, _A_ARR, _C_ARR, _B_ARR, _E_ARR, _P_ARR,
    )
    return {
        "t_vmax_s": vm[:, 0],
        "y_vmax": vm[:, 1:],
        "n_velocity_minima": n_min,
        "t_end_s": end[:, 0],
        "y_end": end[:, 1:],
        "converged": conv,
        "status": status,
    }
