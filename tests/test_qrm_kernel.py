"""The compiled QR_M kernel (qrm_kernel.py) against SciPy DOP853 references and against the
generic numpy batch (integrate.solve_batch via protocols) on the same problems."""

from __future__ import annotations

import numpy as np
import pytest

from qrmuscle.numerics import qrm_kernel
from qrmuscle.protocols import quick_release as protocols
from qrmuscle.studies import benchmark, sweep
from qrmuscle.numerics.integrate import solve_batch
from qrmuscle.protocols.build import muscle_from_row, parameters_row
from qrmuscle.physics.theory import G_M_S2, hyperbola_velocity_m_s

RAT = {"F_max_N": 13.39, "hill_A_N": 2.68, "hill_B_m_s": 0.0416, "kappa_v": 0.0,
       "k_SE_N_m": 2401.0}
SMALL = {"F_max_N": 2.0, "hill_A_N": 0.7, "hill_B_m_s": 0.03, "kappa_v": 0.2, "k_SE_N_m": 600.0}


@pytest.fixture(scope="module", params=["rat", "small"])
def case(request):
    cfg = RAT if request.param == "rat" else SMALL
    muscle = muscle_from_row(parameters_row(request.param, cfg))
    geo, sol = protocols.Geometry(), protocols.Solver()
    y0 = benchmark.release_state(muscle, geo, 3.0)
    return muscle, geo, sol, y0


def test_random_masses_match_dop853(case):
    muscle, _, sol, y0 = case
    rng = np.random.default_rng(7)
    m = np.sort(rng.uniform(0.02, 0.9, 12)) * muscle.F_max_N / G_M_S2
    r = qrm_kernel.qrm_lanes(muscle, y0, m, 0.3, sol.rtol, sol.atol)
    assert np.all(r["status"] == 1)
    ref = np.array([benchmark.reference_vmax_m_s(muscle, y0, mi, 0.3) for mi in m])
    np.testing.assert_allclose(r["y_vmax"][:, 2], ref, rtol=1e-6)
    # at the located minimum the acceleration is zero: F_SE = m g (Eq. 15)
    np.testing.assert_allclose(r["y_vmax"][:, 1], m * G_M_S2, rtol=1e-12)


def test_equals_the_numpy_batch_events_included(case):
    """Same tableau, controller and events as solve_batch: v_max, its time and the number of
    velocity minima agree (to rounding of the root finder), SE slack phases included."""
    muscle, geo, sol, y0 = case
    m = np.array([0.03, 0.2, 0.6, 0.95]) * muscle.F_max_N / G_M_S2
    r = qrm_kernel.qrm_lanes(muscle, y0, m, 0.5, sol.rtol, sol.atol)
    p = protocols.lane_params(muscle, geo, m.size, mass_kg=m)
    res = solve_batch(benchmark.model.rhs_qrm, 0.0, np.tile(y0, (m.size, 1)), 0.5, p,
                      sol.rtol, sol.atol, events=benchmark.VMAX_EVENTS)
    is_v = res.event_index == 1
    n_min = np.bincount(res.event_lane[is_v], minlength=m.size)
    np.testing.assert_array_equal(r["n_velocity_minima"], n_min)
    v_np = benchmark.lane_minima(res.event_lane, res.event_y[:, 2], m.size, is_v)
    np.testing.assert_allclose(r["y_vmax"][:, 2], v_np, rtol=1e-12)
    np.testing.assert_allclose(r["t_end_s"], res.t, rtol=0, atol=1e-15)
    np.testing.assert_allclose(r["y_end"], res.y, rtol=1e-9, atol=1e-12)


def test_sweep_points_converge_and_match_simulate_qrm(case):
    """The sweep (kernel, convergence stop) against protocols.simulate_qrm (numpy batch, same
    stop): v_max, its time and the end point agree; the end point is on the kappa_v = 0
    hyperbola within the tolerance."""
    muscle, geo, sol, _ = case
    m = np.array([0.1, 0.5, 0.85]) * muscle.F_max_N / G_M_S2
    pts = sweep.qrm_sweep_points(muscle, geo, sol, m, 3.0, 0.01, 60.0)
    sim = protocols.simulate_qrm(muscle, geo, sol, m, 3.0, 1e-3, [], 0.01, 60.0, 0.1)
    assert pts["converged"].all()
    np.testing.assert_allclose(pts["t_end_s"], sim.t_end_s, rtol=1e-9)
    np.testing.assert_allclose(pts["v_end_m_s"], sim.state_end[:, 2], rtol=1e-9)
    v_hyp = hyperbola_velocity_m_s(pts["force_end_N"], muscle.F_max_N, muscle.D_PDE_max_N_s_m,
                                   muscle.R_PDE, 0.0)
    assert np.all(np.abs(pts["v_end_m_s"] / v_hyp - 1) <= 0.01)
    ev_v = sim.event_kind == protocols.EVENT_VMAX
    for i in range(m.size):
        sel = ev_v & (sim.event_mass_index == i)
        assert pts["n_velocity_minima"][i] == sel.sum()
        np.testing.assert_allclose(pts["v_max_m_s"][i], sim.event_y[sel, 2].min(), rtol=1e-12)


def test_tolerance_failure_is_reported_per_lane(case):
    """A step budget that the light lane (2 % of F_max: the smallest step bound, the slowest
    decay) exceeds and the heavier lanes (50 %, 90 %) do not: only the light lane fails; the
    others converge, with exactly the results they have without the budget (lanes are
    independent)."""
    muscle, _, sol, y0 = case
    m = np.array([0.02, 0.5, 0.9]) * muscle.F_max_N / G_M_S2
    kw = dict(convergence_tol=0.01, max_step_s=protocols.qrm_max_step_s(m, muscle.k_SE_N_m),
              v_ss_m_s=hyperbola_velocity_m_s(m * G_M_S2, muscle.F_max_N,
                                              muscle.D_PDE_max_N_s_m, muscle.R_PDE, 0.0))
    r = qrm_kernel.qrm_lanes(muscle, y0, m, 5.0, sol.rtol, sol.atol, max_steps=400, **kw)
    free = qrm_kernel.qrm_lanes(muscle, y0, m, 5.0, sol.rtol, sol.atol, max_steps=100_000, **kw)
    assert list(r["status"]) == [-1, 1, 1]
    assert list(r["converged"]) == [False, True, True]
    assert list(free["status"]) == [1, 1, 1]
    for key in ("t_vmax_s", "y_vmax", "n_velocity_minima", "t_end_s", "y_end"):
        np.testing.assert_array_equal(r[key][1:], free[key][1:])
