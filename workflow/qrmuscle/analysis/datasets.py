"""The analysis of an external dataset (``data.external``): its runs through the same code as
the emulated hardware.

Recordings become the recording table of ``{muscle}/hw/qrm_recordings.parquet`` and go through
``extract_recordings.recordings_qrm_points`` / ``recordings_qrf_points`` /
``recordings_kappa_points``; force-velocity trajectories go through
``extract_trajectories.trajectory_vmax_point`` / ``trajectory_qrf_point``; the fits are
``fit.fit_table`` (Eq. 7, kappa_v = 0, F_AE,max fixed, and a second row with F_AE,max free, as
for the hardware).
"""

from __future__ import annotations

import json

import pandas as pd

from ..data.external import Dataset, ExternalDataError, run_table
from ..physics.theory import G_M_S2


def _as_external(ds, e):
    return ExternalDataError(str(e), ds.name)  # the message already names dataset and file


def analyse(ds: Dataset, extract_cfg, t_eval_s, kappa_targets, kappa_min_speed_m_s, fit_cfg):
    """points, fits, kappa_points and kappa_trajectories (kappa_v(t) after release; both None
    unless QR_M recordings with y1) and the curves to draw (filtered recordings or the
    trajectories), all shortening negative."""
    from . import extract_common, extract_recordings, extract_trajectories
    from .fit import fit_table, force_velocity, hyperbola_start

    table = run_table(ds)
    t_eval = ds.t_eval_s if ds.t_eval_s is not None else float(t_eval_s)
    where = f"dataset '{ds.name}', file"  # the recordings_* functions append run_id=<file>
    kappa = None
    try:
        if ds.kind == "recordings":
            for run_id, run in table.groupby("run_id", sort=True):  # name the file on failure
                try:
                    extract_recordings.run_signals(run, extract_cfg, where)
                except extract_common.ExtractionError as e:
                    raise extract_common.ExtractionError(f"{where} run_id={run_id}: {e}") from e
            if ds.protocol == "qrm":
                pts = extract_recordings.recordings_qrm_points(
                    table, extract_cfg, extract_cfg["convergence_window_s"], where=where)
                if ds.has_kappa:
                    kappa = extract_recordings.recordings_kappa_points(
                        table, extract_cfg, kappa_targets, kappa_min_speed_m_s, where=where)
            else:
                pts = extract_recordings.recordings_qrf_points(table, t_eval, extract_cfg,
                                                               where=where)
            curves = extract_recordings.recordings_signals(
                table, extract_cfg, where=where,
                kappa_min_speed_m_s=kappa_min_speed_m_s if ds.has_kappa else None)
        else:
            rows = []
            for run_id, g in table.groupby("run_id", sort=True):
                w = f"dataset '{ds.name}', file '{run_id}'"
                t = g["time_s"].to_numpy() if "time_s" in g else None
                v, F = g["velocity_m_s"].to_numpy(), g["force_N"].to_numpy()
                if ds.protocol == "qrm":
                    p = extract_trajectories.trajectory_vmax_point(v, F, t, where=w)
                    p.pop("i_vmax")
                else:
                    p = extract_trajectories.trajectory_qrf_point(t, v, F, t_eval, where=w)
                rows.append({"run_id": run_id, ds.load_name: float(g[ds.load_name].iloc[0]),
                             "repeat": int(g["repeat"].iloc[0]), **p})
            pts = pd.DataFrame(rows)
            curves = table.drop(columns=[c for c in ("y1_m", "y2_m") if c in table])
    except extract_common.ExtractionError as e:
        raise _as_external(ds, e) from e
    pts = pts.rename(columns={"run_id": "file"})
    if any(r.protocol_array for r in ds.runs):  # .ddf runs: their Protocol Array, as JSON
        arrays = {r.file: json.dumps([list(x) for x in r.protocol_array]) for r in ds.runs}
        pts["protocol_array"] = pts["file"].map(arrays)
    if ds.protocol == "qrm":
        pts["weight_N"] = pts["mass_kg"] * G_M_S2
        if ds.k_SE_N_m is not None:
            from ..physics.theory import spring_mass_vmax_m_s

            pts["v_spring_mass_m_s"] = spring_mass_vmax_m_s(  # Eq. A11, F_s0 = F_max_N
                ds.F_max_N, ds.k_SE_N_m, pts["mass_kg"].to_numpy())
    kappa_traj = None
    if kappa is not None:
        kappa = kappa.rename(columns={"run_id": "file"})
        cols = ["run_id", "mass_kg", "repeat", "time_s", "velocity_m_s", "y1_velocity_m_s",
                "force_N", "kappa_v"]
        kappa_traj = curves.loc[curves["time_s"] >= 0, cols].rename(columns={"run_id": "file"})
        kappa_traj = kappa_traj.reset_index(drop=True)
    F, v = force_velocity(pts)
    D0, R0 = hyperbola_start(F, v, ds.F_max_N, fit_cfg["D_bounds_N_s_m"], fit_cfg["R_bounds"])
    par = {"F_max_N": ds.F_max_N, "D_PDE_max_N_s_m": D0, "R_PDE": R0}
    fits = fit_table({ds.name: pts}, par, fit_cfg, free_F_max=(ds.name,))
    return {"points": pts, "fits": fits, "kappa_points": kappa,
            "kappa_trajectories": kappa_traj, "curves": curves}
