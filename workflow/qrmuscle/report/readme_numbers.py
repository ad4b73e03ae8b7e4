"""The numbers docs/beyond.md's results and docs/usage.md's "Your own data" quote, rendered
from the default run's artefacts (identifiability, manifold points, design sensitivity, the
shipped examples' structure tables) at their printed precision.
``tests/test_readme_numbers.py`` renders them from a fresh run and checks that those pages
say exactly these; ``python -m qrmuscle.report.readme_numbers results/rat_gastrocnemius``
prints them.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from ..io.artefacts import read_parquet


def _row(t, data, parameter):
    r = t[(t["data"] == data) & (t["parameter"] == parameter)]
    return r.iloc[0]


def beyond_numbers(muscle_dir) -> dict[str, str]:
    """{name: printed text} of every number docs/beyond.md's results section quotes."""
    d = Path(muscle_dir)
    idf = read_parquet(d / "identifiability.parquet")
    man = read_parquet(d / "manifold" / "points.parquet")
    des = read_parquet(d / "design" / "sensitivity.parquet")
    out = {}
    ok = man[man["converged"]]
    out["manifold_kappa"] = (f"{ok['kappa_at_vmax'].min():.1e} to "
                             f"{ok['kappa_at_vmax'].max():.3f}")
    out["manifold_residual"] = f"{np.max(np.abs(ok['hyperbola_residual'])):.1e}"
    D, R = _row(idf, "sim_qrf", "D_PDE_max_N_s_m"), _row(idf, "sim_qrf", "R_PDE")
    out["sim_qrf"] = (f"D_PDE,max {D['estimate']:.0f} ± {D['stderr']:.0f} N·s/m, "
                      f"R_PDE {R['estimate']:.3f} ± {R['stderr']:.3f}")
    out["sim_both"] = ", ".join(
        f"{lab} {100 * _row(idf, 'sim_both', p)['rel_error']:+.1f} %"
        for lab, p in (("D", "D_PDE_max_N_s_m"), ("R", "R_PDE"), ("k_SE", "k_SE_N_m")))
    hq = _row(idf, "hw_qrf", "D_PDE_max_N_s_m")
    out["hw_qrf"] = f"D {hq['estimate']:.0f} N·s/m ({100 * hq['rel_error']:+.0f} %)"
    per = idf.groupby("data", sort=True).first()
    out["untrusted"] = ", ".join(f"{s} ({r.trust_reason})" for s, r in per.iterrows()
                                 if not r.trusted)
    conv = per["converged"].astype(bool)
    out["fit_convergence"] = (f"{int(conv.sum())} of {len(per)} fits converged, in "
                              f"{int(per['evaluations'].min())}–{int(per['evaluations'].max())} "
                              "batched calls")
    qf = des[des["dataset"] == "hw_qrf"]

    def dfit(factor, value):
        return float(qf[(qf["factor"] == factor) & (qf["value"] == value)]["D_fit"].iloc[0])

    out["design_friction"] = " → ".join(
        f"{dfit('motor_coulomb_scale', v):.0f}" for v in (0.0, 1.0, 2.0))
    enc = [dfit("encoder_counts_per_rev", v) for v in (2000.0, 20000.0, 200000.0)]
    out["design_encoder"] = f"{min(enc):.0f}–{max(enc):.0f}"
    bad = des[~des["trusted"]]
    out["design_untrusted"] = "; ".join(
        f"{r.factor} {r.value:g} {r.dataset}: {r.trust_reason}" for r in bad.itertuples())
    return out


def structure_numbers(external_dir) -> dict[str, str]:
    """The structure-fit numbers of docs/usage.md: the known-answer example's summary sentence (its
    artefact's provenance ``summary``), the emulated rig example's verdict, and the
    known-answer row of docs/external_data.md's table (6 significant digits)."""
    from ..io.artefacts import read_provenance

    d = Path(external_dir)
    known = d / "example_model_qrm" / "structure.parquet"
    t = read_parquet(known).set_index("parameter")
    cells = [f"{t.loc[p, 'estimate']:.6g} [{t.loc[p, 'ci_low']:.6g}, {t.loc[p, 'ci_high']:.6g}]"
             for p in ("D_PDE_max_N_s_m", "R_PDE", "k_SE_N_m", "hill_A_N", "hill_B_m_s")]
    rig = read_parquet(d / "example_rig_qrm" / "structure.parquet")
    return {
        "known_summary": read_provenance(known)["summary"],
        "known_row": " | ".join(cells) + f" | {t['redchi'].iloc[0]:.2f} |",
        "rig_verdict": (f"not trusted, reduced χ² {rig['redchi'].iloc[0]:.1e}"
                        if not rig["trusted"].all() else "trusted"),
    }


def calibration_blocks(calibration_dir) -> dict[str, str]:
    """docs/calibration.md's second- and third-pass tables, rendered from the search logs it
    ships in docs/calibration/ (stage 3: all bounded values; stage 4: the values that move a
    target, with the standstill compensation; stages 5 and 6: the third pass's searches; the
    ablations of the final rig on the report seeds)."""
    import pandas as pd

    from ..rig.calibrate import TARGETS, rank
    from .report_format import ablation_markdown, sensitivity_markdown

    d = Path(calibration_dir)
    out = {}
    rows = []
    head = ("| stage | evaluations | start loss | best loss | bands met at the best | "
            "sensitivity evaluations |\n| --- | --- | --- | --- | --- | --- |\n")
    for stage in (3, 4, 5, 6):
        h = pd.read_csv(d / f"search_stage{stage}.csv")
        search = h[h["stage"] != "sensitivity"]
        best = min(search.to_dict("records"), key=rank)
        n_in = -rank(best)[0]
        start = search.iloc[0]
        rows.append(f"| {stage} | {len(search)} | {start['loss']:.2f} | {best['loss']:.2f} | "
                    f"{n_in} of {len(TARGETS)} | {len(h) - len(search)} |")
        out[f"sensitivity-stage{stage}"] = sensitivity_markdown(
            pd.read_csv(d / f"sensitivity_stage{stage}.csv"), TARGETS)
    out["search-second-pass"] = head + "\n".join(rows[:2]) + "\n"
    out["search-third-pass"] = head + "\n".join(rows[2:]) + "\n"
    out["ablation"] = ablation_markdown(pd.read_csv(d / "ablation.csv"), TARGETS)
    out["ablation-third-pass"] = ablation_markdown(
        pd.read_csv(d / "ablation_third_pass.csv"), TARGETS, left_out=True)
    return out


def rig_sizing_numbers(rig_config, R, D, k, min_mass_kg) -> dict[str, str]:
    """docs/muscle_zoo.md's numbers of the rig sized to the muscle, from the configured rig
    (``rig_values``: ``checks.resolve.rig_values`` of ``hw.rig``) and the muscle's resolved
    values (R_PDE, D_PDE,max, k_SE, its lightest QR_M mass; resolved by the caller:
    checks sits a floor above report): the wire/SE stiffness ratio the sizing keeps, the
    controller's discrete damping number D_PDE,max dt / (J / r^2), the fastest plant mode's
    omega h at the configured RK4 substeps, and the controller loop's spectral radius on the
    muscle's own SE and on a 1e6 N/m one (the emulator's stability test, tests/test_config.py).
    Arguments resolved from the config by the caller (checks sits a floor above):
    the rig's values (``rig_values(config["hw"]["rig"])``), the muscle's R_PDE and
    D_PDE,max (N s/m), k_SE (N/m) and its lightest QR_M mass (kg)."""
    from ..rig.parameters import Rig
    from ..rig.stability import controller_loop_radius, plant_fastest_rad_s

    rig = Rig.from_config(rig_config)
    dt = 1.0 / rig.control_rate_Hz
    w_h = plant_fastest_rad_s(rig, k, min_mass_kg) * dt / rig.substeps

    def radius(k_se):
        return max(controller_loop_radius(rig, k_se, d) for d in (R * D, D))

    from ..rig.parameters import PAPER_F_MAX_N, PAPER_K_SE_N_m, paper_D_PDE_max_N_s_m

    return {
        "reference": (f"s = F_max/{PAPER_F_MAX_N:g} N, σ = k_SE/{PAPER_K_SE_N_m:g} N/m, "
                      f"δ = D_PDE,max/{paper_D_PDE_max_N_s_m():.1f} N s/m"),
        "floor": f"controller's floor {rig.damping_floor_fraction:g} R D",
        "wire_ratio": f"the wire/SE stiffness ratio stays {rig.wire_stiffness_N_m / k:.3g}",
        "damping_number": f"stays the paper rig's {D * dt / rig.motor_mass_kg:.2f}",
        "substeps": f"the rat's {rig.substeps} give {w_h:.2f}",
        "radius_own": f"radius {radius(k):.3f}, no saturated sample",
        "radius_stiff": f"1e6 N/m SE has radius {radius(1e6):.3f}",
    }


def rig_saturation_numbers(muscle_dir) -> dict[str, str]:
    """docs/muscle_zoo.md's counts of the default run's rig: motor-saturated QR_M samples and
    points read with negative tension (QR_F, QR_M, kappa_v iso-points), over all report seeds."""
    import pyarrow.parquet as pq

    d = Path(muscle_dir) / "hw"
    sat = pq.read_table(d / "qrm_recordings.parquet", columns=["motor_saturated"]).column(0)
    qrf, qrm, kap = (read_parquet(d / f"{n}_points.parquet") for n in ("qrf", "qrm", "kappa"))
    neg_f = qrf[qrf["negative_tension"]]
    neg_m = qrm[qrm["negative_tension"]]
    light = sorted(qrm["mass_kg"].unique())[:neg_m["mass_kg"].nunique()]
    lightest = ("the lightest masses" if sorted(neg_m["mass_kg"].unique()) == light
                else "not only the lightest masses")
    forces = ", ".join(f"{f:g} N" for f in sorted(neg_f["F_ext_N"].unique()))
    return {
        "saturated": f"clips {int(np.sum(sat.to_numpy()))} of {len(sat)} QR_M samples",
        "qrf": f"{len(neg_f)} of {len(qrf)} QR_F points (at {forces})",
        "qrm": f"{len(neg_m)} of {len(qrm)} QR_M points ({lightest}, "
               f"{neg_m['mass_kg'].nunique()} of {qrm['mass_kg'].nunique()})",
        "kappa": f"{int(kap['negative_tension'].sum())} of {len(kap)} κ_v iso-points",
    }


def frictionless_rig_numbers(muscle_dir) -> str:
    """docs/calibration.md's sentence on the frictionless rig at 2 kHz, from the default run's
    design study (``design/sensitivity.parquet``, hw_qrf at frictionless_control_rate_Hz 2000)."""
    des = read_parquet(Path(muscle_dir) / "design" / "sensitivity.parquet")
    r = des[(des["factor"] == "frictionless_control_rate_Hz") & (des["value"] == 2000.0)
            & (des["dataset"] == "hw_qrf")].iloc[0]
    return (f"reads D {abs(100 * r['D_rel_error']):.0f} % "
            f"{'low' if r['D_rel_error'] < 0 else 'high'}"
            f" and R {abs(r['R_error']):.2f} {'high' if r['R_error'] > 0 else 'low'}")


def r_squared_axis_numbers(muscle_dir) -> str:
    """docs/calibration.md's line on the axis of R^2: the medians over the report seeds
    (``hw/seed_fits.parquet``, as the reproduction rows) of each hardware fit's R^2 along v
    (judged) and along F (``r_squared_force_axis``, reported), and QR_F's velocity RMSE."""
    f = read_parquet(Path(muscle_dir) / "hw" / "seed_fits.parquet")

    def med(ds, col):
        return float(np.median(f.loc[f["dataset"] == ds, col]))

    return (f"QR_F R² {med('hw_qrf', 'r_squared'):.4f} along v and "
            f"{med('hw_qrf', 'r_squared_force_axis'):.4f} along F; "
            f"QR_M R² {med('hw_qrm', 'r_squared'):.4f} along v and "
            f"{med('hw_qrm', 'r_squared_force_axis'):.4f} along F; "
            f"QR_F velocity RMSE {1e3 * med('hw_qrf', 'rmse_m_s'):.1f} mm/s")


def qrm_reading_counts(calibration_dir) -> str:
    """docs/calibration.md's line on what the QR_M reading does to the searches, from the
    search logs in docs/calibration/.  Of the third pass's evaluations (stages 5 and 6: force
    and velocity read at one instant) and of stage 4's (the velocity read through the causal
    recording chain, behind the force): how many met the three QR_M bands at once and how
    many all seven (``calibrate.TARGETS``); and how many of the third pass's met QR_M R.  A
    failed evaluation is not counted."""
    import pandas as pd

    from ..rig.calibrate import TARGETS, within

    qrm = [k for k in TARGETS if k.startswith("hw_qrm_")]

    def counts(stages):
        h = pd.concat([pd.read_csv(Path(calibration_dir) / f"search_stage{s}.csv")
                       for s in stages], ignore_index=True)
        bands = [within(row) for row in h[h["error"].isna()].to_dict("records")]
        return (len(bands), sum(all(b[k] for k in qrm) for b in bands),
                sum(all(b.values()) for b in bands), sum(b["hw_qrm_R_PDE"] for b in bands))

    (n3, q3, a3, r3), (n4, q4, a4, _) = counts((5, 6)), counts((4,))
    n3, n4 = (f"{n:,}".replace(",", " ") for n in (n3, n4))  # 1 200, as the page writes it
    return (f"{q3} of the {n3} evaluations of stages 5 and 6 met the three QR_M bands at once "
            f"and {a3} all seven ({r3} met QR_M R); of stage 4's {n4}, read with the velocity "
            f"late, {q4} met the three QR_M bands and {a4} all seven")


def workloop_tables(cycles, timing) -> str:
    """docs/external_data.md's tables of the shipped DMC example (example_dmc_workloops):
    its cycles.parquet (net work in mJ to 4 significant digits, powers in mW) and its
    isometric_timing.parquet (times in ms to 0.1, forces in mN to 0.1), as markdown."""
    lines = [("| file | cycle | t_start (ms) | t_end (ms) | net work (mJ) | net power (mW) | "
              "peak power (mW) | workloopR net power (mW) |"),
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for _, r in cycles.iterrows():
        lines.append(f"| {r['file']} | {int(r['cycle'])} | {1e3 * r['t_start_s']:.1f} | "
                     f"{1e3 * r['t_end_s']:.1f} | {1e3 * r['net_work_J']:.4g} | "
                     f"{1e3 * r['net_power_W']:.4g} | {1e3 * r['peak_power_W']:.4g} | "
                     f"{1e3 * r['net_power_workloopR_W']:.4g} |")
    lines += ["", "| file | event | time (ms) | force (mN) |", "| --- | --- | --- | --- |"]
    for _, r in timing.iterrows():
        lines.append(f"| {r['file']} | {r['event']} | {1e3 * r['time_s']:.1f} | "
                     f"{1e3 * r['force_N']:.1f} |")
    return "\n".join(lines)


if __name__ == "__main__":  # pragma: no cover - a helper for whoever updates the README
    for k, v in beyond_numbers(sys.argv[1] if len(sys.argv) > 1 else
                               "results/rat_gastrocnemius").items():
        print(f"{k}: {v}")
    for k, v in structure_numbers("results/external").items():
        print(f"{k}: {v}")
    for k, v in calibration_blocks("docs/calibration").items():
        print(f"<!-- {k} -->\n{v}")
    print(f"qrm_reading: {qrm_reading_counts('docs/calibration')}")
