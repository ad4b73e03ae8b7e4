"""Figures of a lever dataset: data and model per protocol, classic beside structure
estimates, kappa_v of the steps, the force-velocity band (``lever_figure``); every predicted
run's measured and predicted force, the worst marked, and the per-trial errors beside the
peer's (``predictions_figure``)."""

from __future__ import annotations

import numpy as np

from ..protocols.lever import concentric_force_N


def _trial_panel(ax, run, F_model, title, colour="C3"):
    a, b = run.window
    pad = int(round(0.1 / run.dt_s))
    lo, hi = max(a - pad, 0), min(b + pad, run.t_s.size)
    t = run.t_s[lo:hi]
    ax.plot(t, run.F_N[lo:hi], color="0.2", lw=1.0, label="measured")
    ax.plot(t, F_model[lo:hi], color=colour, lw=1.0, ls="--", label="model")
    ax.axvspan(run.t_s[a], run.t_s[b - 1], color="0.92", zorder=0)
    ax.set_title(title, fontsize=8)
    ax.tick_params(labelsize=7)


def lever_figure(ds, out):
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(16, 8.5), layout="constrained")
    gs = fig.add_gridspec(3, 5)
    F_model = out["curves"]["structure"]
    pred = out["predictions"]
    ours = pred[pred["source"] == "structure"].reset_index(drop=True)
    index = {r.file: j for j, r in enumerate(ds.runs)}
    for col, prot in enumerate(("quick_release", "step_ramp", "isometric")):
        runs = [r for r in ds.runs if r.protocol == prot and r.fit]
        picks = [runs[0], runs[len(runs) // 2], runs[-1]] if len(runs) >= 3 else runs
        for row, r in enumerate(picks[:3]):
            ax = fig.add_subplot(gs[row, col])
            j = index[r.file]
            e = float(ours.loc[j, "rmse_pct_Fmax"])
            _trial_panel(ax, r, F_model[0, j], f"{r.file.split('.')[0]}: RMSE {e:.2g} % of "
                         f"F_max")
            if row == 2:
                ax.set_xlabel("time (s)", fontsize=8)
            if col == 0:
                ax.set_ylabel("force (N)", fontsize=8)
            if row == 0 and col == 0:
                ax.legend(fontsize=7, loc="lower center")
    # estimates: structure (with CI) and classic beside the references
    ax = fig.add_subplot(gs[0:2, 3])
    comp = out["comparison"]
    refs = [e["source"] for e in ds.reference]
    truth = "true parameters" if "true parameters" in refs else None
    base = comp[truth] if truth else comp["structure"]
    y = np.arange(len(comp))
    ax.axvline(0.0, color="0.6", lw=0.8)
    ax.errorbar(100 * (comp["structure"] / base - 1), y + 0.2,
                xerr=[100 * (comp["structure"] - comp["ci_low"]) / base,
                      100 * (comp["ci_high"] - comp["structure"]) / base],
                fmt="o", color="C3", ms=5, label="structure (95 % CI)")
    ax.plot(100 * (comp["classic"] / base - 1), y, "s", color="C0", ms=5,
            label="simple classic")
    marks = ["^", "v", "D"]
    for i, s in enumerate(r for r in refs if r != truth):
        ax.plot(100 * (comp[s] / base - 1), y - 0.2 - 0.1 * i, marks[i % 3], color=f"C{i + 4}",
                ms=5, label=s.replace("Reuvers & Kistemaker 2025, ", "peer, "))
    ax.set_yticks(y, [p.replace("_", " ") for p in comp["parameter"]], fontsize=8)
    ax.set_xlabel(f"% difference from {'the truth' if truth else 'the structure estimate'}",
                  fontsize=8)
    ax.legend(fontsize=7, loc="best")
    ax.set_title("estimates", fontsize=9)
    # kappa_v of the steps
    ax = fig.add_subplot(gs[2, 3])
    k = out["kappa_steps"]
    ks = out["kappa_summary"].iloc[0]
    ax.plot(k["F_pre_N"], k["kappa_v"], "o", color="C2", ms=4)
    ax.axhline(ks["classic_over_structure"], color="C0", ls=":",
               label=f"classic / structure stiffness {ks['classic_over_structure']:.3f}")
    ax.axhline(ks["kappa_v_weighted"], color="C2", ls="--",
               label=f"weighted kappa_v {ks['kappa_v_weighted']:.3f}")
    ax.set_xlabel("force before the step (N)", fontsize=8)
    ax.set_ylabel("kappa_v of the step (SE share)", fontsize=8)
    ax.legend(fontsize=6.5, loc="lower right")
    ax.tick_params(labelsize=7)
    _fv_panels(fig.add_subplot(gs[0:2, 4]), fig.add_subplot(gs[2, 4]), ds, out)
    fig.suptitle(f"{ds.name}: lever trials, measured and fitted (grey: error window)",
                 fontsize=10)
    return fig


def _fv_panels(ax, ax_w, ds, out):
    """The fitted force-velocity relation (full activation, optimum length) with its 95 %
    band over the speeds the step-ramps covered, their plateaus and the references' Hill
    hyperbolas; below, the band's half-widths in % of the fitted force."""
    band = out["fv_band"]
    ramps = out["ramps"]
    if band.empty:
        ax.set_axis_off()
        ax_w.set_axis_off()
        return
    v = band["v_short_m_s"].to_numpy()
    ax.fill_between(v, band["ci_low_N"], band["ci_high_N"], color="C3", alpha=0.2, lw=0,
                    label="95 % band (envelope)")
    ax.plot(v, band["F_N"], color="C3", lw=1.5, label="structure, q = 1, l_CE,opt")
    ax.plot(-ramps["velocity_m_s"], ramps["force_N"], "o", color="0.2", ms=4,
            label="step-ramp plateaus (v_MTC, F)")
    for i, e in enumerate(e for e in ds.reference
                          if {"F_max_N", "hill_A_N", "hill_B_m_s"} <= set(e)):
        F_ref = concentric_force_N(v, e["F_max_N"], e["hill_A_N"], e["hill_B_m_s"],
                                   hill_damper=True)  # the references' (the peer's) model
        ax.plot(v, F_ref, ls="--", lw=1.0, color=f"C{i + 4}",
                label=e["source"].replace("Reuvers & Kistemaker 2025, ", "peer, "))
    ax.set_ylim(bottom=0.0)
    ax.set_xlabel("CE shortening speed (m/s)", fontsize=8)
    ax.set_ylabel("force (N)", fontsize=8)
    ax.set_title("force-velocity over the speeds covered", fontsize=9)
    ax.legend(fontsize=6.5, loc="upper right")
    ax.tick_params(labelsize=7)
    F = band["F_N"].to_numpy()
    for col, ls, lab in (("ci", "-", "band"), ("wald", ":", "delta method"),
                         ("jackknife", "--", "jackknife")):
        ax_w.plot(v, 100 * (band[f"{col}_high_N"] - F) / F, color="C3", ls=ls, lw=1.0,
                  label=f"{lab}, upper")
        ax_w.plot(v, 100 * (F - band[f"{col}_low_N"]) / F, color="C0", ls=ls, lw=1.0,
                  label=f"{lab}, lower")
    ax_w.axhline(20.0, color="0.5", lw=0.8)
    ax_w.set_ylim(0.0, 100.0)  # wider is shown as off the scale
    ax_w.set_xlabel("CE shortening speed (m/s)", fontsize=8)
    ax_w.set_ylabel("half-width (% of F)", fontsize=8)
    ax_w.legend(fontsize=6, loc="upper left", ncol=2)
    ax_w.tick_params(labelsize=7)


def predictions_figure(ds, out, protocol="free", peer_source=None):
    """Every run of ``protocol`` (the unseen stretch-shortening cycles by default): measured
    (black) and modelled (red) force, the peer's (blue) where its parameters are given, the
    worst trial framed; and the per-trial errors, ours against the peer's.  The title says
    whether the runs were fitted (in-sample) or never fitted (predicted)."""
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    runs = [(j, r) for j, r in enumerate(ds.runs) if r.protocol == protocol]
    if not runs:
        return None
    pred = out["predictions"]
    ours = pred[pred["source"] == "structure"].reset_index(drop=True)
    peer = pred[pred["source"] == peer_source].reset_index(drop=True) if peer_source else None
    n = len(runs)
    ncol = 9
    nrow = int(np.ceil(n / ncol)) + 1
    # a fixed grid, not constrained layout: its solver measures every tick label of the ~60
    # axes on each pass, most of this figure's cost
    h = 2.0 * nrow + 1
    fig = plt.figure(figsize=(18, h))
    gs = fig.add_gridspec(nrow, ncol, left=0.03, right=0.995, bottom=0.9 / h,
                          top=1.0 - 0.8 / h, hspace=0.55, wspace=0.25)
    errs = np.array([ours.loc[j, "rmse_pct_Fmax"] for j, _ in runs])
    worst = int(np.argmax(errs))
    for i, (j, r) in enumerate(runs):
        ax = fig.add_subplot(gs[i // ncol, i % ncol])
        a, b = r.window
        t = r.t_s[a:b]
        ax.plot(t, r.F_N[a:b], color="0.2", lw=0.7)
        if peer is not None:
            ax.plot(t, out["curves"][peer_source][0, j, a:b], color="C0", lw=0.6)
        ax.plot(t, out["curves"]["structure"][0, j, a:b], color="C3", lw=0.7)
        ax.set_title(f"{r.file.split('_OR')[0].replace(ds.name.split('_')[-1] + '_', '')}: "
                     f"{errs[i]:.2g} %", fontsize=6.5)
        ax.tick_params(labelsize=5)
        # few tick labels a panel: legible at 5 pt, and text is most of the figure's drawing
        ax.xaxis.set_major_locator(MaxNLocator(4))
        ax.yaxis.set_major_locator(MaxNLocator(3))
        if i == worst:
            for s in ax.spines.values():
                s.set_color("C3")
                s.set_linewidth(2)
    ax = fig.add_subplot(gs[nrow - 1, :])
    x = np.arange(n)
    ax.bar(x - 0.2, errs, 0.4, color="C3", label=f"this model: mean {errs.mean():.2g} %")
    if peer is not None:
        pe = np.array([peer.loc[j, "rmse_pct_Fmax"] for j, _ in runs])
        ax.bar(x + 0.2, pe, 0.4, color="C0",
               label=f"{peer_source} (its parameters, same windows): mean {pe.mean():.2f} %")
    ax.set_xticks(x, [r.file.split("_OR")[0][-6:] for _, r in runs], rotation=90, fontsize=5)
    ax.set_ylabel("RMSE (% of F_max)", fontsize=8)
    ax.legend(fontsize=7)
    fitted = [r.fit for _, r in runs]
    what = ("never fitted, predicted from the structure fitted on the others" if not any(fitted)
            else "fitted (in-sample: the structure fitted on them and the dataset's other runs)"
            if all(fitted) else "fitted and unseen")
    fig.suptitle(f"{ds.name}: {n} {protocol} runs {what} (black measured, red model, blue "
                 f"peer; worst framed red; force in N against time in s)", fontsize=9)
    return fig


def cycles_figure(ds, out, peer_source=None, n_loops=3):
    """Work loops of the unseen runs: force against MTC length for ``n_loops`` stimulated
    cycles (the first, median and last by measured net work), measured, predicted by the
    fitted structure and by the peer's parameters; and every stimulated cycle's net-work
    error (predicted - measured, % of |measured|) for each source."""
    import matplotlib.pyplot as plt

    cy = out["cycles"]
    fig, axes = plt.subplots(1, n_loops + 1, figsize=(4.0 * (n_loops + 1), 3.8),
                             layout="constrained")
    meas = cy[(cy["source"] == "measured") & cy["stimulated"]]
    if meas.empty:
        for ax in axes:
            ax.set_axis_off()
        axes[0].text(0.5, 0.5, f"{ds.name}: no stimulated cycle in an unseen run",
                     ha="center", va="center", transform=axes[0].transAxes)
        return fig
    order = meas.sort_values("net_work_J").reset_index(drop=True)
    picks = [order.iloc[int(round(q * (len(order) - 1)))] for q in np.linspace(0, 1, n_loops)]
    files = [r.file for r in ds.runs]
    sources = [("structure", "C3", "fitted structure")]
    if peer_source is not None and peer_source in out["curves"]:
        sources.append((peer_source, "C0", "peer's parameters"))
    for ax, row in zip(axes, picks):
        j = files.index(row["file"])
        r = ds.runs[j]
        i0 = int(np.searchsorted(r.t_s, row["t_start_s"]))
        i1 = int(np.searchsorted(r.t_s, row["t_end_s"])) + 1
        L = 1e3 * r.L_m[i0:i1]
        ax.plot(L, r.F_N[i0:i1], color="0.2", lw=1.2, label="measured")
        for src, colour, label in sources:
            ax.plot(L, out["curves"][src][0, j, i0:i1], color=colour, lw=1.0, ls="--",
                    label=label)
        on = r.u()[i0:i1] > 0.5
        ax.plot(L[on], r.F_N[i0:i1][on], ".", color="C1", ms=1.5, label="stimulation on")
        ax.set_title(f"{row['file']}, cycle {int(row['cycle'])}\nnet work "
                     f"{1e3 * row['net_work_J']:.3g} mJ", fontsize=8)
        ax.set_xlabel("MTC length (mm)")
        ax.set_ylabel("force (N)")
    axes[0].legend(fontsize=7)
    ax = axes[-1]
    for k, (src, colour, label) in enumerate(sources):
        e = cy[(cy["source"] == src) & cy["stimulated"]]["work_error_pct"].to_numpy()
        x = k + 0.08 * np.random.default_rng(0).standard_normal(e.size)
        ax.plot(x, e, "o", ms=3, color=colour, alpha=0.6)
        ax.plot([k - 0.3, k + 0.3], [np.mean(np.abs(e))] * 2, color=colour, lw=2,
                label=f"{label}: mean |error| {np.mean(np.abs(e)):.1f} %")
    ax.axhline(0.0, color="0.5", lw=0.8)
    ax.set_xticks(range(len(sources)), [s[2] for s in sources], fontsize=8)
    ax.set_ylabel("net work error per cycle (% of measured)")
    ax.set_title(f"{len(meas)} stimulated cycles of the unseen runs", fontsize=8)
    ax.legend(fontsize=7)
    fig.suptitle(f"{ds.name}: work loops, measured and predicted", fontsize=10)
    return fig
