"""Figure of an external dataset's structure fit (results/external/<dataset>/structure.png)."""

from __future__ import annotations

import numpy as np

from ..physics import theory
from .figures import GREEN, GREY, MASS_CMAP, RED, XLABEL, YLABEL, mass_colours, plt


def _data_velocity(run):
    """Display only: the data's velocity (recordings: Savitzky-Golay derivative of y2)."""
    from ..analysis.structure import savgol_weights

    if "velocity_m_s" in run.channels:
        return run.channels["velocity_m_s"][0]
    dt = float(np.median(np.diff(run.t)))
    x = run.channels["dy2_m"][0]
    w = min(11, x.size - (1 - x.size % 2))
    h = w // 2
    v = np.empty_like(x)  # cubic least squares over w samples; the edges from the end windows
    v[h:x.size - h] = np.convolve(x, savgol_weights(w, 3, 1)[::-1], mode="valid") / dt
    tt = (np.arange(w) - h) * dt
    for sl, at in ((slice(0, w), slice(0, h)), (slice(x.size - w, x.size), slice(-h, None))):
        c = np.polynomial.polynomial.polyfit(tt, x[sl], 3)
        v[at] = np.polynomial.polynomial.polyval(tt[at], np.polynomial.polynomial.polyder(c))
    return v


def _fmt(x, unit=""):
    return "n.d." if not np.isfinite(x) else f"{x:.4g}{unit}"


def _digits(lo, hi, est):
    w = max(abs(hi - lo) / abs(est), 1e-12)
    return int(min(10, max(3, np.ceil(-np.log10(w)) + 2)))


def _ci(lo, hi, est, sep="-"):
    """An interval with enough digits to show its width."""
    if not (np.isfinite(lo) and np.isfinite(hi) and np.isfinite(est)) or est == 0:
        return "n.d."
    d = _digits(lo, hi, est)
    return f"{lo:.{d}g}{sep}{hi:.{d}g}"


def _est_ci(r):
    """'estimate [low, high]' of a structure row with enough digits to show the width."""
    est, lo, hi = r["estimate"], r["ci_low"], r["ci_high"]
    if not (np.isfinite(lo) and np.isfinite(hi) and np.isfinite(est)) or est == 0:
        return "n.d."
    return f"{est:.{_digits(lo, hi, est)}g} [{_ci(lo, hi, est, ', ')}]"


def summary_sentence(name, table, fits, protocol):
    """One sentence: what the data imply for the isotonic Hill curve, against the naive
    hyperbola through the extracted points."""
    t = table.set_index("parameter")
    B, A = t.loc["hill_B_m_s"], t.loc["hill_A_N"]
    naive = fits.set_index("dataset").loc[name] if name in set(fits["dataset"]) else None
    s = (f"these {'QR_M' if protocol == 'qrm' else 'QR_F'} data imply an isotonic "
         f"B of {_est_ci(B)} m/s (95 % CI) and A of {_est_ci(A)} N")
    if naive is not None and protocol == "qrm":
        nb = theory.hill_B_m_s(naive["F_max_N"], naive["D_PDE_max_N_s_m"], naive["R_PDE"])
        s += f"; a hyperbola through their peaks would say B = {nb:.3g} m/s"
    if not bool(t["trusted"].iloc[0]):
        s += " -- NOT TRUSTED: " + str(t["trust_reason"].iloc[0])
    return s[0].upper() + s[1:] + "."


def _panel_trajectories(ax, out, curves, points, theta, F_max_N, norm, qrm):
    """(a) the data's trajectories and the fitted model's in the F-v plane."""
    vmax = 0.0
    if qrm:
        for r in out["runs"]:
            c = MASS_CMAP(norm(r.load))
            v = _data_velocity(r)
            vmax = max(vmax, float(np.max(-v)))
            ax.plot(-v, r.channels["force_N"][0], ".", ms=2, color=c, alpha=0.7, zorder=3)
        for f, g in curves.groupby("file", sort=True):  # beneath the data, which it would hide
            ax.plot(-g["velocity_m_s"], g["force_N"], "--", color="k", lw=0.6, alpha=0.6)
        ax.plot([], [], ".", color=GREY, label="data")
        ax.plot([], [], "--", color="k", label="fitted AE-PDE-SE model")
    else:
        v = points["velocity_m_s"].to_numpy()
        vmax = float(np.max(-v))
        ax.plot(-v, points["force_N"], "o", mfc="none", color="k", label="QR$_F$ points")
        F = np.linspace(0, F_max_N, 100)
        vm = theory.hyperbola_velocity_m_s(F, theta[3], theta[0], theta[1])
        ax.plot(-vm, F, "-", color=GREEN, label="fitted model (Eq. 7)")
    ax.set_xlim(0, 1.15 * vmax)
    ax.set_ylim(0, 1.15 * max(F_max_N, theta[3]))
    ax.set_xlabel(XLABEL)
    ax.set_ylabel(YLABEL)
    ax.set_title("(a) trajectories: data and fitted model")
    ax.legend(fontsize=8, loc="upper right")


def _panel_force_or_residuals(ax, out, curves, points, norm):
    """(b) force over time (time-less data: the model's weighted v(F) residuals)."""
    problem = out["problem"]
    if problem.mode == "time":
        for r in out["runs"]:
            ax.plot(r.t, r.channels["force_N"][0], ".", ms=1.5, color=MASS_CMAP(norm(r.load)),
                    alpha=0.5)
        for f, g in curves.groupby("file", sort=True):
            ax.plot(g["time_s"], g["force_N"], "--", color="k", lw=0.8)
        ax.set_xlabel("time after release (s)")
        ax.set_ylabel(YLABEL)
        ax.set_title("(b) force over time")
    else:  # the fit's own weighted residuals at the estimate (no new integration)
        r = out["result"]["r"]
        Fx = (np.concatenate([r_.channels["force_N"][0][b] for r_, b in
                              zip(problem.runs, problem.branch)])
              if problem.mode == "plane" else points["force_N"].to_numpy())
        ax.plot(Fx, -r if problem.mode == "qrf" else r, ".", ms=2, color="k")
        ax.axhline(0, color=GREY, lw=0.8)
        ax.set_xlabel(YLABEL)
        ax.set_ylabel("signed distance to the model's F-v curve / noise" if problem.mode ==
                      "plane" else "weighted residual (data - model) / sigma")
        ax.set_title("(b) residuals: distance to the model's F-v trajectory"
                     if problem.mode == "plane" else "(b) residuals")


def _panel_hill(ax, name, t, theta, points, fits, F_max_N, qrm):
    """(c) extracted points, the naive hyperbola through them, the fitted model's isotonic
    curve and the kappa_v = 1 spring-mass line of the fitted k_SE (Eq. A11)."""
    if qrm:
        vp, Fp = -points["v_max_m_s"].to_numpy(), points["force_at_vmax_N"].to_numpy()
        ax.plot(vp, Fp, "x", color="k", ms=7, label=r"data: $v_\mathrm{max}$, $F$ there")
    else:
        vp, Fp = -points["velocity_m_s"].to_numpy(), points["force_N"].to_numpy()
        ax.plot(vp, Fp, "o", mfc="none", color="k", label="QR$_F$ points")
    F = np.linspace(0.0, F_max_N, 200)
    fx = fits.set_index("dataset")
    if name in fx.index:
        f = fx.loc[name]
        vn = theory.hyperbola_velocity_m_s(F, f["F_max_N"], f["D_PDE_max_N_s_m"], f["R_PDE"])
        nb = theory.hill_B_m_s(f["F_max_N"], f["D_PDE_max_N_s_m"], f["R_PDE"])
        na = theory.hill_A_N(f["F_max_N"], f["R_PDE"])
        ax.plot(-vn, F, "-", color=RED, lw=1.5,
                label=f"naive hyperbola through the points (A={na:.3g} N, B={nb:.3g} m/s)")
    Fi = np.linspace(0.0, theta[3], 200)
    vi = theory.hyperbola_velocity_m_s(Fi, theta[3], theta[0], theta[1], 0.0)
    A, B = t.loc["hill_A_N"], t.loc["hill_B_m_s"]
    ax.plot(-vi, Fi, "-", color=GREEN, lw=2.2,
            label=(r"model-implied isotonic ($\kappa_v = 0$) curve" + "\n"
                   f"A = {_est_ci(A)} N,\nB = {_est_ci(B)} m/s"))
    if qrm and t.loc["k_SE_N_m", "determined"]:
        v1, F1 = theory.spring_mass_line(theta[3], theta[2])
        keep = -v1 <= 1.2 * max(vp.max(), 1e-9)
        ax.plot(-v1[keep], F1[keep], color=GREY, lw=2,
                label=r"$\kappa_v = 1$ spring-mass line (Eq. A11, fitted $k_\mathrm{SE}$)")
    ax.set_xlim(0, 1.3 * max(float(vp.max()), 1e-9))
    ax.set_ylim(0, 1.15 * max(F_max_N, theta[3]))
    ax.set_xlabel(XLABEL)
    ax.set_ylabel(YLABEL)
    ax.set_title("(c) what the data say about the Hill curve")
    ax.legend(fontsize=7, loc="upper right")


def _parameter_box(ax, out, t):
    """The fitted parameters with their CIs (or why not determined) and reduced chi^2."""
    rc = out["redchi"]
    lines = []
    for n in ("D_PDE_max_N_s_m", "R_PDE", "k_SE_N_m", "F_max_N"):
        if str(t.loc[n, "undetermined_reason"]).startswith("not fitted"):
            lines.append(f"{n}: {_fmt(t.loc[n, 'fit_value'])} (fixed, dataset.yaml)")
        elif not t.loc[n, "determined"]:
            lines.append(f"{n}: not determined ({t.loc[n, 'undetermined_reason']})")
        else:
            lines.append(f"{n}: {_est_ci(t.loc[n])}")
    lines.append(f"reduced chi^2 = {_fmt(rc)} (trusted if <= 2)")
    ax.text(0.97, 0.45, "\n".join(lines), transform=ax.transAxes, ha="right", va="top",
            fontsize=7, family="monospace",
            bbox={"fc": "white", "alpha": 0.8, "ec": GREY if out["trusted"] else RED})


def structure_figure(name, out, curves, points, fits, F_max_N, load_name):
    """(a) the data's trajectories and the fitted model's in the F-v plane; (b) force over
    time (time-less data: the model's v(F) residual); (c) extracted points, the naive
    kappa_v = 0 hyperbola through them, the fitted model's isotonic (kappa_v = 0) curve and
    the kappa_v = 1 spring-mass line of the fitted k_SE (Eq. A11)."""
    table = out["table"]
    t = table.set_index("parameter")
    theta = out["theta"]
    qrm = load_name == "mass_kg"
    fig, axes = plt.subplots(1, 3, figsize=(15, 5.0), layout="constrained")
    norm = mass_colours(np.array([r.load for r in out["runs"]]))
    _panel_trajectories(axes[0], out, curves, points, theta, F_max_N, norm, qrm)
    _panel_force_or_residuals(axes[1], out, curves, points, norm)
    _panel_hill(axes[2], name, t, theta, points, fits, F_max_N, qrm)
    _parameter_box(axes[2], out, t)
    head = summary_sentence(name, table, fits, "qrm" if qrm else "qrf")
    import textwrap

    fig.suptitle(f"Structure of {name}: " + "\n".join(textwrap.wrap(head, 150)),
                 fontsize=9, color="k" if out["trusted"] else RED)  # constrained: no gap
    return fig


def not_fitted_figure(name, reason):
    """structure.png of a dataset the structure fit could not use: the reason, in red, in
    place of the fit (issue 22); its points and fits are in fv.png."""
    import textwrap

    fig, ax = plt.subplots(figsize=(8.0, 3.0), layout="constrained")
    ax.set_axis_off()
    ax.text(0.5, 0.62, f"{name}: structure fit NOT DONE", ha="center", va="center",
            fontsize=13, color=RED, weight="bold", transform=ax.transAxes)
    ax.text(0.5, 0.32, "\n".join(textwrap.wrap(reason, 90)), ha="center", va="center",
            fontsize=9, transform=ax.transAxes)
    ax.text(0.5, 0.06, "the extracted points and hyperbola fits: fv.png, points.parquet, "
            "fits.parquet", ha="center", va="center", fontsize=8, color=GREY,
            transform=ax.transAxes)
    return fig
