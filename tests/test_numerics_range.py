"""Numerics across the parameter box of issue 11: overdamped QR_M approaches (no velocity
minimum) are results with ``peak_kind`` "overdamped", stiff parameter sets are predicted and
handled, events are not lost inside one step."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from qrmuscle import extract, protocols, sweep
from qrmuscle.pipeline import muscle_from_row, parameters_row
from qrmuscle.records import qrm_event_table, qrm_trajectory_table
from qrmuscle.theory import G_M_S2, hyperbola_velocity_m_s

RAT = {"F_max_N": 13.39, "hill_A_N": 2.68, "hill_B_m_s": 0.0416, "kappa_v": 0.0,
       "k_SE_N_m": 2401.0}
OVERDAMPED = {
    "very_stiff_SE": dict(RAT, k_SE_N_m=1e6),  # issue 11's last row: SE 400 x the rig's
    "fast_weak_damper": dict(RAT, hill_B_m_s=2.0),  # D = 8 N s/m: mass on a dashpot
}
CONV_TOL = 0.01


def _points(muscle, masses, solver=protocols.Solver()):
    geo = protocols.Geometry()
    res = protocols.simulate_qrm(muscle, geo, solver, masses, 3.0, 1e-3, [0.5], CONV_TOL,
                                 60.0, 0.1)
    ev = pd.DataFrame(qrm_event_table(res, [0.5]))
    tr = pd.DataFrame(qrm_trajectory_table(res))
    row = {"F_max_N": muscle.F_max_N, "D_PDE_max_N_s_m": muscle.D_PDE_max_N_s_m,
           "R_PDE": muscle.R_PDE}
    return extract.qrm_points(ev, tr, row, muscle.name, CONV_TOL), res


@pytest.mark.parametrize("name", sorted(OVERDAMPED))
def test_overdamped_qrm_is_a_result_in_both_engines(name):
    """No velocity minimum: v_max is the limit of the monotone approach, the convergence point
    (within the convergence tolerance of the steady state F = m g on the kappa_v = 0
    hyperbola), flagged "overdamped"; the compiled sweep kernel says the same."""
    muscle = muscle_from_row(parameters_row(name, OVERDAMPED[name]))
    masses = np.array([0.05, 0.3, 0.9]) * muscle.F_max_N / G_M_S2
    pts, res = _points(muscle, masses)
    assert (pts["peak_kind"] == "overdamped").all(), pts
    assert (pts["n_velocity_minima"] == 0).all()
    np.testing.assert_array_equal(pts["v_max_m_s"], pts["v_end_m_s"])
    np.testing.assert_array_equal(pts["force_at_vmax_N"], pts["force_end_N"])
    v_ss = hyperbola_velocity_m_s(masses * G_M_S2, muscle.F_max_N, muscle.D_PDE_max_N_s_m,
                                  muscle.R_PDE, 0.0)
    assert np.all(np.abs(pts["v_max_m_s"] / v_ss - 1.0) <= CONV_TOL)
    # the stop bounds the oscillation energy: |F - m g| <= tol / 2 |v_ss| sqrt(k m)
    bound = 0.5 * CONV_TOL * np.abs(v_ss) * np.sqrt(muscle.k_SE_N_m * masses)
    assert np.all(np.abs(pts["force_at_vmax_N"] - masses * G_M_S2) <= bound * (1 + 1e-9))
    assert np.all(np.isfinite(pts["kappa_at_vmax"]))
    sw = sweep.qrm_sweep_points(muscle, protocols.Geometry(), protocols.Solver(), masses, 3.0,
                                CONV_TOL, 60.0)
    assert list(sw["peak_kind"]) == list(pts["peak_kind"])
    np.testing.assert_allclose(sw["v_max_m_s"], pts["v_max_m_s"], rtol=1e-9)
    # the stop's time is ill-conditioned (the criterion decays slowly: dt = dg / g'), 1e-8
    np.testing.assert_allclose(sw["t_vmax_s"], pts["t_vmax_s"], rtol=1e-8)


def test_the_rat_keeps_its_velocity_minima():
    muscle = muscle_from_row(parameters_row("rat", RAT))
    masses = np.array([0.05, 0.3, 0.9]) * muscle.F_max_N / G_M_S2
    pts, _ = _points(muscle, masses)
    assert (pts["peak_kind"] == "minimum").all()
    # at a velocity minimum the acceleration is zero: F_CE = m g (Eq. 15), an identity
    np.testing.assert_allclose(pts["force_at_vmax_N"], masses * G_M_S2, rtol=1e-9)
    sw = sweep.qrm_sweep_points(muscle, protocols.Geometry(), protocols.Solver(), masses, 3.0,
                                CONV_TOL, 60.0)
    assert list(sw["peak_kind"]) == ["minimum"] * 3
    np.testing.assert_allclose(sw["v_max_m_s"], pts["v_max_m_s"], rtol=1e-12)


def test_peak_kind_rule():
    assert extract.peak_kind([], -0.1) == ("overdamped", -1)
    assert extract.peak_kind([-0.05, -0.2, -0.15], -0.1) == ("minimum", 1)
    # a shallow minimum slower than the end point: the approach's limit is faster
    assert extract.peak_kind([-0.05], -0.1) == ("overdamped", -1)


def _recording(v2_of_t, t1_s=0.6):
    t = np.arange(-100, int(round(t1_s * 1000)) + 1) * 1e-3
    y2 = 0.15 + np.concatenate([[0.0], np.cumsum(0.5 * (v2_of_t(t[1:]) + v2_of_t(t[:-1]))
                                                 * 1e-3)])
    return pd.DataFrame({"run_id": 0, "mass_kg": 0.3, "repeat": 0, "time_s": t,
                         "y1_m": np.nan, "y2_m": y2, "force_N": 2.0})


FILT = {"velocity_window_s": 0.011, "velocity_polyorder": 3}


def test_recorded_monotone_approach_is_overdamped_and_an_oscillation_a_minimum():
    """Hardware points carry peak_kind too: a first-order approach v = v_ss (1 - e^(-t/tau))
    has its fastest sample inside the convergence window ("overdamped"); a damped
    oscillation about the same v_ss peaks early ("minimum")."""
    v_ss, tau = -0.2, 0.03

    def mono(t):
        return np.where(t > 0, v_ss * (1 - np.exp(-np.clip(t, 0, None) / tau)), 0.0)

    def osc(t):
        tc = np.clip(t, 0, None)
        return np.where(t > 0, v_ss * (1 - np.exp(-20 * tc) * np.cos(2 * np.pi * 18 * tc)), 0.0)

    p_mono = extract.recordings_qrm_points(_recording(mono), FILT, 0.2).iloc[0]
    p_osc = extract.recordings_qrm_points(_recording(osc), FILT, 0.2).iloc[0]
    assert p_mono["peak_kind"] == "overdamped"
    assert p_mono["v_max_m_s"] == pytest.approx(v_ss, rel=1e-6)
    assert p_osc["peak_kind"] == "minimum" and p_osc["t_vmax_s"] < 0.1
