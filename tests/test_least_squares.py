"""The batched Levenberg-Marquardt both simulation-in-the-loop fits use
(numerics.least_squares.batched_lm, issue 23): known answers, its convergence flag, its box."""

import numpy as np
import pytest

from qrmuscle.numerics.least_squares import NonFiniteStart, batched_lm

T = np.linspace(0.0, 2.0, 40)
TRUE = np.log([3.0, 1.7])  # y = a exp(-b t), fitted in (ln a, ln b)


def _residuals(data, sigma=1.0, calls=None):
    def r(X):
        if calls is not None:
            calls.append(X.shape[0])
        a, b = np.exp(X[:, :1]), np.exp(X[:, 1:2])
        return (a * np.exp(-b * T) - data) / sigma
    return r


def test_noise_free_data_are_recovered_and_the_fit_says_converged():
    data = 3.0 * np.exp(-1.7 * T)
    calls = []
    out = batched_lm(_residuals(data, 1e-3, calls), TRUE + [0.5, -0.4], [-5, -5], [5, 5],
                     dof=T.size - 2, max_iter=30, chi_tol=0.01, rel_step=1e-7)
    assert out["success"] and out["nfev"] <= 30
    np.testing.assert_allclose(out["x"], TRUE, atol=1e-6)
    assert out["chisqr"] < 1e-6
    # every call: the trial points (1 at the start, 4 after) and their 2 Jacobian lanes each
    assert calls[0] == 3 and set(calls[1:]) == {12}
    assert len(calls) == out["nfev"]
    assert out["J"].shape == (T.size, 2)


def test_a_fit_stopped_by_its_budget_is_not_converged():
    data = 3.0 * np.exp(-1.7 * T)
    out = batched_lm(_residuals(data, 1e-3), TRUE + [0.5, -0.4], [-5, -5], [5, 5],
                     dof=T.size - 2, max_iter=1, chi_tol=0.01, rel_step=1e-7)
    assert not out["success"] and out["nfev"] == 1


def test_the_box_holds_and_the_optimum_outside_it_ends_on_its_edge():
    data = 3.0 * np.exp(-1.7 * T)
    hi = np.log([2.0, 10.0])  # the true a = 3 lies above the box
    out = batched_lm(_residuals(data, 1e-3), np.log([1.0, 1.0]), [-5, -5], hi,
                     dof=T.size - 2, max_iter=30, chi_tol=0.01, rel_step=1e-7)
    assert np.all(out["x"] <= hi)
    assert out["x"][0] == pytest.approx(hi[0], abs=1e-3)


def test_a_non_finite_start_raises():
    def r(X):
        return np.full((X.shape[0], 3), np.nan)
    with pytest.raises(NonFiniteStart, match="not finite"):
        batched_lm(r, [0.0], [-1.0], [1.0], dof=2, max_iter=5, chi_tol=0.01, rel_step=1e-6)
