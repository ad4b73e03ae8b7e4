"""Simulation results as tables in the recording schema (time from release, y1, y2, F),
with the exact extra columns a simulation can give (true velocities, kappa_v)."""

from __future__ import annotations

import numpy as np

from ..physics import model
from ..protocols.quick_release import EVENT_CONVERGED, EVENT_KAPPA0, EVENT_SE_SWITCH, EVENT_VMAX


def _derived(states, p_one):
    """CE coordinates, SE force (Eq. 16), dy1/dt (Eq. 13) and kappa_v (Eq. 3) of states."""
    y1, y2 = model.lengths_m(states, p_one["k_SE_N_m"], p_one["l_SE0_m"])
    F = model.se_force_exact_N(states)
    v1 = model.y1_rate_m_s(F, p_one)
    return y1, y2, F, v1


def qrf_trajectory_table(res, p_full):
    """Long table of QR_F samples: F_ext_N, time_s, y1_m, y2_m, velocity_m_s, force_N."""
    n, k, _ = res.samples_y.shape
    valid = np.isfinite(res.samples_y[..., 0])
    lane = np.repeat(np.arange(n), k).reshape(n, k)[valid]
    st = res.samples_y[valid]
    y1, y2 = model.lengths_m(st, p_full["k_SE_N_m"][lane], p_full["l_SE0_m"][lane])
    return {
        "F_ext_N": res.F_ext_N[lane],
        "time_s": np.broadcast_to(res.samples_t, (n, k))[valid],
        "y1_m": y1,
        "y2_m": y2,
        "velocity_m_s": res.samples_v[valid],
        "force_N": res.samples_F[valid],
    }


def qrm_trajectory_table(res):
    """Long table of QR_M samples per mass, ending with the exact convergence point.

    Columns: mass_kg, time_s, y1_m, y2_m, velocity_m_s, y1_velocity_m_s, force_N, kappa_v.
    Before release the CE is held (velocity 0, kappa_v undefined: NaN).
    """
    n, k, _ = res.samples_y.shape
    cols = {c: [] for c in ("mass_kg", "time_s", "y1_m", "y2_m", "velocity_m_s",
                            "y1_velocity_m_s", "force_N", "kappa_v")}
    for i in range(n):
        ok = np.isfinite(res.samples_y[i, :, 0])
        st = np.concatenate([res.samples_y[i, ok], res.state_end[i : i + 1]])
        t = np.concatenate([res.samples_t[ok], res.t_end_s[i : i + 1]])
        if t[-1] == t[-2]:  # the stop fell on a grid point
            st, t = st[:-1], t[:-1]
        p_one = {key: v[i] for key, v in res.params.items()}
        y1, y2, F, v1 = _derived(st, p_one)
        v2 = np.where(t < 0, 0.0, st[:, 2])
        cols["mass_kg"].append(np.full(t.size, res.mass_kg[i]))
        cols["time_s"].append(t)
        cols["y1_m"].append(y1)
        cols["y2_m"].append(y2)
        cols["velocity_m_s"].append(v2)
        cols["y1_velocity_m_s"].append(v1)
        cols["force_N"].append(F)
        cols["kappa_v"].append(np.where(t <= 0, np.nan, model.kappa_v(v1, v2)))
    return {c: np.concatenate(v) for c, v in cols.items()}


def qrm_event_table(res, kappa_targets):
    """Every located event: vmax (velocity minimum), kappa crossings, SE switches, stop."""
    names = {EVENT_SE_SWITCH: "se_switch", EVENT_VMAX: "vmax", EVENT_CONVERGED: "converged"}
    kappa_targets = np.asarray(kappa_targets, dtype=float)
    lanes, kinds = res.event_mass_index, res.event_kind
    p = {key: v[lanes] for key, v in res.params.items()}
    y1, y2, F, v1 = _derived(res.event_y, p)
    v2 = res.event_y[:, 2]
    target = np.where(kinds >= EVENT_KAPPA0,
                      kappa_targets[np.clip(kinds - EVENT_KAPPA0, 0, None)] if kappa_targets.size
                      else np.nan, np.nan)
    return {
        "mass_kg": res.mass_kg[lanes],
        "event": np.array([names.get(int(k), "kappa") for k in kinds], dtype=object),
        "kappa_target": target,
        "time_s": res.event_t,
        "y1_m": y1,
        "y2_m": y2,
        "velocity_m_s": v2,
        "y1_velocity_m_s": v1,
        "force_N": F,
        "kappa_v": model.kappa_v(v1, v2),
    }
