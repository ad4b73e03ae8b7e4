"""Lever datasets interpreted: the classic analysis a lab does by hand, the structure fitted
by simulation in the loop, the quick releases' kappa_v, and every run predicted.

* ``classic``: the project's own simple classic analysis (not the traditional method of
  Reuvers & Kistemaker, which is ``traditional.py``: its rows join classic.parquet with
  ``method`` starting "traditional"): SE stiffness from the force drop over each quick
  release's length step (the CE held during the step, kappa_v = 1 in the paper's terms);
  force-length from the isometric plateaus before the steps (a parabola in MTC length);
  force-velocity points from the step-ramp plateaus (v_CE = v_MTC: the SE length is constant
  where the force is) with an lmfit fit of Eq. 7 (kappa_v = 0, F_max from the force-length).
  Windows as the peer's (Reuvers & Kistemaker 2025): 5 samples before the step and at the
  force minimum after it; the 10-sample window of least force change in the first 70 % of
  the ramp.
* ``fit_structure``: every fitted run at once, each simulated (``lever_model``) from 50 ms
  before its stimulation with its recorded MTC length and stimulation, the force compared
  over the peer's error window; Levenberg-Marquardt in ln(theta) (``least_squares.
  batched_lm``) with forward-difference Jacobians whose parameter sets are lanes of one
  compiled call; 95 % profile-likelihood (``intervals.profile_intervals``)
  intervals of the headline quantities (F_max, A, B, k_SE at F_max), Wald intervals of the
  others; ``trusted`` with its reason.
* ``step_kappa``: per quick release, kappa_v = Delta l_SE / Delta L_MTC over the step (the
  share of the step the SE took; Eq. 3 integrated over the step) from the fitted structure,
  and the traditional stiffness it implies: k_trad = kappa_v k_SE (secant).
* ``predict``: every run, fitted or not, simulated from its first sample (the passive
  equilibrium) with its own length and stimulation; RMSE over the peer's window as % of the
  parameter set's F_max.  The peer's published parameter sets (dataset.yaml ``reference``
  entries with ``parameters``) are predicted by the same code on the same windows.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pandas as pd

from ..data.lever import PRE_ONSET_S, STEP_MIN
from ..numerics import intervals
from ..numerics.intervals import Z95, correlation_factor
from ..numerics.least_squares import batched_lm, frozen_jacobian_refits
from ..protocols import lever as lm
from . import traditional
from . import lever_trials
from .lever_trials import jackknife

FIT_NAMES = lm.FIT_NAMES
HEADLINE = ("F_max_N", "hill_A_N", "hill_B_m_s", "k_SE_at_Fmax_N_m")
W_DEFAULT = 0.5  # the peer's force-length width (fixed there too)
REL_STEP = 1e-5  # forward-difference step in ln(theta)
MAX_EVAL = 60  # LM: at most this many batched calls (trial steps, accepted steps' Jacobians)
CHI_TOL = 1e-3  # LM converged: predicted chi^2 decrease below this x the reduced chi^2
PROFILE_MAX_CALLS = 6  # profile refits: the start's evaluation and five chord steps
PROFILE_ROUNDS = 4  # secant steps of a profile side
BOUND_FACTOR = 20.0  # a parameter within start / 20 .. start * 20, unless
BOUND_FACTORS = {"l_SE0_m": 3.0, "l_CE_opt_m": 3.0, "l_PE0_m": 3.0,  # lengths: / 3 .. x 3
                 "k_PE_N_m2": 1e4}  # the PE's start from a few passive forces is rough
SUBSTEPS = 2  # RK4 steps per sample: at 2 kHz within 2e-5 N of 4 steps (1: 3e-4 N, tests)
# the fit's Jacobian by forward differences at one RK4 step per sample: about half the lanes'
# cost; the derivative of the integration error (3e-4 N at 2 kHz) is far below the
# differences' own error, and chi^2, the steps' acceptance and the optimum stay SUBSTEPS's
JACOBIAN_SUBSTEPS = 1
PEER_MODEL = lm.Options(se="quadratic", force_length="parabola", pe="quadratic",
                        activation="hatze", damper="hill", eccentric="hill")


def active_names(options: lm.Options, fixed: dict) -> list:
    """The fitted parameters this model has (fixed ones and unused ones left out)."""
    out = []
    for n in FIT_NAMES:
        if n in fixed:
            continue
        if n == "l_CE_opt_m" and options.force_length == "none" and \
                options.activation != "hatze":
            continue
        if n in ("k_PE_N_m2", "l_PE0_m") and options.pe == "none":
            continue
        out.append(n)
    return out


def kernel_params(theta: dict, options: lm.Options) -> np.ndarray:
    """The kernel's parameter vector (lever_model.P_NAMES) from named fit parameters."""
    quad = options.se == "quadratic"
    k = lm.se_k_from_stiffness(theta["k_SE_at_Fmax_N_m"], theta["F_max_N"], quad)
    return np.array([theta["F_max_N"], theta["hill_A_N"], theta["hill_B_m_s"], k,
                     theta["l_SE0_m"], theta.get("l_CE_opt_m", 1.0), theta.get("w", W_DEFAULT),
                     theta.get("k_PE_N_m2", 0.0), theta.get("l_PE0_m", 1.0),
                     theta["tau_act_s"], theta["tau_deact_s"]])


def peer_theta(p: dict) -> dict:
    """Named parameters from the peer's parameter names (fmax, a, b, ksee, ...)."""
    return {"F_max_N": p["fmax"], "hill_A_N": p["a"], "hill_B_m_s": p["b"],
            "k_SE_at_Fmax_N_m": 2.0 * math.sqrt(p["ksee"] * p["fmax"]), "l_SE0_m": p["lsee0"],
            "l_CE_opt_m": p["lce_opt"], "w": p.get("w", W_DEFAULT), "k_PE_N_m2": p["kpee"],
            "l_PE0_m": p["lpee0"], "tau_act_s": p["tact"], "tau_deact_s": p["tdeact"]}


# --- the simulation of a set of runs ----------------------------------------------------------


class Runs:
    """Inputs of a list of runs for ``lever_model.simulate``; ``mode`` "fit" simulates from
    PRE_ONSET_S before each error window to its end, "predict" the whole run from its first
    sample."""

    def __init__(self, runs, mode="fit"):
        self.runs = list(runs)
        self.inputs = lm.Inputs.from_runs([r.L_m for r in self.runs],
                                          [r.u() for r in self.runs],
                                          [r.dt_s for r in self.runs])
        self.w0 = np.array([r.window[0] for r in self.runs])
        self.w1 = np.array([r.window[1] for r in self.runs])  # exclusive
        if mode == "fit":
            pre = np.array([int(round(PRE_ONSET_S / r.dt_s)) for r in self.runs])
            self.s0 = np.maximum(self.w0 - pre, 0)
            self.s1 = self.w1 - 1  # last simulated sample: the window's last
        else:  # the whole run: every cycle of an unseen run is predicted
            self.s0 = np.zeros(len(self.runs), dtype=int)
            self.s1 = np.array([r.t_s.size - 1 for r in self.runs])
        self.data = np.concatenate([r.F_N[a:b] for r, a, b in zip(self.runs, self.w0,
                                                                   self.w1)])
        self.slices, n = [], 0
        for a, b in zip(self.w0, self.w1):
            self.slices.append(slice(n, n + b - a))
            n += b - a

    def simulate(self, P, options, substeps=None):
        """F_SE (S, n_runs, width) and l_CE of S kernel parameter sets on every run, at
        ``substeps`` RK4 steps per sample (default SUBSTEPS)."""
        P = np.atleast_2d(P)
        S, R = P.shape[0], len(self.runs)
        lanes_P = np.repeat(P, R, axis=0)
        run = np.tile(np.arange(R), S)
        F, lce = lm.simulate(lanes_P, options, self.inputs, run, np.tile(self.s0, S),
                             np.tile(self.s1, S), substeps=substeps or SUBSTEPS)
        return F.reshape(S, R, -1), lce.reshape(S, R, -1)

    def window_force(self, P, options, substeps=None):
        """Model force over the error windows, concatenated: (S, n_obs)."""
        F, _ = self.simulate(P, options, substeps)
        return np.concatenate([F[:, j, a:b] for j, (a, b) in enumerate(zip(self.w0, self.w1))],
                              axis=1)


# --- the fit -----------------------------------------------------------------------------------


class Problem:
    """Weighted residuals (model - data) / sigma of the fitted runs for batches of x =
    ln(theta of the active names)."""

    def __init__(self, runs: Runs, options, names, base: dict, sigma_N: float):
        self.runs, self.options, self.names, self.base = runs, options, list(names), dict(base)
        self.sigma = float(sigma_N)
        self.n_obs = runs.data.size
        self.n_calls = 0

    def jacobian_residuals(self, xs):
        """The residuals at JACOBIAN_SUBSTEPS RK4 steps per sample: their forward differences
        are the fit's Jacobian (``batched_lm(..., jacobian_residuals=)``)."""
        return self.residuals(xs, JACOBIAN_SUBSTEPS)

    def theta(self, x) -> dict:
        th = dict(self.base)
        th.update({n: float(math.exp(v)) for n, v in zip(self.names, x)})
        return th

    def residuals(self, xs, substeps=None):
        xs = np.atleast_2d(xs)
        P = np.array([kernel_params(self.theta(x), self.options) for x in xs])
        self.n_calls += 1
        F = self.runs.window_force(P, self.options, substeps)
        r = (F - self.runs.data[None, :]) / self.sigma
        r[~np.isfinite(r)] = 1e6  # a failed lane is a huge residual, never a silent number
        return r


def noise_sd_N(runs) -> float:
    """The force noise of the dataset: the median over runs of structure.noise_sd of the
    force over each error window."""
    from .structure import noise_sd

    return float(np.median([noise_sd(r.F_N[r.window[0]:r.window[1]]) for r in runs]))


def fit_structure(ds, start: dict, options=None, profiles=True):
    """The structure fit of the dataset's fitted runs; returns a dict with the table rows,
    the estimate, chi^2 statistics and the Runs used."""
    options = options or ds.options
    fixed = {"w": W_DEFAULT, **ds.fixed}
    names = active_names(options, fixed)
    base = {**start, **fixed}
    runs = Runs(ds.fitted(), "fit")
    sigma = noise_sd_N(runs.runs)
    prob = Problem(runs, options, names, base, sigma)
    bad = [n for n in names if not (np.isfinite(start[n]) and start[n] > 0)]
    if bad:  # ln(theta) needs a positive start: say which, never a NaN fit called converged
        raise ValueError(f"dataset '{ds.name}': the structure fit's start "
                         + ", ".join(f"{n} = {start[n]:.6g}" for n in bad)
                         + " is not positive (start_values from the classic analysis)")
    x0 = np.log([start[n] for n in names])
    f = np.log([BOUND_FACTORS.get(n, BOUND_FACTOR) for n in names])
    lo, hi = x0 - f, x0 + f
    n, k = prob.n_obs, len(names)
    dof = n - k
    # each lane is a compiled simulation of every run (lanes cost, calls hardly): one LM trial
    # a step, no line search, and the Jacobian's lanes only where the trial is accepted
    res = batched_lm(prob.residuals, x0, lo, hi, dof, MAX_EVAL, CHI_TOL, REL_STEP,
                     line_search=False, jacobian_on_accept=True,
                     jacobian_residuals=prob.jacobian_residuals)
    x, J, chi = res["x"], res["J"], res["chisqr"]
    redchi = chi / dof if dof > 0 else float("nan")
    infl = correlation_factor(res["r"], runs.slices)
    # chi^2 scaled by the reduced chi^2 where the residual exceeds the force noise (the Birge
    # ratio: a model misfit widens the intervals), never below the noise: a residual under
    # the data's resolution (noise_sd's floor, 1e-5 of the force range) gives no narrower
    # interval than that resolution supports; times the residuals' correlation
    scale = max(redchi, 1.0) * infl
    cov = None
    if np.all(np.isfinite(J)):
        cov = np.linalg.pinv(J.T @ J) * scale
    se_ln = np.sqrt(np.maximum(np.diag(cov), 0.0)) if cov is not None else np.full(k, np.nan)
    at_bound = (np.abs(x - lo) < 1e-6) | (np.abs(x - hi) < 1e-6)
    est = prob.theta(x)
    ci = {}
    for j, nme in enumerate(names):
        ci[nme] = (*intervals.log_edges(est[nme], se_ln[j], -Z95, Z95), "wald")
    F_hat = runs.window_force(kernel_params(est, options)[None], options)[0]
    finite = bool(np.all(np.isfinite(F_hat)))  # a failed lane is flagged, never a number
    rss = float(np.sum((F_hat - runs.data) ** 2)) if finite else float("nan")
    out = {"estimate": est, "names": names, "x": x, "se_ln": se_ln, "ci": ci,
           "at_bound": dict(zip(names, at_bound)), "chisqr": chi, "redchi": redchi,
           "dof": dof, "n_obs": n, "success": res["success"], "n_eval": res["nfev"],
           "sigma_N": sigma, "rss_N2": rss, "correlation_factor": infl,
           "aic": n * math.log(rss / n) + 2 * k if finite else float("nan"),
           "options": options, "runs": runs, "n_calls": prob.n_calls, "finite": finite,
           "sensitivity": np.linalg.norm(J, axis=0), "cov_ln": cov, "r": res["r"], "J": J,
           "problem": prob, "lo": lo, "hi": hi, "scale": scale}
    if profiles:
        add_profiles(out)
    return out


def add_profiles(fit):
    """The headline quantities' profile-likelihood intervals into ``fit["ci"]`` (in place;
    nothing where the fit has no covariance or no degrees of freedom)."""
    if fit["cov_ln"] is None or not fit["dof"] > 0:
        return
    res = {"x": fit["x"], "chisqr": fit["chisqr"], "r": fit["r"], "J": fit["J"]}
    names = [n for n in HEADLINE if n in fit["names"]]
    fit["ci"].update(profile_intervals(fit["problem"], res, names, fit["lo"], fit["hi"],
                                       fit["cov_ln"], fit["scale"]))


def profile_intervals(prob, res, names, lo, hi, cov, scale):
    """95 % profile-likelihood intervals of the fitted parameters ``names`` (the library's one
    routine, ``intervals.profile_intervals``): where (chi^2(x_j) - chi^2_min) / scale =
    Z95^2 (scale: max(1, reduced chi^2) x correlation_factor), the other parameters refitted
    at fixed x_j = ln theta_j (``least_squares.frozen_jacobian_refits``: the fit's Jacobian
    held, from the linearised conditional optimum, every side's refit a lane of one call).
    x_j is held inside its box: a profile that runs off (reaches the box before the
    threshold, or stays flat) gives an open side, NaN, with the method saying so.  Returns
    {name: (low, high, method)}, method "profile" or "profile (unbounded)" / "profile (at
    bound)"."""
    x_hat, chi_min = res["x"], res["chisqr"]
    k = x_hat.size
    se = {j: math.sqrt(max(cov[j, j], 1e-300)) for j in map(prob.names.index, names)}

    def refit(specs):
        K = len(specs)
        X0 = np.tile(x_hat, (K, 1))
        free = np.ones((K, k), bool)
        held = np.empty(K)
        for i, (j, c) in enumerate(specs):
            d = float(np.clip(x_hat[j] + c * se[j], lo[j], hi[j])) - x_hat[j]
            held[i] = d / se[j]
            X0[i] = np.clip(x_hat + cov[:, j] / cov[j, j] * d, lo, hi)
            X0[i, j] = x_hat[j] + d
            free[i, j] = False

        # the other parameters refitted with the fit's Jacobian held (a chord: one lane a
        # step, not a Jacobian's n + 1), every side's refit a lane of each call
        out = frozen_jacobian_refits(prob.residuals, X0, res["J"], lo, hi, PROFILE_MAX_CALLS,
                                     intervals.PROFILE_CHI_TOL, free=free,
                                     scale=np.full(K, scale))
        x = out["x"]
        bound = (np.abs(x - lo) < 1e-9) | (np.abs(x - hi) < 1e-9)
        return out["chisqr"], held, np.any(bound, axis=1)

    edges = intervals.profile_intervals(refit, se, scale, chi_min, rounds=PROFILE_ROUNDS)
    out = {}
    for j, (c_lo, c_hi, status) in edges.items():
        lo_j, hi_j = intervals.log_edges(math.exp(x_hat[j]), se[j], c_lo, c_hi)
        out[prob.names[j]] = (lo_j, hi_j, "profile" if status == "ok"
                              else f"profile ({status})")
    return out


def derived_rows(fit, trusted_fit, reasons):
    """The paper's damper parameters implied by the fitted Hill constants (Eqs. 11-12 with
    kappa_v = 0): R_PDE = A / (A + F_max), D_PDE,max = (A + F_max) / B, with Wald intervals by
    the delta method in ln(theta) (their profiles would cost a refit each)."""
    names, est, cov = fit["names"], fit["estimate"], fit["cov_ln"]
    if cov is None or not {"F_max_N", "hill_A_N", "hill_B_m_s"} <= set(names):
        return []
    A, F, B = est["hill_A_N"], est["F_max_N"], est["hill_B_m_s"]
    iA, iF, iB = (names.index(n) for n in ("hill_A_N", "F_max_N", "hill_B_m_s"))
    out = []
    for n, value, grad in (
            ("R_PDE", A / (A + F), {iA: 1.0 - A / (A + F), iF: -F / (A + F)}),  # Eq. 11
            ("D_PDE_max_N_s_m", (A + F) / B, {iA: A / (A + F), iF: F / (A + F), iB: -1.0})):
        g = np.zeros(len(names))
        for i, v in grad.items():
            g[i] = v
        se_ln = float(np.sqrt(max(g @ cov @ g, 0.0)))
        det = bool(se_ln < 0.5)
        ci_low, ci_high = intervals.log_edges(value, se_ln, -Z95, Z95)
        out.append({"parameter": n, "estimate": value, "stderr": value * se_ln,
                    "ci_low": ci_low, "ci_high": ci_high, "ci_method": "wald (Eqs. 11-12)",
                    "determined": det, "trusted": bool(trusted_fit and det),
                    "reason": "; ".join(reasons + ([] if det else [
                        "not determined by the data (standard error > 50 %)"]))})
    return out


TRUST_HALF_WIDTH = 0.5  # trusted: the interval's half-width at most 50 % of the estimate


def _trust(est, lo, hi, at_bound, fit_ok, reasons):
    """(trusted, reasons) of one quantity: the fit converged with finite forces, the value is
    not at its bound and its interval is finite and at most TRUST_HALF_WIDTH of it wide on
    either side: what a real muscle can pass.  The misfit is reported, not a veto."""
    ok, why = fit_ok, list(reasons)
    if at_bound:
        ok = False
        why.append("at its bound")
    if not (np.isfinite(lo) and np.isfinite(hi)):
        ok = False
        why.append("its interval is open")
    elif not (hi - lo) <= 2.0 * TRUST_HALF_WIDTH * est:
        ok = False
        why.append(f"its interval is wider than +-{TRUST_HALF_WIDTH:.0%} of the estimate")
    return bool(ok), why


def _envelope(*ci):
    """The interval the pipeline stands behind: the envelope of the given ones (NaN where
    any is open)."""
    lo = [c[0] for c in ci if c is not None]
    hi = [c[1] for c in ci if c is not None]
    if not lo or not all(np.isfinite(lo + hi)):
        return float("nan"), float("nan")
    return float(min(lo)), float(max(hi))


def structure_table(fit, ds, cv=None, reasons_extra=()):
    """structure.parquet rows: parameter, estimate, stderr, ci_low, ci_high, ci_method,
    determined, trusted, reason, and beside them each interval on its own (profile or Wald;
    jackknife over the trial folds of ``cv``, ``lever_trials.cross_validate``) and the fit's
    reduced chi^2.  ``ci_low, ci_high``: the envelope of the jackknife and the profile (Wald
    where no profile): the variability between trials and the likelihood's, the wider of
    either on each side.  Then R_PDE and D_PDE,max (Eqs. 11-12) and the derived quantities
    (``lever_trials.derived``)."""
    fit_ok, reasons = True, list(reasons_extra)
    if not fit["success"]:
        fit_ok = False
        reasons.append(f"not converged within {MAX_EVAL} batched evaluations")
    if not fit["finite"]:
        fit_ok = False
        reasons.append("the fitted model's force is not finite on some run")
    if not (fit["dof"] > 0):
        fit_ok = False
        reasons.append("no degrees of freedom")
    if cv is not None and not np.all(cv["converged"]):
        reasons.append(f"{int(np.sum(~cv['converged']))} of {cv['n_folds']} fold refits "
                       f"stopped short (jackknife intervals approximate)")
    K = 0 if cv is None else cv["n_folds"]
    jk_how = f"jackknife over {K} trial folds (t, {K - 1} dof)"
    misfit = {"redchi": fit["redchi"], "correlation_factor": fit["correlation_factor"]}
    rows = []
    thetas = [] if cv is None else [fit["problem"].theta(x) for x in cv["x"]]
    for j, n in enumerate(fit["names"]):
        est = fit["estimate"][n]
        lo, hi, how = fit["ci"][n]
        se = est * fit["se_ln"][j]
        determined = bool(np.isfinite(se) and se < 0.5 * est and fit["sensitivity"][j] > 0)
        jk = jackknife(est, [th[n] for th in thetas]) if thetas else (np.nan,) * 3
        ci = _envelope((lo, hi), jk[1:] if thetas else None)
        ok, why = _trust(est, *ci, fit["at_bound"][n], fit_ok and determined, reasons)
        if not determined:
            why.append("not determined by the data (no sensitivity, or standard error > 50 %)")
        rows.append({"parameter": n, "estimate": est, "stderr": se, "ci_low": ci[0],
                     "ci_high": ci[1], "ci_method": f"envelope of {how} and {jk_how}"
                     if thetas else how, "determined": determined, "trusted": ok,
                     "reason": "; ".join(why), "likelihood_ci_low": lo,
                     "likelihood_ci_high": hi, "likelihood_ci_method": how,
                     "jackknife_ci_low": jk[1], "jackknife_ci_high": jk[2], **misfit})
    extra = derived_rows(fit, fit_ok, reasons)
    d_hat = lever_trials.derived(fit["estimate"], fit["options"])
    d_reps = [lever_trials.derived(th, fit["options"]) for th in thetas]
    for n in lever_trials.DERIVED:
        v = d_hat[n]
        if not np.isfinite(v):
            continue
        jk = jackknife(v, [d[n] for d in d_reps]) if d_reps else (np.nan,) * 3
        ok, why = _trust(v, jk[1], jk[2], False, fit_ok, reasons)
        extra.append({"parameter": n, "estimate": v, "stderr": v * jk[0], "ci_low": jk[1],
                      "ci_high": jk[2], "ci_method": jk_how, "determined": bool(np.isfinite(
                          jk[0]) and jk[0] < 0.5), "trusted": ok, "reason": "; ".join(why)})
    for r in extra:
        r.setdefault("likelihood_ci_low", np.nan)
        r.setdefault("likelihood_ci_high", np.nan)
        r.setdefault("likelihood_ci_method", "")
        r.setdefault("jackknife_ci_low", np.nan)
        r.setdefault("jackknife_ci_high", np.nan)
        r.update(misfit)
    rows += extra
    for n, v in ds.fixed.items():
        rows.append({"parameter": n, "estimate": v, "stderr": 0.0, "ci_low": v, "ci_high": v,
                     "ci_method": "fixed", "determined": False, "trusted": False,
                     "reason": "fixed in dataset.yaml", "likelihood_ci_low": v,
                     "likelihood_ci_high": v, "likelihood_ci_method": "fixed",
                     "jackknife_ci_low": v, "jackknife_ci_high": v, **misfit})
    return pd.DataFrame(rows)


# --- classic analysis ------------------------------------------------------------------------


def _moving_average(x, n):
    if n <= 1:
        return x.copy()
    k = np.ones(n) / n
    pad = np.concatenate([np.full(n // 2, x[0]), x, np.full(n - 1 - n // 2, x[-1])])
    return np.convolve(pad, k, mode="valid")


def _active_part(run):
    """(a, b): the part of the error window where the force (smoothed over 10 ms) is above
    half its maximum: the tetanus, without the lever's movement at the onset."""
    a, b = run.window
    Fs = _moving_average(run.F_N, max(1, int(round(0.01 / run.dt_s))))
    on = np.nonzero(Fs[a:b] > 0.5 * Fs[a:b].max())[0]
    return a + int(on[0]), a + int(on[-1]) + 1


def classic_qr_windows(run):
    """The simple classic analysis' (pre, post) sample windows (5 samples each) of a quick
    release, the project's first reading of the peer's: the step is the fastest shortening
    within the tetanus; pre: the last sample before it where the length falls at less than
    5 % of the step's peak rate; post: the first sample from the step's peak on where the
    force rises again (its minimum); 2 samples before and 3 from each point.  The
    traditional method has its own, closer to the peer's code (``traditional.qr_windows``,
    which reproduce its published estimates); these stay so the classic rows stay what they
    were."""
    a, b = _active_part(run)
    dL = np.gradient(run.L_m)
    i_step = a + int(np.argmin(dL[a:b]))
    thr = 0.05 * dL[i_step]
    j = i_step
    while j > a and dL[j] <= thr:
        j -= 1
    p = j
    dF = np.gradient(run.F_N)
    j = i_step
    while j < b - 1 and dF[j] <= 0:
        j += 1
    q = j
    return (p - 2, p + 3), (q - 2, q + 3)


def ramp_end(run, i_step, n_s):
    """The sample after the ramp's last shortening one: the last sample from the step on
    where the lever (length smoothed over ``n_s`` samples) shortens faster than 2 % of the
    step's peak rate (as the peer's, the ramp ends where the lever stops shortening); the
    error window's end where that is within ``n_s`` samples of it (a ramp to the
    stimulation's offset, as on rats 1 and 2) or the lever never holds."""
    b = run.window[1]
    dLs = np.gradient(_moving_average(run.L_m, n_s))
    moving = np.nonzero(dLs[i_step:b] < 0.02 * min(float(dLs[i_step]), 0.0))[0]
    if moving.size == 0:
        return b
    last = i_step + int(moving[-1]) + 1
    return b if b - last <= n_s else last


def classic_sr_window(run):
    """The simple classic analysis' step-ramp plateau (``traditional.sr_window``: the
    traditional method's): the 10-sample window of least mean |dF/dt| (force smoothed
    over 10 ms) within the first 70 % of the ramp (from the step's end to where the lever
    stops shortening, ``ramp_end``: the stimulation's offset where the ramp runs to it, the
    ramp's own end where a fast ramp ends earlier and the length then holds)."""
    a, b = run.window
    dL = np.gradient(run.L_m)
    i_step = a + int(np.argmin(dL[a:b]))
    n_s = max(1, int(round(0.01 / run.dt_s)))
    Ls = _moving_average(run.L_m, n_s)
    dLs = np.gradient(Ls)
    e = ramp_end(run, i_step, n_s)
    j = i_step
    ramp = np.median(dLs[i_step:e])
    while j < e - 1 and dLs[j] < 2.0 * ramp:
        j += 1  # the step itself: more than twice the ramp's rate
    start = min(j, b - 10)
    end = min(max(start + int(0.7 * (e - start)), start + 10), b)
    Fs = _moving_average(run.F_N, n_s)
    g = np.abs(np.gradient(Fs))
    c = np.convolve(g[start:end], np.ones(10) / 10, mode="valid")
    slack = np.convolve(run.F_N[start:end] <= 0.01 * run.F_N[a:b].max(), np.ones(10),
                        mode="valid") > 0
    c[slack] = np.inf  # a slack SE (no force) is no plateau of the force-velocity relation
    i = start + int(np.argmin(c))
    return i, i + 10


def classic(ds, F_max_N=None):
    """The classic analysis; returns (table rows, per-step points, per-ramp points)."""
    from lmfit import Parameters, minimize

    quad = ds.options.se == "quadratic"
    qr = [r for r in ds.fitted() if r.protocol == "quick_release"]
    sr = [r for r in ds.fitted() if r.protocol == "step_ramp"]
    steps = []
    for r in qr:
        (p0, p1), (q0, q1) = classic_qr_windows(r)
        steps.append({"file": r.file, "F_pre_N": r.F_N[p0:p1].mean(),
                      "F_post_N": r.F_N[q0:q1].mean(), "L_pre_m": r.L_m[p0:p1].mean(),
                      "L_post_m": r.L_m[q0:q1].mean(), "i_pre": p0, "i_post": q0})
    steps = pd.DataFrame(steps)
    # a step the windows did not catch (the tetanus's force too low to hold the release, the
    # step outside its half-maximum part) is flagged and left out, never a NaN stiffness
    dL_all = (steps["L_pre_m"] - steps["L_post_m"]).to_numpy()
    caught = dL_all > 0.5 * STEP_MIN * steps["L_pre_m"].to_numpy()
    steps["used"] = caught
    steps["reason"] = np.where(caught, "", "no length step between the windows (the step lies "
                               "outside the tetanus's half-maximum force)")
    if not caught.any():
        raise ValueError(f"dataset '{ds.name}': no quick release's step was caught by the "
                         f"classic windows")
    use = steps["used"].to_numpy()
    dL = dL_all[use]
    if quad:  # sqrt(F_pre) - sqrt(F_post) = sqrt(k) |dL| (F = k (l - l0)^2)
        dy_all = (np.sqrt(steps["F_pre_N"].clip(lower=0))
                  - np.sqrt(steps["F_post_N"].clip(lower=0))).to_numpy()
    else:
        dy_all = (steps["F_pre_N"] - steps["F_post_N"]).to_numpy()
    k_i = np.full(len(steps), np.nan)
    k_i[use] = (dy_all[use] / dL) ** 2 if quad else dy_all[use] / dL
    steps["k_trad_N_m"] = k_i
    dy = dy_all[use]
    slope = float(np.sum(dy * dL) / np.sum(dL * dL))
    k_law = slope ** 2 if quad else slope
    # force-length: the isometric plateaus before the steps (parabola in MTC length)
    Lp, Fp = steps["L_pre_m"].to_numpy()[use], steps["F_pre_N"].to_numpy()[use]
    pars = Parameters()
    i_top = int(np.argmax(Fp))
    pars.add("F_max", value=float(Fp.max()), min=0.0)
    pars.add("L_opt", value=float(Lp[i_top]))
    pars.add("W", value=float(max(np.ptp(Lp), 1e-4)), min=1e-6)
    fl = minimize(lambda p: p["F_max"] * (1 - ((Lp - p["L_opt"]) / p["W"]) ** 2) - Fp, pars)
    F_max = float(fl.params["F_max"].value) if F_max_N is None else F_max_N
    k_at = 2.0 * math.sqrt(k_law * F_max) if quad else k_law
    # force-velocity: the ramps' plateaus, Eq. 7 with kappa_v = 0 (F_max fixed)
    pts = []
    for r in sr:
        i, j = classic_sr_window(r)
        v = float(np.polyfit(r.t_s[i:j], r.L_m[i:j], 1)[0])
        pts.append({"file": r.file, "force_N": float(r.F_N[i:j].mean()), "velocity_m_s": v,
                    "i_start": i})
    pts = pd.DataFrame(pts)
    F, v = pts["force_N"].to_numpy(), pts["velocity_m_s"].to_numpy()
    # start: the linear form (F + A) v = -B (F_max - F) in A, B
    M = np.column_stack([v, F_max - F])
    A0, B0 = np.linalg.lstsq(M, -F * v, rcond=None)[0]
    pv = Parameters()
    pv.add("A", value=float(max(A0, 0.05 * F_max)), min=1e-6 * F_max, max=10 * F_max)
    pv.add("B", value=float(max(B0, 1e-4)), min=1e-9)
    fv = minimize(lambda p: -p["B"] * (F_max - F) / (F + p["A"]) - v, pv)
    rows = [
        {"parameter": "k_SE_at_Fmax_N_m", "estimate": k_at,
         "method": "simple classic: force drop over each quick release's step (CE held, "
                   "no PE subtraction), "
                   f"{'quadratic' if quad else 'linear'} SE law, at F_max"},
        {"parameter": "k_SE_law", "estimate": k_law,
         "method": "simple classic: the SE law's k from the same steps (N/m^2 "
                   "quadratic, N/m linear)"},
        {"parameter": "F_max_N", "estimate": F_max,
         "method": "simple classic: force-length parabola in MTC length through the "
                   "isometric plateaus before the steps"},
        {"parameter": "L_MTC_opt_m", "estimate": float(fl.params["L_opt"].value),
         "method": "simple classic: MTC length of the force-length parabola's top"},
        {"parameter": "hill_A_N", "estimate": float(fv.params["A"].value),
         "method": "simple classic: Eq. 7 (kappa_v = 0) fitted with lmfit to the "
                   "step-ramp plateaus (v_CE = v_MTC, F_CE = F_SE), F_max from the force-length"},
        {"parameter": "hill_B_m_s", "estimate": float(fv.params["B"].value),
         "method": "simple classic: as hill_A_N"},
    ]
    return pd.DataFrame(rows), steps, pts, {"fl": fl, "fv": fv}


def start_values(ds, cl_rows, steps):
    """Start theta for the structure fit from the classic analysis: F_max, A, B as classic,
    the stiffness at F_max x 1.25 (the traditional method underestimates it), lengths from
    the force-length parabola (l_opt = its MTC width / w; the SE's rest length the rest of
    the optimum MTC length), the PE from the passive forces before stimulation, tau 30 ms."""
    c = dict(zip(cl_rows["parameter"], cl_rows["estimate"]))
    quad = ds.options.se == "quadratic"
    F_max = c["F_max_N"]
    k_at = 1.25 * c["k_SE_at_Fmax_N_m"]
    k_law = lm.se_k_from_stiffness(k_at, F_max, quad)
    W = _fl_width(steps, F_max, c["L_MTC_opt_m"])
    l_opt = W / W_DEFAULT
    l_SE0 = c["L_MTC_opt_m"] - l_opt - (lm.se_length_m(F_max, k_law, 0.0, quad))
    st = {"F_max_N": F_max, "hill_A_N": c["hill_A_N"], "hill_B_m_s": c["hill_B_m_s"],
          "k_SE_at_Fmax_N_m": k_at, "l_SE0_m": l_SE0, "l_CE_opt_m": l_opt,
          "tau_act_s": 0.03, "tau_deact_s": 0.03}
    # PE: passive force before the stimulation against the CE length there
    Lp, Fp = [], []
    for r in ds.fitted():
        a = r.window[0]
        n = max(1, int(round(PRE_ONSET_S / r.dt_s)))
        Lp.append(r.L_m[max(a - n, 0):a].mean())
        Fp.append(r.F_N[max(a - n, 0):a].mean())
    Lp, Fp = np.array(Lp), np.array(Fp)
    lce = Lp - np.array([lm.se_length_m(f, k_law, l_SE0, quad) for f in Fp])
    ok = Fp > 0.01 * F_max
    if ok.sum() >= 3:
        s, i = np.polyfit(lce[ok], np.sqrt(Fp[ok]), 1)
        k_pe, l_pe0 = max(s, 1e-6) ** 2, -i / s if s > 0 else lce.min()
    else:
        k_pe, l_pe0 = 0.01 * F_max / (0.1 * l_opt) ** 2, float(lce.max())
    st.update({"k_PE_N_m2": float(k_pe), "l_PE0_m": float(l_pe0)})
    return st


def plausible_start(start, ds) -> bool:
    """Whether the classic analysis's start values are a muscle: every one positive and
    finite, F_max at most 5 x the largest force recorded, l_CE,opt and l_SE0 each shorter
    than the longest MTC length.  (On half of a rat's trials the simple classic force-length
    parabola can open the wrong way: an F_max of kilonewtons, a negative SE length.)"""
    if not all(np.isfinite(v) and v > 0 for v in start.values()):
        return False
    F_rec = max(float(np.max(r.F_N)) for r in ds.fitted())
    L_max = max(float(np.max(r.L_m)) for r in ds.fitted())
    return bool(start["F_max_N"] <= 5.0 * F_rec and start["l_CE_opt_m"] < L_max
                and start["l_SE0_m"] < L_max)


HILL_A_REL_START = (0.1, 1.5)  # a / F_max of the fit's start: the range muscles are reported in


def hill_start_in_range(start) -> dict:
    """The start with a / F_max moved into HILL_A_REL_START where it lies outside, B changed
    with it so that the force-velocity slope at isometric, dv/dF = B / (F_max + A) (Eq. 7),
    stays the start's: the one thing slow step-ramps determine.  The fit's bounds are the
    start x/÷ 20, so a start whose curvature ran to a bound (step-ramps that all lie below a
    third of v_max fit a straight line, a -> 0) would pin A there; from inside the range the fit
    is free to go where the trials take it."""
    F, A, B = start["F_max_N"], start["hill_A_N"], start["hill_B_m_s"]
    lo, hi = HILL_A_REL_START
    A_in = min(max(A, lo * F), hi * F)
    if A_in == A:
        return start
    return {**start, "hill_A_N": A_in, "hill_B_m_s": B * (F + A_in) / (F + A)}


def traditional_start(start, trad) -> dict:
    """Start values from the traditional method's estimates (``traditional.traditional``'s
    parameters in the peer's names) where the classic ones are not a muscle; its time
    constants are not estimated there: kept."""
    p = {"a": trad["a"], "b": trad["b"], "tact": start["tau_act_s"],
         "tdeact": start["tau_deact_s"], **trad}
    th = peer_theta(p)
    return {**start, **{k: v for k, v in th.items() if k in start}}


def _fl_width(steps, F_max, L_opt):
    steps = steps[steps["used"]]
    Lp, Fp = steps["L_pre_m"].to_numpy(), steps["F_pre_N"].to_numpy()
    frac = np.clip(1 - Fp / F_max, 1e-6, None)
    W = np.abs(Lp - L_opt) / np.sqrt(frac)
    keep = Fp < 0.97 * F_max
    return float(np.median(W[keep])) if keep.any() else float(max(np.ptp(Lp), 1e-3))


# --- kappa_v over the steps, predictions --------------------------------------------------------


def step_kappa(fit, ds, steps, k_SE_classic):
    """Per quick release: the CE's and the SE's share of the step from the fitted structure
    (kappa_v = Delta l_SE / Delta L_MTC between the classic windows), and the traditional
    stiffness that share implies (kappa_v x the structure's), beside the classic one."""
    used = set(steps.loc[steps["used"], "file"])
    qr = [r for r in ds.fitted() if r.protocol == "quick_release" and r.file in used]
    runs = Runs(qr, "fit")
    P = kernel_params(fit["estimate"], fit["options"])
    _, lce = runs.simulate(P, fit["options"])
    rows = []
    for j, r in enumerate(qr):
        s = steps.set_index("file").loc[r.file]
        p0, q0 = int(s["i_pre"]), int(s["i_post"])
        dce = lce[0, j, q0:q0 + 5].mean() - lce[0, j, p0:p0 + 5].mean()
        dL = s["L_post_m"] - s["L_pre_m"]
        rows.append({"file": r.file, "F_pre_N": s["F_pre_N"], "F_post_N": s["F_post_N"],
                     "dL_MTC_m": dL, "dl_CE_m": dce, "dl_SE_m": dL - dce,
                     "kappa_v": (dL - dce) / dL, "k_trad_N_m": s["k_trad_N_m"]})
    out = pd.DataFrame(rows)
    w = out["dL_MTC_m"].to_numpy() ** 2
    kbar = float(np.sum(out["kappa_v"] * w) / np.sum(w))
    k_struct = fit["estimate"]["k_SE_at_Fmax_N_m"]
    summary = {"kappa_v_weighted": kbar, "k_SE_structure_N_m": k_struct,
               "k_SE_classic_N_m": k_SE_classic, "classic_over_structure": k_SE_classic / k_struct,
               "implied_classic_N_m": kbar * k_struct}
    return out, summary


def predict(ds, theta, options, source):
    """Every run simulated from its first sample with ``theta``: RMSE over the peer's window."""
    runs = Runs(ds.runs, "predict")
    P = kernel_params(theta, options)
    F, lce = runs.simulate(P, options)
    rows = []
    for j, r in enumerate(ds.runs):
        a, b = r.window
        e = F[0, j, a:b] - r.F_N[a:b]
        rmse = float(np.sqrt(np.mean(e ** 2))) if np.all(np.isfinite(e)) else float("nan")
        rows.append({"source": source, "file": r.file, "protocol": r.protocol, "fitted": r.fit,
                     "rmse_N": rmse, "rmse_pct_Fmax": 100.0 * rmse / theta["F_max_N"],
                     "t_start_s": float(r.t_s[a]), "t_end_s": float(r.t_s[b - 1]),
                     "simulated": bool(np.all(np.isfinite(e))),
                     "protocol_check": r.protocol_check,
                     "protocol_array": json.dumps([list(map(str, x)) for x in r.protocol_array])})
    return pd.DataFrame(rows), F, lce


# --- the whole analysis of one dataset -------------------------------------------------------


def analyse(ds):
    """Classic and traditional analyses; the structure fitted for every model candidate and
    the one chosen by cross-validation across the fitted trials (``lever_trials``; a dataset
    with one candidate keeps it); its intervals, kappa_v of the steps, predictions of every
    run (ours, the other candidates', the variants' and the references' with full parameter
    sets) and the work of every cycle of the unseen runs; every table of the lever rule."""
    cl, steps, ramps, _ = classic(ds)
    trad = _traditional(ds)
    start = start_values(ds, cl, steps)
    if not plausible_start(start, ds) and trad is not None:
        start = traditional_start(start, trad)
    start = hill_start_in_range(start)
    cands = tuple(ds.candidates) or (ds.options,)
    fits = [fit_structure(ds, start, options=c, profiles=False) for c in cands]
    cvs = [lever_trials.cross_validate(f) for f in fits]
    i_best = choose_model(fits, cvs)
    fit, cv = fits[i_best], cvs[i_best]
    add_profiles(fit)
    table = structure_table(fit, ds, cv)
    # the force-velocity band over the speeds the step-ramps' plateaus covered
    v_cov = max(float(np.max(-ramps["velocity_m_s"].to_numpy())), 0.0) if len(ramps) else 0.0
    band = lever_trials.fv_band(fit, cv, v_cov, n=lever_trials.FV_POINTS if v_cov > 0 else 0)
    k_classic = float(cl.set_index("parameter").loc["k_SE_at_Fmax_N_m", "estimate"])
    kap, ksum = step_kappa(fit, ds, steps, k_classic)
    if trad is not None:  # the traditional method's stiffness against the structure's
        k_trad = 2.0 * math.sqrt(trad["ksee"] * trad["fmax"])
        ksum.update({"k_SE_traditional_N_m": k_trad,
                     "traditional_over_structure": k_trad / ksum["k_SE_structure_N_m"]})
    preds, F_model, _ = predict(ds, fit["estimate"], fit["options"], "structure")
    parts, curves = [preds], {"structure": F_model}
    F_max = {"structure": fit["estimate"]["F_max_N"]}  # of each curve's parameter set
    for e in ds.reference:
        if "parameters" in e:
            p, F_ref, _ = predict(ds, peer_theta(e["parameters"]), PEER_MODEL, e["source"])
            parts.append(p)
            curves[e["source"]] = F_ref
            F_max[e["source"]] = float(e["parameters"]["fmax"])
    # the paper's own eccentric branch (the damper continued) on the same fitted structure:
    # the fitted runs shorten or hold, so only the lengthening of unseen runs can tell them apart
    if fit["options"].eccentric != "damper":
        alt = replace(fit["options"], eccentric="damper")
        src = "structure, eccentric branch of the paper's damper"
        p, F_alt, _ = predict(ds, fit["estimate"], alt, src)
        parts.append(p)
        curves[src] = F_alt
        F_max[src] = fit["estimate"]["F_max_N"]
    label = "chosen (cross-validation)" if len(cands) > 1 else "chosen (dataset.yaml model)"
    models = [model_row(fit, label, preds, cv, True)]
    for i, (f, c) in enumerate(zip(fits, cvs)):
        if i == i_best:
            continue
        src = f"candidate {_diff(fit['options'], f['options'])}"
        p, F_c, _ = predict(ds, f["estimate"], f["options"], src)
        parts.append(p)
        curves[src] = F_c
        F_max[src] = f["estimate"]["F_max_N"]
        models.append(model_row(f, src, p, c, False, cv))
    for v in ds.compare_models:  # each variant refitted from the chosen estimate
        fv = fit_structure(ds, {**start, **fit["estimate"]}, options=v, profiles=False)
        src = f"variant {_diff(fit['options'], v)}"
        pv, _, _ = predict(ds, fv["estimate"], v, src)
        models.append(model_row(fv, _diff(fit["options"], v), pv,
                                lever_trials.cross_validate(fv), False))
        parts.append(pv)
    predictions = pd.concat(parts, ignore_index=True)
    classic_table = pd.concat([cl] + ([] if trad is None else [
        traditional.traditional_rows(trad)]), ignore_index=True)
    phases = phase_errors(ds, curves, F_max)
    summary = prediction_summary(predictions, ds)
    comparison = comparison_table(table, cl, ds)
    kap_summary = pd.DataFrame([ksum])
    return {"phase_errors": phases, "models": pd.DataFrame(models),
            "classic": classic_table, "steps": steps, "ramps": ramps, "fit": fit, "cv": cv,
            "structure": table, "cycles": cycles_table(ds, curves),
            "isometric_timing": timing_table(ds, curves),
            "kappa_steps": kap, "kappa_summary": kap_summary, "predictions": predictions,
            "fv_band": band,
            "prediction_summary": summary, "comparison": comparison, "curves": curves}


def eligible(fit) -> bool:
    """A candidate fit that is a result: converged, finite forces on every run, no parameter
    that the data see at its bound.  (A parameter the residuals do not depend on, a PE that
    the fit made slack in every run, may end on its bound: it is reported undetermined, the
    fit does not rest on it.)  Only these take part in the model choice."""
    seen = dict(zip(fit["names"], fit["sensitivity"] > 0))
    bound = [n for n, b in fit["at_bound"].items() if b and seen[n]]
    return bool(fit["success"] and fit["finite"] and not bound)


def choose_model(fits, cvs) -> int:
    """The candidate with the lowest cross-validation criterion (mean held-out RMSE across
    the fitted trials, ``lever_trials.cross_validate``) among the eligible ones (``eligible``;
    among all where none is), ties to the first listed.  The runs a dataset never fits (its
    unseen cycles) take no part: they judge the choice, they never make it."""
    ok = [i for i, f in enumerate(fits) if eligible(f)] or list(range(len(fits)))
    return min(ok, key=lambda i: (cvs[i]["cv_rmse_pct"], i))


def run_cycles(r, definition="lo"):
    """The cycles of a run's length course: workloopR's (``numerics.cycles.cycles``, as
    ``workloop.cycle_table`` cuts them: definition ``definition``, the cycle frequency read
    from the length course, about the run's median length), or, where that finds none (its
    peaks need a quarter period of rising samples: a stretch-shortening course whose stretch
    is fast has none), peak to peak by the length's
    own maxima (scipy.signal.find_peaks: at least half a period apart, standing out by half
    the length's range).  Returns (cycles as dicts with cycle, i_first, i_last, t_start_s,
    t_end_s, cycle_frequency_Hz, definition), [] where neither finds a cycle."""
    from scipy.signal import find_peaks

    from ..numerics.cycles import CycleError, cycle_frequency_from_length, cycles

    x = r.L_m - float(np.median(r.L_m))
    try:
        f = cycle_frequency_from_length(r.t_s, x, r.rate_Hz)
    except CycleError:
        return []
    try:
        found = cycles(x, r.rate_Hz, f, definition)
    except CycleError:
        found = []
    if found:
        return [{"cycle": k + 1, "i_first": a, "i_last": b, "t_start_s": float(r.t_s[a]),
                 "t_end_s": float(r.t_s[b]), "cycle_frequency_Hz": float(f),
                 "definition": definition} for k, (a, b) in enumerate(found)]
    pk, _ = find_peaks(x, distance=max(1, int(0.5 * r.rate_Hz / f)),
                       prominence=0.5 * float(np.ptp(x)))
    return [{"cycle": k + 1, "i_first": int(a) + 1, "i_last": int(b),
             "t_start_s": float(r.t_s[a + 1]), "t_end_s": float(r.t_s[b]),
             "cycle_frequency_Hz": float(f), "definition": "p2p (length maxima)"}
            for k, (a, b) in enumerate(zip(pk[:-1], pk[1:]))]


def cycles_table(ds, curves, definition="lo"):
    """cycles.parquet rows: every cycle of every unseen (``free``) run (``run_cycles``), with
    its net work, net power and peak power for the measured force and for each model
    source's predicted force (``curves``: source -> F (1, n_runs, width) as ``predict``
    returns it, the whole run), each on the same samples.  Model rows carry
    ``work_error_pct`` = 100 (predicted - measured) / |measured| and ``work_error_J``;
    ``stimulated`` says whether the stimulation was on in the cycle (a passive cycle's net
    work is near 0, its error in % says little)."""
    cols = ["file", "cycle", "source", "definition", "t_start_s", "t_end_s", "net_work_J",
            "net_power_W", "peak_power_W", "net_power_workloopR_W", "cycle_frequency_Hz",
            "stimulated", "work_error_pct", "work_error_J"]
    rows = []
    for j, r in enumerate(ds.runs):
        if r.protocol != "free":
            continue
        u = r.u()
        v = _shortening_speed(r)  # once a run: every cycle's and source's peak power
        for c in run_cycles(r, definition):
            i0, i1 = c["i_first"], c["i_last"]
            base = {k: c[k] for k in ("cycle", "definition", "t_start_s", "t_end_s",
                                      "cycle_frequency_Hz")}
            base["stimulated"] = bool(np.any(u[i0:i1 + 1] > 0.5))
            meas = _cycle_work(r, r.F_N, c, v)
            rows.append({"file": r.file, "source": "measured", **base, **meas,
                         "work_error_pct": np.nan, "work_error_J": np.nan})
            W = meas["net_work_J"]
            for src, F in curves.items():
                Fp = F[0, j, :r.t_s.size]  # the run's own samples (the lanes are padded)
                if not np.all(np.isfinite(Fp[i0:i1 + 1])):
                    continue
                pw = _cycle_work(r, Fp, c, v)
                rows.append({"file": r.file, "source": src, **base, **pw,
                             "work_error_pct": 100.0 * (pw["net_work_J"] - W) / abs(W)
                             if W != 0 else np.nan, "work_error_J": pw["net_work_J"] - W})
    return pd.DataFrame(rows, columns=cols)


def timing_table(ds, curves, rising_pct=(10.0, 50.0, 90.0), relaxing_pct=(90.0, 50.0)):
    """isometric_timing.parquet rows of a structure dataset: the events of every isometric
    tetanus (``workloop.isometric_timing``: the stimulation's onset, the peak, rising and
    relaxing set points in % of the force developed above the force at the onset) for the
    measured force and for each model source's predicted force (``curves``), each run's own
    samples, so measured and predicted stand side by side.  Columns: file, protocol,
    source, event, time_s, force_N."""
    from .workloop import TIMING_COLUMNS, WorkLoopError, isometric_timing

    rows = []
    for j, r in enumerate(ds.runs):
        if r.protocol != "isometric":
            continue
        on = r.u() > 0.5
        for src, F in [("measured", r.F_N)] + [(s, c[0, j, :r.t_s.size])
                                               for s, c in curves.items()]:
            if not np.all(np.isfinite(F)):
                continue
            try:
                ev = isometric_timing(r.t_s, F, on, rising_pct, relaxing_pct)
            except WorkLoopError:
                continue  # a predicted force that never rises has no set points
            rows += [{"file": r.file, "protocol": r.protocol, "source": src, "event": e,
                      "time_s": t, "force_N": f} for e, _, t, f in ev]
    return pd.DataFrame(rows, columns=list(TIMING_COLUMNS))


def _shortening_speed(r):
    """The run's shortening velocity as workloopR's peak power takes it
    (``workloop.instantaneous_power_W``'s: the length smoothed over the whole run, about its
    median, so that the filter's start from rest sees no step of the whole MTC length)."""
    from .workloop import instantaneous_power_W

    return instantaneous_power_W(r.L_m - float(np.median(r.L_m)), np.ones(r.t_s.size),
                                 r.rate_Hz)


def _cycle_work(r, F, c, v):
    """Net work, net power, peak power (F v, ``v`` the run's ``_shortening_speed``) and the
    workloopR-style net power of one cycle's samples under force ``F`` (the same samples for
    every source, so measured and predicted compare cycle for cycle)."""
    from .workloop import net_power_workloopR_W, net_work_J

    i0, i1 = c["i_first"], c["i_last"]
    L, Fc = r.L_m[i0:i1 + 1], F[i0:i1 + 1]
    W = net_work_J(L, Fc)
    return {"net_work_J": W, "net_power_W": W * c["cycle_frequency_Hz"],
            "peak_power_W": float(np.max(Fc * v[i0:i1 + 1])),
            "net_power_workloopR_W": net_power_workloopR_W(L, Fc, r.rate_Hz)}


def _traditional(ds):
    """The traditional method's parameters (``traditional.traditional``), or None where the
    dataset has fewer than 3 fitted quick releases or step-ramps (the method's minimum)."""
    n = {p: sum(r.protocol == p for r in ds.fitted()) for p in ("quick_release", "step_ramp")}
    if min(n.values()) < 3:
        return None
    return traditional.traditional(ds)[0]


def prediction_summary(predictions, ds):
    """Mean and SD (population, as the peer's) of rmse_pct_Fmax per source, protocol and
    fitted/predicted; beside it the published value where dataset.yaml has one."""
    g = predictions.groupby(["source", "protocol", "fitted"], sort=True)["rmse_pct_Fmax"]
    out = g.agg(mean="mean", sd=lambda x: float(np.std(x, ddof=0)), n="count").reset_index()
    pub = {}
    for e in ds.reference:
        for prot, v in (e.get("rmse_pct_Fmax") or {}).items():
            pub[(e["source"], prot)] = float(v)
    out["published_mean"] = [pub.get((s, p), float("nan"))
                             for s, p in zip(out["source"], out["protocol"])]
    return out


def comparison_table(structure, cl, ds):
    """The headline quantities: structure estimate and interval, classic estimate, every
    reference's value and, where a reference is the truth, each estimate's error."""
    st = structure.set_index("parameter")
    c = cl.set_index("parameter")["estimate"]
    truth = next((e for e in ds.reference if e["source"] == "true parameters"), None)
    rows = []
    for q in HEADLINE:
        row = {"parameter": q, "structure": float(st.loc[q, "estimate"]),
               "ci_low": float(st.loc[q, "ci_low"]), "ci_high": float(st.loc[q, "ci_high"]),
               "structure_trusted": bool(st.loc[q, "trusted"]), "classic": float(c[q])}
        for e in ds.reference:
            row[e["source"]] = float(e[q]) if q in e else float("nan")
        if truth is not None and q in truth:
            tv = float(truth[q])
            row["structure_error_pct"] = 100.0 * (row["structure"] / tv - 1.0)
            row["classic_error_pct"] = 100.0 * (row["classic"] / tv - 1.0)
            row["truth_inside_ci"] = bool(row["ci_low"] <= tv <= row["ci_high"])
            for e in ds.reference:
                if e is not truth and q in e:
                    row[f"{e['source']} error_pct"] = 100.0 * (float(e[q]) / tv - 1.0)
        rows.append(row)
    return pd.DataFrame(rows)


def phase_errors(ds, curves, F_max):
    """Where a prediction fails: RMSE (% of its F_max) of the runs never fitted, per phase of
    their error windows: the lever lengthening or shortening (|dL/dt| above 1 % of its
    maximum, else holding), the stimulation on or off (relaxation)."""
    rows = []
    runs = [(j, r) for j, r in enumerate(ds.runs) if not r.fit]
    for src, F in curves.items():
        acc = {}
        for j, r in runs:
            a, b = r.window
            e = F[0, j, a:b] - r.F_N[a:b]
            v = np.gradient(r.L_m, r.t_s)[a:b]
            vmax = np.max(np.abs(v)) or 1.0
            move = np.where(v > 0.01 * vmax, "lengthening",
                            np.where(v < -0.01 * vmax, "shortening", "holding"))
            stim = np.where(r.u()[a:b] > 0.5, "stimulated", "relaxing")
            for m in ("lengthening", "shortening", "holding"):
                for st in ("stimulated", "relaxing"):
                    k = (move == m) & (stim == st)
                    if k.any():
                        s2, n = acc.get((m, st), (0.0, 0))
                        acc[(m, st)] = (s2 + float(np.sum(e[k] ** 2)), n + int(k.sum()))
        for (m, st), (s2, n) in sorted(acc.items()):
            rows.append({"source": src, "lever": m, "stimulation": st, "n_samples": n,
                         "rmse_pct_Fmax": 100.0 * math.sqrt(s2 / n) / F_max[src]})
    return pd.DataFrame(rows, columns=["source", "lever", "stimulation", "n_samples",
                                       "rmse_pct_Fmax"])


def _diff(base, v):
    d = [f"{k}: {getattr(v, k)}" for k in lm.CHOICES if getattr(v, k) != getattr(base, k)]
    return ", ".join(d) or "same as chosen"


def model_row(fit, label, preds, cv=None, chosen=False, cv_chosen=None):
    """One model candidate's or variant's goodness: the cross-validation criterion across the
    fitted trials (``lever_trials.cross_validate``: the mean held-out RMSE, its standard
    error, the folds and how many refits converged; beside ``cv_chosen``, the chosen model's,
    the paired difference over the same trials and its standard error), whether it could be
    chosen (``eligible``), chi^2 statistics, AIC (n ln(RSS/n) + 2k, the force residuals of
    the fitted windows; reported, not the criterion), in-sample and unseen errors (reported
    beside, never choosing)."""
    o = fit["options"]
    diff = se = np.nan
    if cv is not None and cv_chosen is not None:
        d = cv["heldout_rmse_pct"] - cv_chosen["heldout_rmse_pct"]
        diff, se = float(np.mean(d)), float(np.std(d, ddof=1) / math.sqrt(d.size))
    row = {"variant": label, "chosen": bool(chosen), **{k: getattr(o, k) for k in lm.CHOICES},
           "criterion": "cross-validation across trials: mean held-out RMSE, % of F_max",
           "cv_rmse_pct": cv["cv_rmse_pct"] if cv else np.nan,
           "cv_rmse_se_pct": cv["cv_rmse_se"] if cv else np.nan,
           "cv_folds": cv["n_folds"] if cv else 0,
           "cv_folds_converged": int(np.sum(cv["converged"])) if cv else 0,
           "cv_minus_chosen_pct": diff, "cv_minus_chosen_se_pct": se,
           "eligible": eligible(fit),
           "n_parameters": len(fit["names"]), "n_obs": fit["n_obs"], "redchi": fit["redchi"],
           "aic": fit["aic"], "converged": bool(fit["success"])}
    for prot, g in preds.groupby("protocol"):
        row[f"rmse_pct_{prot}"] = float(g["rmse_pct_Fmax"].mean())
    return row
