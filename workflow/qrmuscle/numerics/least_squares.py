"""Batched Levenberg-Marquardt least squares: one solver for the structure fit (issue 13) and
the identifiability study (issue 23).

The caller's residual function takes a batch of parameter vectors x (K, n_free) and returns
the weighted residuals (K, n_obs) of every one in one call (one batched integration: lanes
are cheap, sequential calls are what costs).  Each call of the solver evaluates, as lanes of
that one batch, four trial steps and their forward-difference Jacobians: the LM step at
damping lambda and 10 lambda and the former lengthened x3 and x9 (a line search: for a model
that misfits the data, Gauss-Newton steps are much too short and plain LM creeps).  The best
trial that lowers chi^2 is taken.  Converged (``success``) when the Gauss-Newton model
predicts a decrease of chi^2 below ``chi_tol`` times the reduced chi^2; no more than
``max_iter`` calls (the start's evaluation counts as one).
"""

from __future__ import annotations

import numpy as np


class NonFiniteStart(ValueError):
    """The residuals or their Jacobian at the start are not finite."""


def batched_lm(residuals, x0, lo, hi, dof, max_iter, chi_tol, rel_step):
    """Minimise sum(residuals(x)^2) over lo <= x <= hi (box: trial steps are clipped).

    ``residuals``: (K, n) -> (K, n_obs); ``dof``: degrees of freedom of the reduced chi^2 in
    the convergence test; ``rel_step``: forward-difference step in x.  Returns a dict: x,
    r (residuals at x), J (n_obs, n) d r / d x at x, chisqr, success, nfev (batched calls).
    """
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    nf = lo.size
    dof = max(int(dof), 1)

    def evaluate(xs):  # trial points and their Jacobian lanes: one batched call
        sets = [xs] + [xs + rel_step * np.eye(nf)[a] for a in range(nf)]
        r = residuals(np.stack(sets, axis=1).reshape(-1, nf)).reshape(xs.shape[0], nf + 1, -1)
        J = (r[:, 1:] - r[:, :1]) / rel_step  # (trials, nf, n_obs)
        return r[:, 0], np.swapaxes(J, 1, 2)

    x = np.clip(np.asarray(x0, dtype=float), lo, hi)
    r, J = (a[0] for a in evaluate(x[None]))
    if not (np.all(np.isfinite(r)) and np.all(np.isfinite(J))):
        raise NonFiniteStart("the residuals or their Jacobian at the fit's start are not "
                             "finite: no fit")
    chi, lam, calls, success = float(r @ r), 1e-3, 1, False
    while calls < max_iter:
        H, g = J.T @ J, J.T @ r
        D = np.diag(np.diag(H) + 1e-12)
        gn = -np.linalg.solve(H + lam * D, g)
        if -(2.0 * g @ gn + gn @ H @ gn) <= chi_tol * chi / dof:
            success = True
            break
        trials = [gn, 3.0 * gn, 9.0 * gn, -np.linalg.solve(H + 10.0 * lam * D, g)]
        xs = np.clip(x + np.array(trials), lo, hi)
        rt, Jt = evaluate(xs)
        calls += 1
        ct = np.sum(rt**2, axis=1)
        ct[~(np.isfinite(ct) & np.all(np.isfinite(Jt), axis=(1, 2)))] = np.inf  # rejected
        best = int(np.argmin(ct))
        if ct[best] < chi:
            x, r, J, chi = xs[best], rt[best], Jt[best], float(ct[best])
            lam = lam * 10.0 if best == 3 else max(lam / 3.0, 1e-9)
        else:
            lam *= 100.0
    return {"x": x, "r": r, "J": J, "chisqr": chi, "success": success, "nfev": calls}
