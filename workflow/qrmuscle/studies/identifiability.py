"""Can quick-release experiments reveal the muscle structure?  Simulation-in-the-loop fits.

The model's structural parameters theta = (D_PDE,max, R_PDE, k_SE) are fitted (the structure
fit's batched Levenberg-Marquardt, ``least_squares.batched_lm``) to observables by running the
model's own protocols inside the fit:

* QR_F: the CE velocity ``t_eval_s`` after release against each force (Eqs. 13, 14);
* QR_M: per mass, the peak shortening velocity v_max and its time t_vmax after release
  (Eqs. 13, 15).  F_CE at v_max is not used: in the model it equals m g for every theta (the
  acceleration is zero there), so it carries no information on theta.

Every evaluation is one batched integration: the parameter sets needed for the residual and
its forward-difference Jacobian are lanes of the same call (the muscle's parameters are
per-lane arrays), and each lane is integrated exactly as if it were alone.

F_AE,max is known (the isometric force) and held fixed.  Before fitting, the local
sensitivities d r / d ln(theta_j) (residuals in units of their noise) decide which parameters
an experiment can see at all; a parameter whose sensitivity column is zero (QR_F cannot see
k_SE: after release the SE length is constant, Eq. 14) is not fitted and is reported as not
determined, not as a number.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pandas as pd

from .manifold import peak_states
from ..protocols.quick_release import Muscle, SimulationError, simulate_qrf, simulate_qrm

PARAMETERS = ("D_PDE_max_N_s_m", "R_PDE", "k_SE_N_m")
R_PDE_MAX = 0.999  # upper fit bound of R_PDE (Eq. 5: 0 < R_PDE < 1)
KINDS = ("qrf_velocity_m_s", "qrm_v_max_m_s", "qrm_t_vmax_s")


class IdentifiabilityError(ValueError):
    """Observations or settings the fit cannot use; the message names what and why."""


@dataclass(frozen=True)
class Protocol:
    """Protocol timings shared by all simulated observations (seconds)."""

    t_release_s: float
    t_eval_s: float  # QR_F read-out after release
    qrm_t_max_s: float  # QR_M integration length after release (v_max lies well inside)
    convergence_tol: float = 1e-9  # run QR_M lanes to qrm_t_max_s


def muscle_sets(base: Muscle, thetas, repeat: int) -> Muscle:
    """A Muscle whose D, R, k are per-lane arrays: each parameter set repeated ``repeat`` times
    (lanes ordered set-major)."""
    th = np.atleast_2d(np.asarray(thetas, dtype=float))
    return replace(
        base,
        D_PDE_max_N_s_m=np.repeat(th[:, 0], repeat),
        R_PDE=np.repeat(th[:, 1], repeat),
        k_SE_N_m=np.repeat(th[:, 2], repeat),
    )


def qrf_velocities_m_s(base, geometry, solver, protocol, thetas, forces_N):
    """QR_F velocities (S, n_forces) of S parameter sets, one batched integration."""
    forces_N = np.asarray(forces_N, dtype=float)
    th = np.atleast_2d(thetas)
    S, n = th.shape[0], forces_N.size
    res = simulate_qrf(
        muscle_sets(base, th, n), geometry, solver, np.tile(forces_N, S), protocol.t_release_s,
        protocol.t_eval_s, protocol.t_eval_s, dt_pre_s=protocol.t_release_s,
    )
    return res.velocity_m_s.reshape(S, n)


def qrm_peaks(base, geometry, solver, protocol, thetas, masses_kg):
    """QR_M peak velocity and its time, each (S, n_masses), one batched integration.

    v_max is the first located velocity minimum (acceleration zero) within ``qrm_t_max_s``
    after release, where each lane stops (``stop_at_peak``: the later minima of a decaying
    oscillation are slower, and the steps before the stop are those of the whole run, so the
    peak is the same bits as the most negative minimum of the whole horizon; checked over the
    fits' parameter box for muscles from mouse to human in tests/test_beyond.py), or the end
    state when the approach is monotone (overdamped parameter sets met along a fit's path;
    see ``manifold.peak_states``).
    """
    masses_kg = np.asarray(masses_kg, dtype=float)
    th = np.atleast_2d(thetas)
    S, n = th.shape[0], masses_kg.size
    res = simulate_qrm(
        muscle_sets(base, th, n), geometry, solver, np.tile(masses_kg, S), protocol.t_release_s,
        protocol.qrm_t_max_s, [], convergence_tol=protocol.convergence_tol,
        t_max_s=protocol.qrm_t_max_s, dt_pre_s=protocol.t_release_s, stop_at_peak=True,
    )
    states, t, _, _ = peak_states(res)
    return states[:, 2].reshape(S, n), t.reshape(S, n)


class Problem:
    """Observations and the model that predicts them.

    ``observations``: table with columns ``kind`` (one of KINDS), ``condition`` (force in N for
    QR_F, mass in kg for QR_M), ``value`` and ``sigma`` (noise standard deviation, same unit).
    """

    def __init__(self, base, geometry, solver, protocol, observations: pd.DataFrame):
        obs = observations.reset_index(drop=True)
        unknown = set(obs["kind"]) - set(KINDS)
        if unknown:
            raise IdentifiabilityError(f"unknown observation kinds {sorted(unknown)}")
        if not len(obs):
            raise IdentifiabilityError("no observations")
        if np.any(~np.isfinite(obs["value"])) or np.any(obs["sigma"] <= 0):
            raise IdentifiabilityError("observations need finite values and sigma > 0")
        self.base, self.geometry, self.solver, self.protocol = base, geometry, solver, protocol
        self.obs = obs
        self.value = obs["value"].to_numpy(float)
        self.sigma = obs["sigma"].to_numpy(float)
        kinds = obs["kind"].to_numpy()
        cond = obs["condition"].to_numpy(float)
        self._qrf = kinds == KINDS[0]
        self._qrm_v = kinds == KINDS[1]
        self._qrm_t = kinds == KINDS[2]
        self.forces_N, self._fi = np.unique(cond[self._qrf], return_inverse=True)
        qrm = self._qrm_v | self._qrm_t
        self.masses_kg, mi = np.unique(cond[qrm], return_inverse=True)
        self._mi = np.empty(len(obs), dtype=np.int64)
        self._mi[qrm] = mi
        self.n_evaluations = 0

    def predict(self, thetas):
        """Model observables (S, n_obs) for S parameter sets (D, R, k), batched."""
        th = np.atleast_2d(np.asarray(thetas, dtype=float))
        out = np.empty((th.shape[0], len(self.obs)))
        if self.forces_N.size:
            v = qrf_velocities_m_s(self.base, self.geometry, self.solver, self.protocol, th,
                                   self.forces_N)
            out[:, self._qrf] = v[:, self._fi]
        if self.masses_kg.size:
            vm, tm = qrm_peaks(self.base, self.geometry, self.solver, self.protocol, th,
                               self.masses_kg)
            out[:, self._qrm_v] = vm[:, self._mi[self._qrm_v]]
            out[:, self._qrm_t] = tm[:, self._mi[self._qrm_t]]
        self.n_evaluations += 1
        return out

    def residuals(self, thetas):
        """Weighted residuals (model - data) / sigma, (S, n_obs)."""
        return (self.predict(thetas) - self.value) / self.sigma


def jacobian_log(problem: Problem, theta, rel_step=1e-4):
    """d r / d ln(theta_j), (n_obs, 3), by forward differences in one batched call.

    A parameter the observables do not depend on gets an exactly zero column (its lanes
    compute the same numbers as the base lanes).
    """
    theta = np.asarray(theta, dtype=float)
    sets = [theta] + [theta * np.where(np.arange(3) == j, 1.0 + rel_step, 1.0) for j in range(3)]
    r = problem.residuals(np.array(sets))
    return (r[1:] - r[0]).T / np.log1p(rel_step)


def sensitivity_table(J_log, zero_tol=1e-9):
    """Per parameter: sensitivity (column norm of d r / d ln theta, i.e. how many noise
    standard deviations a 100 % change moves the data) and ``seen`` (column norm above
    ``zero_tol`` times the largest)."""
    norms = np.linalg.norm(J_log, axis=0)
    top = float(np.max(norms)) if norms.size else 0.0
    return norms, norms > zero_tol * top


def covariance_summary(J, redchi, vary):
    """Standard errors and correlations (3 x 3, NaN for fixed parameters) from the Jacobian
    J (n_obs, n_varied) of the weighted residuals at the estimate: cov = (J^T J)^-1 * redchi
    (lmfit's scaling).  Computed here, not taken from lmfit, so that a parameter that ends
    at a bound or a fit stopped by max_iterations still gets its local confidence region;
    a singular J^T J gives NaN."""
    vi = [j for j, v in enumerate(vary) if v]
    err = np.full(3, np.nan)
    corr = np.full((3, 3), np.nan)
    H = J.T @ J
    if not np.all(np.isfinite(H)) or np.linalg.matrix_rank(H) < len(vi):
        return err, corr
    cov = np.linalg.inv(H) * float(redchi)
    sd = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    for a, ja in enumerate(vi):
        err[ja] = sd[a]
        for b, jb in enumerate(vi):
            corr[ja, jb] = cov[a, b] / (sd[a] * sd[b]) if sd[a] > 0 and sd[b] > 0 else np.nan
    return err, corr


FIT_CHI_TOL = 0.01  # converged: predicted chi^2 decrease below 0.01 reduced chi^2
# at a bound: within 0.1 % of it.  The box-clipped LM settles near an active bound, not on
# it (the default hw_qrm fit stops 4e-5 above D's lower bound), so fit.AT_BOUND_REL's 1e-6
# would call such a fit interior and its estimate a result.
AT_BOUND_REL = 1e-3


def fit(problem: Problem, theta_start, bounds, vary=(True, True, True), max_iterations=30,
        rel_step=1e-4):
    """Least-squares fit of the varied parameters in ln theta with the structure fit's
    batched Levenberg-Marquardt (``least_squares.batched_lm``: four trial steps and their
    forward-difference Jacobians are lanes of one batched integration per call; one solver
    for both).  ``success``: the Gauss-Newton model predicts a chi^2 decrease below
    FIT_CHI_TOL of the reduced chi^2 within ``max_iterations`` batched calls.  Returns a
    dict: estimate, stderr (NaN where not estimable), correlation matrix (3 x 3, NaN for
    fixed parameters), chi-square, evaluations (batched calls), success."""
    from ..numerics.least_squares import NonFiniteStart, batched_lm

    theta_start = np.asarray(theta_start, dtype=float)
    idx = [j for j, v in enumerate(vary) if v]
    if not idx:
        raise IdentifiabilityError("nothing to fit: every parameter is fixed")
    for j, n in enumerate(PARAMETERS):
        lo, hi = bounds[n]
        if not lo < theta_start[j] < hi:
            raise IdentifiabilityError(f"start value {n}={theta_start[j]:g} outside ({lo}, {hi})")
    lo = np.log([bounds[n][0] for n in PARAMETERS])[idx] + 1e-9
    hi = np.log([bounds[n][1] for n in PARAMETERS])[idx] - 1e-9
    n_obs = len(problem.obs)

    def theta_of(x):
        th = np.tile(theta_start, (x.shape[0], 1))
        th[:, idx] = np.exp(x)
        return th

    n0 = problem.n_evaluations
    try:
        out = batched_lm(lambda X: problem.residuals(theta_of(X)), np.log(theta_start[idx]),
                         lo, hi, n_obs - len(idx), int(max_iterations), FIT_CHI_TOL, rel_step)
    except NonFiniteStart as e:
        raise SimulationError(str(e)) from None
    est = theta_of(out["x"][None])[0]
    redchi = out["chisqr"] / max(n_obs - len(idx), 1)
    # d r / d theta = (d r / d ln theta) / theta: the local confidence region at the estimate
    err, corr = covariance_summary(out["J"] / est[idx], redchi, vary)
    return {
        "estimate": est,
        "stderr": err,
        "correlation": corr,
        "chisqr": float(out["chisqr"]),
        "redchi": float(redchi),
        "n_observations": int(n_obs),
        "evaluations": int(problem.n_evaluations - n0),
        "success": bool(out["success"]),
    }


def weighted_r_squared(problem: Problem, chisqr):
    """R^2 of a fit on the noise-weighted observations: 1 - chi^2 / sum ((y - mean) / sigma)^2,
    the mean taken per observation kind (velocities and times have different units)."""
    z = problem.obs.assign(w=problem.value / problem.sigma)
    tot = float(((z["w"] - z.groupby("kind")["w"].transform("mean")) ** 2).sum())
    return 1.0 - float(chisqr) / tot if tot > 0 else np.nan


def identify(problem: Problem, theta_true, theta_start, bounds, max_iterations, rel_stderr_max,
             rel_step=1e-4, r_squared_min=0.5):
    """Sensitivities at the start point, then a fit of the parameters the data can see.

    A parameter is ``identifiable`` when its sensitivity column is non-zero, the fit is
    trusted (``fit.fit_quality``: success, no fitted parameter at a bound, dof >= 1, the
    weighted R^2 of ``weighted_r_squared`` above ``r_squared_min``) and its fitted relative
    standard error is at most ``rel_stderr_max``; ``bias_significant`` marks an
    estimate more than 2 standard errors from the true value (a model-data mismatch).  A parameter
    with zero sensitivity is held at its start value and reported with estimate, stderr and
    rel_error NaN.
    Returns (rows: one dict per parameter, fit result dict).
    """
    from ..analysis.fit import fit_quality

    J0 = jacobian_log(problem, theta_start, rel_step)
    sens, seen = sensitivity_table(J0)
    res = fit(problem, theta_start, bounds, tuple(bool(s) for s in seen), max_iterations,
              rel_step)
    # the fit is a result only when trusted (fit.fit_quality: converged, nothing at a bound,
    # dof >= 1, weighted R^2 above r_squared_min); identifiable requires a trusted fit
    q = fit_quality(res["success"],
                    {n: (res["estimate"][j], *bounds[n]) for j, n in enumerate(PARAMETERS)
                     if seen[j]},
                    len(problem.obs), int(np.sum(seen)), weighted_r_squared(problem, res["chisqr"]),
                    r_squared_min, AT_BOUND_REL)
    res.update(q, converged=bool(res["success"]),
               reason="" if res["success"] else
               f"stopped after {max_iterations} batched calls (max_iterations)")
    rows = []
    for j, n in enumerate(PARAMETERS):
        est = res["estimate"][j] if seen[j] else np.nan
        se = res["stderr"][j] if seen[j] else np.nan
        rel_se = se / abs(est) if seen[j] and np.isfinite(se) else np.nan
        ok = bool(seen[j] and np.isfinite(rel_se) and rel_se <= rel_stderr_max
                  and q["trusted"])
        rows.append({
            "parameter": n,
            "true_value": float(theta_true[j]),
            "start_value": float(theta_start[j]),
            "estimate": float(est),
            "stderr": float(se),
            "rel_stderr": float(rel_se),
            "rel_error": float(est / theta_true[j] - 1.0) if seen[j] else np.nan,
            # precisely wrong: the estimate misses the true value by more than 2 stderr
            "bias_significant": bool(seen[j] and np.isfinite(se)
                                     and abs(est - theta_true[j]) > 2.0 * se),
            "sensitivity": float(sens[j]),
            "identifiable": ok,
            **{f"corr_{m}": float(res["correlation"][j, k]) for k, m in enumerate(PARAMETERS)},
        })
    return rows, res


# --- observations --------------------------------------------------------------------------


def synthetic_observations(base, geometry, solver, protocol, theta, qrf_forces_N, qrf_repeats,
                           qrm_masses_kg, qrm_repeats, sigma_v_m_s, sigma_t_s, rng=None):
    """Simulated data: the model's observables at ``theta``, each condition ``repeats`` times,
    with Gaussian noise (sigma_v on velocities, sigma_t on times) from ``rng`` (None: exact).

    Returns a dict {"qrf": table, "qrm": table} of observations (empty tables allowed).
    """
    th = np.asarray(theta, dtype=float)[None, :]
    out = {}
    F = np.repeat(np.asarray(qrf_forces_N, dtype=float), qrf_repeats)
    M = np.repeat(np.asarray(qrm_masses_kg, dtype=float), qrm_repeats)
    if F.size:
        v = qrf_velocities_m_s(base, geometry, solver, protocol, th, np.unique(F))[0]
        v = v[np.searchsorted(np.unique(F), F)]
        if rng is not None:
            v = v + sigma_v_m_s * rng.standard_normal(F.size)
        out["qrf"] = pd.DataFrame({"kind": KINDS[0], "condition": F, "value": v,
                                   "sigma": sigma_v_m_s})
    if M.size:
        vm, tm = qrm_peaks(base, geometry, solver, protocol, th, np.unique(M))
        k = np.searchsorted(np.unique(M), M)
        vm, tm = vm[0, k], tm[0, k]
        if rng is not None:
            vm = vm + sigma_v_m_s * rng.standard_normal(M.size)
            tm = tm + sigma_t_s * rng.standard_normal(M.size)
        out["qrm"] = pd.concat([
            pd.DataFrame({"kind": KINDS[1], "condition": M, "value": vm, "sigma": sigma_v_m_s}),
            pd.DataFrame({"kind": KINDS[2], "condition": M, "value": tm, "sigma": sigma_t_s}),
        ], ignore_index=True)
    return out


def hardware_observations(qrf_points, qrm_points, sigma_v_m_s, sigma_t_s):
    """Observations from the emulated rig's extracted points (hw/*_points.parquet).

    QR_F: the model is driven by the measured CE force (load cell), compared with the measured
    velocity.  QR_M: v_max and t_vmax per run (t_vmax counts from the release command, so it
    includes the electromagnet's delay: a systematic the model does not have).
    """
    qf = pd.DataFrame({"kind": KINDS[0], "condition": qrf_points["force_N"].to_numpy(float),
                       "value": qrf_points["velocity_m_s"].to_numpy(float),
                       "sigma": sigma_v_m_s})
    M = qrm_points["mass_kg"].to_numpy(float)
    qm = pd.concat([
        pd.DataFrame({"kind": KINDS[1], "condition": M,
                      "value": qrm_points["v_max_m_s"].to_numpy(float), "sigma": sigma_v_m_s}),
        pd.DataFrame({"kind": KINDS[2], "condition": M,
                      "value": qrm_points["t_vmax_s"].to_numpy(float), "sigma": sigma_t_s}),
    ], ignore_index=True)
    return {"qrf": qf, "qrm": qm}


def experiments(obs):
    """The three data sets of one source: QR_F alone, QR_M alone, both."""
    return {"qrf": obs["qrf"], "qrm": obs["qrm"],
            "both": pd.concat([obs["qrf"], obs["qrm"]], ignore_index=True)}


def relative_bounds(truth, factors, R_max=R_PDE_MAX):
    """Fit bounds relative to the true values (D, R, k): [lo x, hi x] of each, R_PDE's upper
    bound clipped into (0, 1) at ``R_max`` (Eq. 5 needs 0 < R_PDE < 1)."""
    lo, hi = (float(f) for f in factors)
    if not 0.0 < lo < 1.0 < hi:
        raise IdentifiabilityError(
            f"beyond.identifiability.bound_factors = {list(factors)}: need 0 < lo < 1 < hi")
    D, R, k = (float(x) for x in truth)
    return {"D_PDE_max_N_s_m": [lo * D, hi * D], "R_PDE": [lo * R, min(hi * R, R_max)],
            "k_SE_N_m": [lo * k, hi * k]}


def qrm_horizon_s(muscle, masses_kg, k_factor_lo, n_time_scales):
    """QR_M integration length of the study: ``n_time_scales`` times the slowest mass's time
    to its peak velocity (``physics.timescales.qrm_time_to_peak_s``: half the spring-mass
    period, or three slow time constants where overdamped) at the lowest k the fit may try
    (k x ``k_factor_lo``)."""
    from ..physics.timescales import qrm_time_to_peak_s

    k_lo = muscle.k_SE_N_m * k_factor_lo
    t_peak = qrm_time_to_peak_s(muscle.F_max_N, muscle.R_PDE, muscle.D_PDE_max_N_s_m, k_lo,
                                masses_kg)
    return float(n_time_scales * np.max(t_peak))


def _failed_rows(truth, start):
    nan = float("nan")
    return [{"parameter": n, "true_value": float(truth[j]), "start_value": float(start[j]),
             "estimate": nan, "stderr": nan, "rel_stderr": nan, "rel_error": nan,
             "bias_significant": False, "sensitivity": nan, "identifiable": False,
             **{f"corr_{m}": nan for m in PARAMETERS}} for j, n in enumerate(PARAMETERS)]


def _failed_fit(n_obs, reason):
    return {"redchi": float("nan"), "n_observations": int(n_obs), "evaluations": 0,
            "success": False, "at_bound": "", "dof": 0, "trusted": False,
            "trust_reason": "simulation failed", "converged": False, "reason": reason}


def study(par, model_cfg, solver_cfg, t_release_s, t_eval_s, force_min_N, cfg, source,
          qrf_points=None, qrm_points=None, log=None, r_squared_min=0.5):
    """The identifiability table of one data source ("sim": seeded noisy simulated data at
    the muscle's parameters; "hw": the emulated rig's extracted points), one row per
    (experiment, parameter); ``data`` is "<source>_qrf", "<source>_qrm" or "<source>_both".
    ``cfg`` is the config section ``beyond.identifiability``."""
    from ..protocols.quick_release import qrf_forces_N
    from ..protocols.build import geometry_from, muscle_from_row, solver_from

    base = muscle_from_row(par, model_cfg["q_AE"])
    geometry, solver = geometry_from(model_cfg), solver_from(solver_cfg)
    truth = np.array([base.D_PDE_max_N_s_m, base.R_PDE, base.k_SE_N_m])
    masses = np.asarray(cfg["qrm_masses_kg"], dtype=float)
    bounds = relative_bounds(truth, cfg["bound_factors"])
    protocol = Protocol(t_release_s=float(t_release_s), t_eval_s=float(t_eval_s),
                        qrm_t_max_s=qrm_horizon_s(base, masses, float(cfg["bound_factors"][0]),
                                                  float(cfg["qrm_t_max_time_scales"])))
    start = truth * np.asarray(cfg["start_factors"], dtype=float)
    for j, n in enumerate(PARAMETERS):
        lo, hi = bounds[n]
        if not lo < start[j] < hi:
            raise IdentifiabilityError(
                f"{base.name}: start value of {n} = {start[j]:.6g} lies outside its bounds "
                f"{[lo, hi]} (beyond.identifiability.start_factors x bound_factors)")
    if log:
        log(f"bounds {bounds}; QR_M horizon {protocol.qrm_t_max_s:.4g} s")
    sv, st = float(cfg["noise_velocity_m_s"]), float(cfg["noise_time_s"])
    if source == "sim":
        rng = np.random.Generator(np.random.PCG64(int(cfg["seed"])))
        forces = qrf_forces_N(base.F_max_N, force_min_N, cfg["qrf_steps"])
        obs = synthetic_observations(base, geometry, solver, protocol, truth, forces,
                                     cfg["qrf_repeats"], cfg["qrm_masses_kg"],
                                     cfg["qrm_repeats"], sv, st, rng)
    elif source == "hw":
        obs = hardware_observations(qrf_points, qrm_points, sv, st)
    else:
        raise IdentifiabilityError(f"unknown data source {source!r} (valid: sim, hw)")
    rows = []
    for exp, o in experiments(obs).items():
        problem = Problem(base, geometry, solver, protocol, o)
        try:
            prow, res = identify(problem, truth, start, bounds, int(cfg["max_iterations"]),
                                 float(cfg["rel_stderr_max"]), r_squared_min=r_squared_min)
        except SimulationError as e:  # a fit path the solver could not follow: a flagged row
            prow, res = _failed_rows(truth, start), _failed_fit(len(o), str(e))
        for r in prow:
            rows.append({"data": f"{source}_{exp}", **r, "redchi": res["redchi"],
                         "n_observations": res["n_observations"],
                         "evaluations": res["evaluations"], "success": res["success"],
                         "at_bound": res["at_bound"], "dof": res["dof"],
                         "trusted": res["trusted"], "trust_reason": res["trust_reason"],
                         "converged": res["converged"], "reason": res["reason"]})
        if log:
            est = ", ".join(f"{r['parameter']}={r['estimate']:.4g}+-{r['stderr']:.2g}"
                            for r in prow)
            log(f"{source}_{exp}: {est} ({res['evaluations']} batched evaluations)")
    return pd.DataFrame(rows)
