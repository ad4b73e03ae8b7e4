"""Numerics across the parameter box of issue 11: overdamped QR_M approaches (no velocity
minimum) are results with ``peak_kind`` "overdamped", stiff parameter sets are predicted and
handled, events are not lost inside one step."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from qrmuscle.analysis import extract_recordings, extract_sim
from qrmuscle.protocols import quick_release as protocols
from qrmuscle.studies import sweep
from qrmuscle.protocols.build import muscle_from_row, parameters_row
from qrmuscle.data.records import qrm_event_table, qrm_trajectory_table
from qrmuscle.physics.theory import G_M_S2, hyperbola_velocity_m_s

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
    return extract_sim.qrm_points(ev, tr, row, muscle.name, CONV_TOL), res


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
    assert extract_sim.peak_kind([], -0.1) == ("overdamped", -1)
    assert extract_sim.peak_kind([-0.05, -0.2, -0.15], -0.1) == ("minimum", 1)
    # a shallow minimum slower than the end point: the approach's limit is faster
    assert extract_sim.peak_kind([-0.05], -0.1) == ("overdamped", -1)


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

    p_mono = extract_recordings.recordings_qrm_points(_recording(mono), FILT, 0.2).iloc[0]
    p_osc = extract_recordings.recordings_qrm_points(_recording(osc), FILT, 0.2).iloc[0]
    assert p_mono["peak_kind"] == "overdamped"
    assert p_mono["v_max_m_s"] == pytest.approx(v_ss, rel=1e-6)
    assert p_osc["peak_kind"] == "minimum" and p_osc["t_vmax_s"] < 0.1


# --- events: two roots inside one step --------------------------------------------------------


def _oscillator_roots(max_step):
    """Roots of x(t) for x'' = -x, x(0) = 1, with tolerances so loose that the controller grows
    the step by its maximum factor every step: without a bound the steps soon span several
    half periods, and two roots in one step leave no sign change between its ends."""
    from qrmuscle.numerics.integrate import Events, solve_batch

    def rhs(t, y, p):
        return np.column_stack([y[:, 1], -y[:, 0]])

    ev = Events(fun=lambda t, y, p: y[:, :1], direction=(0,), terminal=(False,))
    res = solve_batch(rhs, 0.0, [[1.0, 0.0]], 20 * np.pi, {}, 1.0, 1.0, events=ev,
                      max_step=max_step)
    return res.event_t, res.n_steps[0]


def test_two_roots_in_one_step_are_found_with_the_step_bound():
    true = np.pi / 2 + np.pi * np.arange(20)
    t_old, _ = _oscillator_roots(None)
    assert t_old.size < true.size  # the loss the bound prevents (roots vanished in pairs)
    # the QR_M bound, pi/4 sqrt(m/k) (here m = k = 1): one root per step at most
    t_new, n = _oscillator_roots(protocols.qrm_max_step_s(1.0, 1.0))
    assert t_new.size == true.size and n >= 80
    # loose tolerances: a coarse solution whose phase drifts (~3e-4 per period), far below
    # the pi between roots, so each found root is the right one
    np.testing.assert_allclose(t_new, true, atol=1e-2)


def test_step_bound_keeps_the_kernel_equal_to_the_batch():
    """The bound is applied identically by solve_batch and the compiled kernel."""
    muscle = muscle_from_row(parameters_row("rat", RAT))
    masses = np.array([0.1, 0.6]) * muscle.F_max_N / G_M_S2
    geo = protocols.Geometry()
    sw = sweep.qrm_sweep_points(muscle, geo, protocols.Solver(), masses, 3.0, CONV_TOL, 60.0)
    sim = protocols.simulate_qrm(muscle, geo, protocols.Solver(), masses, 3.0, 1e-3, [],
                                 CONV_TOL, 60.0, 0.1)
    np.testing.assert_allclose(sw["t_end_s"], sim.t_end_s, rtol=1e-9)
    ev = sim.event_kind == protocols.EVENT_VMAX
    for i in range(masses.size):
        sel = ev & (sim.event_mass_index == i)
        assert sw["n_velocity_minima"][i] == sel.sum()


# --- stiffness: predicted from the parameters, solved by the implicit fallback -----------------

# the box corner with the fastest SE relaxation: A/F_max 0.1, B 2 m/s, kappa_v 0, k 20000 F_max
STIFF = {"F_max_N": 0.1, "hill_A_N": 0.01, "hill_B_m_s": 2.0, "kappa_v": 0.0, "k_SE_N_m": 2000.0}


def test_stiff_lane_is_predicted_and_solved_implicitly():
    """The lightest mass of the stiff corner needs ~1.6e6 explicit steps (stability bound,
    predicted from the linearisation; forced explicit it fails after 500 000 steps and ~5 min);
    it runs on Radau in seconds and agrees with a tight-tolerance reference (SciPy Radau at
    rtol 1e-11 from the same release state); the explicit-only sweep kernel refuses it by name
    before integrating."""
    from scipy.integrate import solve_ivp

    from qrmuscle.studies.benchmark import _qrm_rhs_float, _scalar_constants

    muscle = muscle_from_row(parameters_row("stiff", STIFF))
    m = np.array([0.02]) * muscle.F_max_N / G_M_S2
    solver = protocols.Solver()
    stiff, n_pred = protocols.qrm_stiff_lanes(muscle, m, 60.0, CONV_TOL, solver)
    assert stiff.all() and n_pred[0] > 1e6
    geo = protocols.Geometry()
    imp = protocols.simulate_qrm(muscle, geo, solver, m, 0.3, 1e-3, [], CONV_TOL, 60.0, 0.1)
    assert not (imp.event_kind == protocols.EVENT_VMAX).any()  # overdamped: no minimum
    F_AE, F_max, D, R, k = _scalar_constants(muscle)

    def jac(t, y):  # taut SE throughout; dv1/dF = D / d(F)^2 (Eqs. 5, 13 with F_AE = F_max)
        dv1 = D / (D * ((1.0 - R) * y[1] / F_max + R)) ** 2
        return [[0.0, dv1, 0.0], [0.0, -k * dv1, k], [0.0, -1.0 / m[0], 0.0]]

    ref = solve_ivp(_qrm_rhs_float(F_AE, F_max, D, R, k, m[0]), (0.0, imp.t_end_s[0]),
                    imp.state_release[0], method="Radau", rtol=1e-11, atol=1e-13, jac=jac)
    np.testing.assert_allclose(imp.state_end[0, 2], ref.y[2, -1], rtol=1e-5)
    np.testing.assert_allclose(imp.state_end[0, 1], ref.y[1, -1], rtol=1e-5)
    with pytest.raises(protocols.SimulationError, match=r"stiff: k_SE/D_PDE,max = .*solver"):
        sweep.qrm_sweep_points(muscle, geo, solver, m, 0.3, CONV_TOL, 60.0)


def test_a_stiff_sweep_is_refused_at_parse_time():
    import copy
    from pathlib import Path

    import yaml

    from qrmuscle.checks.config import ConfigError, check_config

    base = yaml.safe_load((Path(__file__).resolve().parents[1] / "config" / "config.yaml")
                          .read_text())
    cfg = copy.deepcopy(base)
    # the stiff corner at F_max 5000 N (the box is scale-free in F_max: same time scales)
    cfg["muscles"]["stiff"] = {k: v * (5e4 if k in ("F_max_N", "hill_A_N", "k_SE_N_m") else 1)
                               for k, v in STIFF.items()}
    cfg["sweep"].update(n_conditions=10, chunk_size=5, muscle="stiff")
    with pytest.raises(ConfigError, match=r"sweep: stiff: QR_M mass_kg=.* is stiff: "
                                          r"k_SE/D_PDE,max = .*solver.max_steps"):
        check_config(cfg)
    cfg["sweep"]["muscle"] = next(iter(base["muscles"]))  # the rat: not stiff
    check_config(cfg)
