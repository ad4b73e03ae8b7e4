"""Property-based tests (hypothesis) over issue 11's parameter box on a reduced grid:
F_max 0.1-5000 N, A/F_max 0.1-0.6, B 0.005-2 m/s, kappa_v 0-0.95, k_SE 20-20000 x F_max N/m.

derive -> simulate -> extract -> fit either passes the identities (QR_F on Eq. 7, F_CE = m g
at a velocity-minimum v_max, kappa_v iso-points on their own hyperbolas) with no NaN and no
trusted fit at a bound, or stops with an error that names what to change (a config key).
And each corner's simulated QR_M v_max agrees with a tight-tolerance SciPy reference.
Derandomised (the same examples every run), no deadline; the example count keeps CI modest.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from qrmuscle.analysis import extract_common, extract_sim, fit
from qrmuscle.checks.config import PLATEAU_TIME_CONSTANTS
from qrmuscle.data.records import qrf_trajectory_table, qrm_event_table, qrm_trajectory_table
from qrmuscle.physics.theory import G_M_S2, hyperbola_residual, hyperbola_velocity_m_s
from qrmuscle.physics.timescales import qrm_rates_1_s
from qrmuscle.protocols import quick_release as protocols
from qrmuscle.protocols.build import muscle_from_row, parameters_row
from qrmuscle.protocols.quick_release import qrf_forces_N
from qrmuscle.studies.benchmark import _qrm_rhs_float, _scalar_constants, reference_vmax_m_s

CFG = yaml.safe_load((Path(__file__).resolve().parents[1] / "config" / "config.yaml")
                     .read_text())
FRACTIONS = np.array([0.05, 0.5, 0.9])  # QR_M weights / F_max
KAPPA_TARGETS = [0.25, 0.5, 0.75]
CONV_TOL = 0.01
T_RELEASE_S = 0.5  # identities hold for any release state; short keeps stiff pre-phases cheap
T_MAX_S = 20.0  # at least; sized by the muscle (t_max_s below)
CONVERGENCE_MARGIN = 5.0  # x the linearised decay time (see t_max_s)
# of the 12 examples at most this many may take the named-error exit (measured: 1, the 25 kg
# release of a 5000 N muscle with k_SE = 1e8 N/m, whose convergence stop fires at 12.5 ms with
# the end point 0.0133 from the hyperbola, above the 0.01 bound: a flaw of the stop rule)
MAX_ERROR_EXITS = 1
# a known defect (issue 22, found by this test once the error exits were capped): for
# kappa_v 0.95, k_SE 2e4 x F_max, B 0.005 m/s, kappa crossings of the lightest mass recorded
# while the SE is slack (force 0) lie 6e-3 off their own hyperbola. Asserted to *fail* here,
# so that its fix flips this test and the exemption is removed.
def known_kappa_defect(c):
    return c["kappa_v"] == 0.95 and c["k_frac"] == 20000.0 and c["hill_B_m_s"] == 0.005


SOLVER = protocols.Solver()
# an error that names what to change: a config key (dotted) or a muscle parameter
NAMED = re.compile(r"(qrm\.|solver\.|fit\.|muscles\.|t_max_s|k_SE_N_m)")

BOX = st.fixed_dictionaries({
    "F_max_N": st.sampled_from([0.1, 13.39, 5000.0]),
    "A_frac": st.sampled_from([0.1, 0.3, 0.6]),
    "hill_B_m_s": st.sampled_from([0.005, 0.05, 2.0]),
    "kappa_v": st.sampled_from([0.0, 0.5, 0.95]),
    "k_frac": st.sampled_from([20.0, 200.0, 20000.0]),
})


def muscle_of(c):
    cfg = {"F_max_N": c["F_max_N"], "hill_A_N": c["A_frac"] * c["F_max_N"],
           "hill_B_m_s": c["hill_B_m_s"], "kappa_v": c["kappa_v"],
           "k_SE_N_m": c["k_frac"] * c["F_max_N"]}
    row = parameters_row("box", cfg)
    return row, muscle_from_row(row)


def t_max_s(muscle) -> float:
    """The QR_M cap sized by the muscle: at least PLATEAU_TIME_CONSTANTS x D_PDE,max / k_SE
    (the bound config.check_config puts on qrm.t_max_s) and CONVERGENCE_MARGIN x the slowest
    mass's linearised decay time ln(2 / tol) / slow rate (physics.timescales.qrm_rates_1_s). The
    config's 10 D/k alone left the slow corners 0.12-0.55 from the hyperbola at 110-160 s (the
    approach from the release is slower than the linearisation); 5x converges them."""
    masses = FRACTIONS * muscle.F_max_N / G_M_S2
    _, slow, _ = qrm_rates_1_s(muscle.F_max_N, muscle.R_PDE, muscle.D_PDE_max_N_s_m,
                                muscle.k_SE_N_m, masses)
    decay = float(np.max(np.log(2.0 / CONV_TOL) / slow))
    return max(T_MAX_S, PLATEAU_TIME_CONSTANTS * muscle.D_PDE_max_N_s_m / muscle.k_SE_N_m,
               CONVERGENCE_MARGIN * decay)


def chain(row, muscle):
    """derive -> simulate -> extract -> fit of one muscle; returns (qrf, qrm, kappa, fits)."""
    geo = protocols.Geometry()
    forces = qrf_forces_N(muscle.F_max_N, 0.02 * muscle.F_max_N, 6)
    qrf = protocols.simulate_qrf(muscle, geo, SOLVER, forces, T_RELEASE_S, 0.5, 0.5,
                                 dt_pre_s=T_RELEASE_S)
    qrf_pts = extract_sim.qrf_points(pd.DataFrame(qrf_trajectory_table(
        qrf, protocols.lane_params(muscle, geo, forces.size))), 0.5, "box")
    masses = FRACTIONS * muscle.F_max_N / G_M_S2
    res = protocols.simulate_qrm(muscle, geo, SOLVER, masses, T_RELEASE_S, 1e-3, KAPPA_TARGETS,
                                 CONV_TOL, t_max_s(muscle), T_RELEASE_S)
    ev = pd.DataFrame(qrm_event_table(res, KAPPA_TARGETS))
    tr = pd.DataFrame(qrm_trajectory_table(res))
    qrm_pts = extract_sim.qrm_points(ev, tr, row, "box", CONV_TOL)
    kap = extract_sim.kappa_points(ev, row, 1e-9)
    fits = fit.fit_table({"sim_qrf": qrf_pts, "sim_qrm": qrm_pts}, row, CFG["fit"])
    return qrf_pts, qrm_pts, kap, fits, res


def test_chain_gives_identities_or_a_named_error():
    """Each of the 12 examples passes the identities or names what to change; and at most
    MAX_ERROR_EXITS take the error exit, so the box is checked, not only its messages."""
    seen, errors = [], []

    @settings(max_examples=12, deadline=None, derandomize=True, database=None,
              suppress_health_check=[HealthCheck.too_slow])
    @given(BOX)
    def run(c):
        seen.append(c)
        err = _check_chain(c, allow_error=True)
        if err:
            errors.append((c, err))

    run()
    print(f"{len(seen)} examples, {len(errors)} error exits: {errors}")
    assert len(seen) >= 10
    assert len(errors) <= MAX_ERROR_EXITS, errors


def test_chain_on_the_rat_passes_the_identities_without_error():
    """The box's paper point must not take the error exit: the property above cannot pass by
    raising named errors everywhere."""
    _check_chain({"F_max_N": 13.39, "A_frac": 0.2, "hill_B_m_s": 0.0416, "kappa_v": 0.0,
                  "k_frac": 2401.0 / 13.39}, allow_error=False)


def _check_chain(c, allow_error):
    row, muscle = muscle_of(c)
    try:
        qrf_pts, qrm_pts, kap, fits, _ = chain(row, muscle)
    except (protocols.SimulationError, extract_common.ExtractionError, ValueError) as e:
        if not allow_error:
            raise
        assert NAMED.search(str(e)), f"error names nothing to change: {e}"
        return str(e)
    F_max, D, R = row["F_max_N"], row["D_PDE_max_N_s_m"], row["R_PDE"]
    for t in (qrf_pts, qrm_pts, kap):
        num = t.select_dtypes("number")
        assert np.isfinite(num.to_numpy()).all(), t
    # QR_F on Eq. 7 (kappa_v = 0): the SE length is constant after release (Eq. 14)
    v_hyp = hyperbola_velocity_m_s(qrf_pts["force_N"], F_max, D, R, 0.0)
    np.testing.assert_allclose(qrf_pts["velocity_m_s"], v_hyp, rtol=1e-6)
    # F_CE = m g at a velocity-minimum v_max (Eq. 15: acceleration zero)
    mins = qrm_pts[qrm_pts["peak_kind"] == "minimum"]
    np.testing.assert_allclose(mins["force_at_vmax_N"], mins["mass_kg"] * G_M_S2, rtol=1e-9)
    assert set(qrm_pts["peak_kind"]) <= {"minimum", "overdamped"}
    # kappa_v iso-points on their own hyperbola (Eq. 7 with that kappa_v)
    if c["kappa_v"] == 0.0 and not allow_error:
        assert len(kap) > 0  # the rat's releases cross every kappa target
    if len(kap):
        r = hyperbola_residual(kap["force_N"], kap["velocity_m_s"], F_max, D, R,
                               kap["kappa_target"])
        if known_kappa_defect(c):
            assert np.max(np.abs(r)) > 1e-6, "the known kappa defect is fixed: drop its exemption"
        else:
            assert np.max(np.abs(r)) <= 1e-6
    # never a trusted fit at a bound (or with R^2 not above the threshold)
    assert not (fits["trusted"] & (fits["at_bound"] != "")).any(), fits
    assert not (fits["trusted"] & ~(fits["r_squared"] > CFG["fit"]["r_squared_min"])).any()


# --- v_max against a tight-tolerance reference at a few box corners -------------------------

CORNERS = {
    "rat": dict(F_max_N=13.39, A_frac=2.68 / 13.39, hill_B_m_s=0.0416, kappa_v=0.0,
                k_frac=2401 / 13.39),
    "big_stiff_slow": dict(F_max_N=5000.0, A_frac=0.6, hill_B_m_s=0.005, kappa_v=0.0,
                           k_frac=20000.0),
    "tiny_geared": dict(F_max_N=0.1, A_frac=0.1, hill_B_m_s=0.005, kappa_v=0.95,
                        k_frac=20000.0),
    "stiff_fast_overdamped": dict(F_max_N=0.1, A_frac=0.1, hill_B_m_s=2.0, kappa_v=0.0,
                                  k_frac=20000.0),
}


def _reference_v(muscle, y0, m, kind, t_v, t_end):
    """Reference v_max: DOP853 at rtol = atol = 1e-11 (SE switches as restarts) for a
    velocity minimum; for an overdamped approach the velocity at t_vmax by Radau at 1e-11."""
    if kind == "minimum":
        return reference_vmax_m_s(muscle, y0, m, t_end, tol=1e-11)
    F_AE, F_max, D, R, k = _scalar_constants(muscle)

    def jac(t, y):  # taut SE (an overdamped approach never goes slack)
        dv1 = D / (D * ((1.0 - R) * y[1] / F_max + R)) ** 2
        return [[0.0, dv1, 0.0], [0.0, -k * dv1, k], [0.0, -1.0 / m, 0.0]]

    s = solve_ivp(_qrm_rhs_float(F_AE, F_max, D, R, k, m), (0.0, t_v), y0, method="Radau",
                  rtol=1e-11, atol=1e-11 * max(1.0, F_max), jac=jac)
    return s.y[2, -1]


@pytest.mark.parametrize("name", sorted(CORNERS))
def test_vmax_agrees_with_a_tight_reference(name):
    row, muscle = muscle_of(CORNERS[name])
    masses = np.array([0.1, 0.6]) * muscle.F_max_N / G_M_S2
    res = protocols.simulate_qrm(muscle, protocols.Geometry(), SOLVER, masses, T_RELEASE_S,
                                 1e-3, [], CONV_TOL, T_MAX_S, T_RELEASE_S)
    ev = pd.DataFrame(qrm_event_table(res, []))
    pts = extract_sim.qrm_points(ev, pd.DataFrame(qrm_trajectory_table(res)), row, name, CONV_TOL)
    for i, p in pts.iterrows():
        ref = _reference_v(muscle, res.state_release[i], masses[i], p["peak_kind"],
                           p["t_vmax_s"], p["t_end_s"])
        assert p["v_max_m_s"] == pytest.approx(ref, rel=1e-4), (name, p["peak_kind"])
