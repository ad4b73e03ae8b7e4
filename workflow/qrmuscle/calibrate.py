"""Calibration of the emulated rig's unknown values to the paper's hardware results.

The unknowns (friction, compliances, sensor and wheel masses, noise, release jitter) get
bounds from physics, never from the targets (``BOUNDS``, each with its reason).  The search
minimises the distance of the emulated rig's fits to the paper's numbers, measured in units of
the acceptance bands (``TARGETS``), over a Latin-hypercube sample followed by Nelder-Mead inside
the bounds.  It uses exactly the pipeline's emulator, extraction and fits.
"""

from __future__ import annotations

import numpy as np

from . import extract_recordings, fit, rig as rigmod

# paper value, acceptance band (issue 3, from the paper's Sect. 3.1-3.2)
TARGETS = {
    "hw_qrf_D_PDE_max_N_s_m": (474.0, 474.0 * 0.9, 474.0 * 1.1),
    "hw_qrf_R_PDE": (0.15, 0.12, 0.18),
    "hw_qrf_r_squared": (0.96, 0.90, 0.99),
    "hw_qrm_D_PDE_max_N_s_m": (162.0, 162.0 * 0.75, 162.0 * 1.25),
    "hw_qrm_R_PDE": (0.14, 0.09, 0.19),
    "hw_qrm_r_squared": (0.80, 0.60, 0.95),
}

# name: (lower, upper, log-scale, physical reason for the bounds)
BOUNDS = {
    "motor_inertia_kg_m2": (1.0e-5, 4.0e-5, True,
                            "EC-max 40 rotor ~1e-5 kg m^2 plus disc, coupling, encoder disc"),
    "motor_coulomb_N": (0.0, 3.0, False,
                        "motor no-load friction torque (few mN m) and bearings, over r = 6 mm"),
    "carriage_mass_kg": (0.03, 0.3, True,
                         "load cell MLP-25 (~50 g), linear-encoder read head, clamps"),
    "carriage_coulomb_N": (0.0, 0.5, False, "linear guide of the carriage"),
    "wire_stiffness_N_m": (2.0e3, 5.0e4, True,
                           "0.5-1 mm steel rope, ~0.5-1.5 m, crimps and loops (EA/L)"),
    "wire_damping_N_s_m": (0.0, 10.0, False, "internal friction of a stranded rope, clamps"),
    "se_damping_N_s_m": (0.0, 10.0, False,
                         "serial damping of the metal spring and its attachments (Sect. 4.2)"),
    "wheel_mass_kg": (0.0, 0.1, False, "pulley inertia J/r^2 of a small aluminium wheel"),
    "wheel_friction_coefficient": (0.0, 0.1, False,
                                   "bearing friction and rope bending at the wheel, per load"),
    "motor2_viscous_N_s_m": (0.0, 10.0, False, "second motor: back-EMF, viscous loss (QR_F)"),
    "loadcell_noise_N": (0.005, 0.1, True, "MLP-25 with TMO-1 amplifier, 16-bit ADC"),
    "magnet_jitter_s": (0.0, 0.005, False, "electromagnet release: flux decay, remanence"),
    "friction_variation": (0.0, 0.2, False, "run-to-run scatter of friction (temperature)"),
}


def evaluate(muscle, geometry, rig, forces_N, masses_kg, qrf_repeats, qrm_repeats,
             t_release_s, t_eval_s, qrf_after_s, qrm_after_s, filt, conv_window_s, fit_cfg,
             seed):
    """Emulate both sweeps, extract as the pipeline does, fit Eq. 7; return metrics."""
    rec_f, _ = rigmod.qrf_sweep(muscle, geometry, rig, forces_N, qrf_repeats, t_release_s,
                                qrf_after_s, seed)
    rec_m, _ = rigmod.qrm_sweep(muscle, geometry, rig, masses_kg, qrm_repeats, t_release_s,
                                qrm_after_s, seed)
    import pandas as pd

    pf = extract_recordings.recordings_qrf_points(pd.DataFrame(rec_f), t_eval_s, filt)
    pm = extract_recordings.recordings_qrm_points(pd.DataFrame(rec_m), filt, conv_window_s)
    par = {"F_max_N": muscle.F_max_N, "D_PDE_max_N_s_m": muscle.D_PDE_max_N_s_m,
           "R_PDE": muscle.R_PDE}
    fits = fit.fit_table({"hw_qrf": pf, "hw_qrm": pm}, par, fit_cfg).set_index("dataset")
    out = {}
    for ds in ("hw_qrf", "hw_qrm"):
        for col in ("D_PDE_max_N_s_m", "R_PDE", "r_squared"):
            out[f"{ds}_{col}"] = float(fits.loc[ds, col])
    out.update(oscillation_metrics(pm))
    return out, pf, pm


def oscillation_metrics(qrm_points):
    """Paper Fig. 5: two velocity maxima for some masses, and the step in F(v_max) where the
    second maximum becomes the absolute one (as the mass grows)."""
    g = qrm_points.groupby("mass_kg").agg(n=("n_maxima", "median"), rank=("vmax_rank", "median"))
    two = float(np.mean(g["n"] >= 2))
    ranks = g["rank"].to_numpy()
    switch = bool(np.any((ranks[:-1] <= 1) & (ranks[1:] >= 2)))
    return {"fraction_two_maxima": two, "second_maximum_takes_over": switch}


def loss(metrics):
    """Squared distance to the paper's values in units of the band half-widths, plus a
    penalty when the oscillation signatures of Fig. 5 are missing."""
    total = 0.0
    for name, (target, lo, hi) in TARGETS.items():
        x = metrics[name]
        half = (hi - lo) / 2.0
        total += ((x - target) / half) ** 2 if np.isfinite(x) else 100.0
    if metrics["fraction_two_maxima"] <= 0:
        total += 4.0
    if not metrics["second_maximum_takes_over"]:
        total += 1.0
    return total


def within(metrics):
    return {n: bool(lo <= metrics[n] <= hi) for n, (_, lo, hi) in TARGETS.items()}


def to_unit(values, names):
    u = []
    for n in names:
        lo, hi, log, _ = BOUNDS[n]
        x = values[n]
        u.append((np.log(x) - np.log(lo)) / (np.log(hi) - np.log(lo)) if log
                 else (x - lo) / (hi - lo))
    return np.clip(np.array(u), 0.0, 1.0)


def from_unit(u, names):
    out = {}
    for n, x in zip(names, np.clip(u, 0.0, 1.0)):
        lo, hi, log, _ = BOUNDS[n]
        out[n] = float(np.exp(np.log(lo) + x * (np.log(hi) - np.log(lo)))) if log \
            else float(lo + x * (hi - lo))
    return out


def latin_hypercube(n, d, rng):
    """n points in [0, 1]^d, one per stratum in each dimension."""
    u = (rng.permuted(np.tile(np.arange(n), (d, 1)), axis=1).T + rng.random((n, d))) / n
    return u


def _evaluate_point(args):
    base, values, ctx = args
    rig = rigmod.Rig.from_config({**base, **values})
    try:
        m, _, _ = evaluate(rig=rig, **ctx)
    except Exception as e:  # a point where the extraction fails is a bad point, not a crash
        return values, None, f"{type(e).__name__}: {e}"
    return values, m, ""


def search(base, ctx, names, n_lhs=24, n_nelder_mead=60, seed=0, workers=2, log=print):
    """Latin hypercube over the bounds, then Nelder-Mead from the best point.

    base: fixed rig parameters; ctx: keyword arguments of ``evaluate`` except ``rig``;
    names: the parameters searched.  Returns (history rows, best values, best metrics).
    """
    from concurrent.futures import ProcessPoolExecutor

    from scipy.optimize import minimize

    rng = np.random.default_rng(seed)
    history = []

    def record(stage, values, metrics, err):
        row = {"stage": stage, "evaluation": len(history), **values}
        if metrics is None:
            row.update({"loss": np.inf, "error": err})
        else:
            row.update({**metrics, "loss": loss(metrics), "error": ""})
        history.append(row)
        log(f"{stage} #{row['evaluation']}: loss {row['loss']:.3f} {err}")
        return row["loss"]

    start = [from_unit(to_unit({n: base[n] for n in names}, names), names)]
    points = start + [from_unit(u, names) for u in latin_hypercube(n_lhs, len(names), rng)]
    with ProcessPoolExecutor(max_workers=workers) as ex:
        for values, m, err in ex.map(_evaluate_point, [(base, v, ctx) for v in points]):
            record("lhs", values, m, err)
    best = min(history, key=lambda r: r["loss"])
    x0 = to_unit({n: best[n] for n in names}, names)

    def f(u):
        values = from_unit(u, names)
        _, m, err = _evaluate_point((base, values, ctx))
        return record("nelder_mead", values, m, err)

    if n_nelder_mead > 0:
        minimize(f, x0, method="Nelder-Mead", bounds=[(0.0, 1.0)] * len(names),
                 options={"maxfev": n_nelder_mead, "xatol": 1e-3, "fatol": 1e-3,
                          "initial_simplex": _simplex(x0, 0.15)})
    best = min(history, key=rank)
    return history, {n: best[n] for n in names}, best


def rank(row):
    """Order of preference among evaluated points: most acceptance bands met, then lowest
    loss.  (The loss alone can trade a band for a smaller miss elsewhere: in stage 2 of the
    shipped calibration its minimum met 3 bands where a point of 4 bands existed.)"""
    if not np.isfinite(row["loss"]):
        return (1, np.inf)
    return (-sum(within(row).values()), row["loss"])


def _simplex(x0, step):
    d = len(x0)
    s = np.tile(x0, (d + 1, 1))
    for i in range(d):
        s[i + 1, i] = x0[i] + step if x0[i] + step <= 1 else x0[i] - step
    return s
