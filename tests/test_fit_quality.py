"""Fit quality (issue 10): a fit at a bound, without degrees of freedom, unconverged or with a
low R^2 is not a result. Each condition alone must flip ``trusted``."""

import numpy as np
import pytest

from qrmuscle.analysis.fit import at_bound_names, fit_hyperbola, fit_quality
from qrmuscle.physics.theory import hyperbola_velocity_m_s

OK = {"D": (300.0, 1.0, 1e5), "R": (0.2, 0.001, 0.999)}


def test_at_bound_names_each_side_and_relative_tolerance():
    assert at_bound_names(OK) == ""
    assert at_bound_names({"D": (1e5 * (1 - 5e-7), 1.0, 1e5), "R": (0.2, 0.001, 0.999)}) == "D"
    assert at_bound_names({"D": (1e5 * (1 - 5e-6), 1.0, 1e5)}) == ""  # 5e-6 away: not at it
    assert at_bound_names({"R": (0.001, 0.001, 0.999), "D": (1.0, 1.0, 1e5)}) == "R;D"
    assert at_bound_names({"x": (1e-9, 0.0, 1.0)}) == "x"  # zero bound: relative to width


@pytest.mark.parametrize(
    "success, vb, n, r2, reason",
    [
        (False, OK, 10, 0.9, "fit did not converge"),
        (True, {**OK, "R": (0.999, 0.001, 0.999)}, 10, 0.9, "at bound: R"),
        (True, OK, 2, 0.9, "dof = 0"),
        (True, OK, 10, 0.5, "R^2 = 0.5 <= 0.5"),
        (True, OK, 10, -0.003, "R^2 = -0.003 <= 0.5"),
        (True, OK, 10, np.nan, "R^2 = nan <= 0.5"),
    ],
)
def test_each_condition_alone_untrusts(success, vb, n, r2, reason):
    q = fit_quality(success, vb, n, 2, r2, 0.5)
    assert not q["trusted"] and q["trust_reason"] == reason
    assert q["dof"] == n - 2


def test_good_fit_trusted():
    q = fit_quality(True, OK, 10, 2, 0.51, 0.5)
    assert q == {"at_bound": "", "dof": 8, "trusted": True, "trust_reason": ""}


def test_fit_on_hyperbola_trusted_and_linear_data_at_bound_untrusted():
    F = np.linspace(0.2, 13.0, 19)
    v = hyperbola_velocity_m_s(F, 13.39, 386.3, 0.1668, 0.0)
    r = fit_hyperbola(F, v, 13.39, 300.0, 0.3, (1.0, 1e5), (0.001, 0.999), 0.5)
    assert r["trusted"] and r["dof"] == 17 and r["at_bound"] == ""
    assert r["D_PDE_max_N_s_m"] == pytest.approx(386.3, rel=1e-6)
    # linear F-v data have no curvature: the fit runs to R -> 1, the bound (issue 10, item 4)
    lin = fit_hyperbola(F, -0.01 * (13.39 - F), 13.39, 300.0, 0.3, (1.0, 1e5), (0.001, 0.999),
                        0.5)
    assert "R_PDE" in lin["at_bound"] and not lin["trusted"]


def test_r_squared_along_the_force_axis_reads_the_same_curve_the_other_way():
    """r_squared_force_axis: 1 on points of the hyperbola; on noisy velocities it is
    1 - SS_res / SS_tot of the forces, each residual the point's force minus Eq. 7's force at
    the point's velocity (``hyperbola_force_N``), computed here from the fitted D and R, and
    it differs from the velocity R^2: near F_max the curve is steep in F(v), so the same
    velocity scatter weighs more along the force axis (the QR_F reading of issue 36)."""
    from qrmuscle.physics.theory import hyperbola_force_N

    F = np.linspace(0.9, 12.7, 19)
    v = hyperbola_velocity_m_s(F, 13.39, 474.0, 0.15, 0.0)
    exact = fit_hyperbola(F, v, 13.39, 300.0, 0.3, (1.0, 1e5), (0.001, 0.999), 0.5)
    assert exact["r_squared"] == pytest.approx(1.0, abs=1e-12)
    assert exact["r_squared_force_axis"] == pytest.approx(1.0, abs=1e-10)

    v_noisy = v + np.random.default_rng(3).normal(0.0, 0.004, F.size)
    r = fit_hyperbola(F, v_noisy, 13.39, 300.0, 0.3, (1.0, 1e5), (0.001, 0.999), 0.5)
    F_curve = hyperbola_force_N(v_noisy, 13.39, r["D_PDE_max_N_s_m"], r["R_PDE"], 0.0)
    by_hand = 1.0 - np.sum((F - F_curve) ** 2) / np.sum((F - F.mean()) ** 2)
    assert r["r_squared_force_axis"] == pytest.approx(by_hand, rel=1e-12)
    assert r["r_squared_force_axis"] < r["r_squared"] < 1.0
