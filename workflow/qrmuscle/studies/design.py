"""Design study for actuator builders: how the emulated rig's build choices change what its
quick releases report.

One factor at a time around the calibrated rig (config ``hw.rig``): controller rate, motor
friction, motor-encoder resolution, SE stiffness, and the controller rate once more with the
motor's Coulomb friction removed (to separate the two).  Each
level runs the rig's QR_F and QR_M sweeps (``rig.emulate``), the pipeline's extraction from
recordings (``extract``) and its Eq. 7 fits (``fit``), and reports the fitted (D, R, R^2)
against the nominal muscle's.  Levels that share a controller rate run as lanes of one
emulation (friction, encoder and SE stiffness are per-run arrays), so a rate costs one call.

The plant's integration step is held at ``plant_step_s`` for every controller rate (substeps
per period = ceil(period / plant_step_s)), so a change of controller rate is not confounded
with a change of the plant's numerical accuracy.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pandas as pd

from ..analysis import extract_common, extract_recordings, fit
from ..protocols.quick_release import qrf_forces_N
from ..rig.emulator import seeded_rng, emulate, recording_table

FACTORS = ("control_rate_Hz", "motor_coulomb_scale", "encoder_counts_per_rev", "k_SE_scale",
           "frictionless_control_rate_Hz")
# what each factor changes, in physical units (the table's ``setting`` column)
SETTING = {
    "control_rate_Hz": "control_rate_Hz",
    "motor_coulomb_scale": "motor_coulomb_N",
    "encoder_counts_per_rev": "encoder_counts_per_rev",
    "k_SE_scale": "k_SE_N_m",
    "frictionless_control_rate_Hz": "control_rate_Hz",
}


class DesignError(ValueError):
    """A design level outside its bounds; the message names the factor and value."""


def substeps_for(rate_Hz, plant_step_s):
    """Plant RK4 substeps per controller period so that the step is at most plant_step_s."""
    return max(1, math.ceil(1.0 / (rate_Hz * plant_step_s) - 1e-9))


def levels(factors, rig, muscle):
    """The study's levels: one per (factor, value), each a dict of rig/muscle settings.

    ``factors`` maps factor names (FACTORS) to value lists.  The nominal value of a factor is
    the calibrated rig's (rate, encoder) or scale 1 (friction, stiffness).
    ``frictionless_control_rate_Hz``: the controller rate with the motor's Coulomb friction
    set to zero (the load side's guide and wheel friction are part of the bench and kept).
    """
    unknown = set(factors) - set(FACTORS)
    if unknown:
        raise DesignError(f"unknown design factors {sorted(unknown)} (valid: {FACTORS})")
    base = {"control_rate_Hz": float(rig.control_rate_Hz), "motor_coulomb_N":
            float(rig.motor_coulomb_N), "encoder_counts_per_rev": int(rig.encoder_counts_per_rev),
            "k_SE_N_m": float(muscle.k_SE_N_m), "carriage_coulomb_N":
            float(rig.carriage_coulomb_N), "wheel_friction_coefficient":
            float(rig.wheel_friction_coefficient)}
    out = []
    for name, values in factors.items():
        for v in values:
            s = dict(base)
            if name in ("control_rate_Hz", "frictionless_control_rate_Hz"):
                if v <= 0:
                    raise DesignError(f"design factor {name} = {v}: must be > 0")
                s["control_rate_Hz"] = float(v)
                if name == "frictionless_control_rate_Hz":
                    s["motor_coulomb_N"] = 0.0
            elif name == "motor_coulomb_scale":
                if v < 0:
                    raise DesignError(f"design factor motor_coulomb_scale = {v}: must be >= 0")
                s["motor_coulomb_N"] = float(v) * base["motor_coulomb_N"]
            elif name == "encoder_counts_per_rev":
                if v < 1 or int(v) != v:
                    raise DesignError(f"design factor encoder_counts_per_rev = {v}: must be a "
                                      "positive integer")
                s["encoder_counts_per_rev"] = int(v)
            elif name == "k_SE_scale":
                if v <= 0:
                    raise DesignError(f"design factor k_SE_scale = {v}: must be > 0")
                s["k_SE_N_m"] = float(v) * base["k_SE_N_m"]
            out.append({"factor": name, "value": float(v), "setting": float(s[SETTING[name]]),
                        **s})
    return out


def rates(level_list):
    """The distinct controller rates of the levels (one emulation group each), sorted."""
    return sorted({lv["control_rate_Hz"] for lv in level_list})


def _groups(level_list, rate_Hz):
    """Distinct settings at one controller rate (shared by levels with equal settings)."""
    keys = ("motor_coulomb_N", "encoder_counts_per_rev", "k_SE_N_m", "carriage_coulomb_N",
            "wheel_friction_coefficient")
    settings = []
    for lv in level_list:
        if lv["control_rate_Hz"] != rate_Hz:
            continue
        s = tuple(lv[k] for k in keys)
        if s not in settings:
            settings.append(s)
    return keys, settings


class CommonRandomNumbers:
    """A numpy Generator stand-in that gives every block of runs the same draws.

    ``rig.emulate`` draws its per-run randomness (friction scatter, magnet jitter, load-cell
    noise) with ``standard_normal`` along the run axis; drawing one block and tiling it makes
    the settings of a design group differ only by the factor, not by the noise realisation
    (common random numbers), so small factor effects are not drowned by run-to-run scatter.
    """

    def __init__(self, rng, blocks):
        self.rng, self.blocks = rng, int(blocks)

    def standard_normal(self, size):
        shape = (size,) if np.isscalar(size) else tuple(size)
        if shape[0] % self.blocks:
            raise DesignError(f"{shape[0]} runs do not split into {self.blocks} blocks")
        one = self.rng.standard_normal((shape[0] // self.blocks,) + shape[1:])
        return np.tile(one, (self.blocks,) + (1,) * (len(shape) - 1))


def run_rate(level_list, rate_Hz, muscle, geometry, rig, protocol, filt, fit_cfg, seed,
             log=None):
    """Emulate, extract and fit every level at one controller rate; one row per
    (factor, value, dataset) with the level's fitted D, R and R^2 (datasets hw_qrf, hw_qrm).

    ``protocol``: t_release_s, t_eval_s, qrf_record_after_s, qrm_record_after_s,
    force_min_N, qrf_steps, qrm_masses_kg, repeats, plant_step_s.
    """
    keys, settings = _groups(level_list, rate_Hz)
    if not settings:
        raise DesignError(f"no design level at control_rate_Hz = {rate_Hz}")
    forces = qrf_forces_N(muscle.F_max_N, protocol["force_min_N"], protocol["qrf_steps"])
    masses = np.asarray(protocol["qrm_masses_kg"], dtype=float)
    reps = int(protocol["repeats"])
    r = replace(rig, control_rate_Hz=float(rate_Hz),
                substeps=substeps_for(rate_Hz, protocol["plant_step_s"]))
    fits = {}
    for kind, cond, after in (("qrf", forces, protocol["qrf_record_after_s"]),
                              ("qrm", masses, protocol["qrm_record_after_s"])):
        per = cond.size * reps
        n = per * len(settings)
        arr = {k: np.repeat([s[i] for s in settings], per) for i, k in enumerate(keys)}
        rig_k = replace(r, motor_coulomb_N=arr["motor_coulomb_N"],
                        encoder_counts_per_rev=arr["encoder_counts_per_rev"],
                        carriage_coulomb_N=arr["carriage_coulomb_N"],
                        wheel_friction_coefficient=arr["wheel_friction_coefficient"])
        mus = replace(muscle, k_SE_N_m=arr["k_SE_N_m"])
        load = np.tile(np.repeat(cond, reps), len(settings))
        rep = np.tile(np.arange(reps), cond.size * len(settings))
        # the same noise stream for every rate and setting: levels differ only by the factor
        rng = CommonRandomNumbers(seeded_rng(seed, muscle.name, f"design/{kind}"),
                                  len(settings))
        rec = emulate(mus, geometry, rig_k, kind, load, protocol["t_release_s"], after, rng)
        table = pd.DataFrame(recording_table(rec, "F_ext_N" if kind == "qrf" else "mass_kg",
                                             load, rep))
        par = {"F_max_N": muscle.F_max_N, "D_PDE_max_N_s_m": muscle.D_PDE_max_N_s_m,
               "R_PDE": muscle.R_PDE}
        for i in range(len(settings)):
            runs = table[table["run_id"].to_numpy() // per == i]
            where = f"design {rate_Hz:g} Hz setting {i} QR_{kind[-1].upper()}"
            try:  # a level whose recordings give no points is a flagged row, not a failed run
                if kind == "qrf":
                    pts = extract_recordings.recordings_qrf_points(runs, protocol["t_eval_s"],
                                                                   filt, where)
                else:
                    pts = extract_recordings.recordings_qrm_points(
                        runs, filt, filt["convergence_window_s"], where)
                f = fit.fit_table({f"hw_{kind}": pts}, par, fit_cfg).iloc[0].to_dict()
            except extract_common.ExtractionError as e:
                f = {c: np.nan for c in ("D_PDE_max_N_s_m", "R_PDE", "r_squared", "D_stderr",
                                         "R_stderr")}
                f.update(n_points=0, trusted=False, trust_reason=f"no points: {e}")
            fits[(i, kind)] = f
        if log:
            log(f"{rate_Hz:g} Hz {kind}: {n} runs, {len(settings)} settings")
    rows = []
    for lv in level_list:
        if lv["control_rate_Hz"] != rate_Hz:
            continue
        i = settings.index(tuple(lv[k] for k in keys))
        for kind in ("qrf", "qrm"):
            f = fits[(i, kind)]
            rows.append({
                "factor": lv["factor"], "value": lv["value"], "setting": lv["setting"],
                "setting_name": SETTING[lv["factor"]], "dataset": f"hw_{kind}",
                "D_fit": f["D_PDE_max_N_s_m"], "R_fit": f["R_PDE"], "r_squared": f["r_squared"],
                "D_stderr": f["D_stderr"], "R_stderr": f["R_stderr"], "n_points": f["n_points"],
                "D_nominal": muscle.D_PDE_max_N_s_m, "R_nominal": muscle.R_PDE,
                "D_rel_error": f["D_PDE_max_N_s_m"] / muscle.D_PDE_max_N_s_m - 1.0,
                "R_error": f["R_PDE"] - muscle.R_PDE,
                "control_rate_Hz": lv["control_rate_Hz"], "motor_coulomb_N": lv["motor_coulomb_N"],
                "encoder_counts_per_rev": lv["encoder_counts_per_rev"],
                "k_SE_N_m": lv["k_SE_N_m"], "substeps": substeps_for(rate_Hz,
                                                                      protocol["plant_step_s"]),
                "trusted": bool(f.get("trusted", False)),
                "trust_reason": str(f.get("trust_reason", "")),
            })
    return pd.DataFrame(rows)


def protocol_times(muscle, study, convergence_window_s):
    """The study's time limits from the muscle's own time scales: the release after
    ``t_release_time_scales`` x D_PDE,max / k_SE (``timescales.isometric_time_constant_s``),
    the QR_M recording ``qrm_record_time_scales`` x the longest time to v_max of the masses at
    the lowest k_SE level (``timescales.qrm_time_to_peak_s``: half a spring-mass period, or
    three slow time constants where a mass is overdamped) plus the extraction's convergence
    window.  QR_F records the
    protocol's own t_eval_s plus ``qrf_record_after_s`` - t_eval_s (kept as configured)."""
    from ..physics.timescales import isometric_time_constant_s, qrm_time_to_peak_s

    k_lo = muscle.k_SE_N_m * min([1.0] + list(study["factors"].get("k_SE_scale", [])))
    t_peak = qrm_time_to_peak_s(muscle.F_max_N, muscle.R_PDE, muscle.D_PDE_max_N_s_m, k_lo,
                                study["qrm_masses_kg"])
    tau = isometric_time_constant_s(muscle.D_PDE_max_N_s_m, muscle.k_SE_N_m)
    return {
        "t_release_s": float(study["t_release_time_scales"] * tau),
        "qrm_record_after_s": float(study["qrm_record_time_scales"] * np.max(t_peak)
                                    + convergence_window_s),
    }


def order_table(table, factors):
    """Rows in the config's factor order, then value, then dataset (stable output)."""
    rank = {f: i for i, f in enumerate(factors)}
    t = table.assign(_r=table["factor"].map(rank))
    t = t.sort_values(["_r", "value", "dataset"], kind="mergesort").drop(columns="_r")
    return t.reset_index(drop=True)


def study_rates(factors, nominal_rate_Hz):
    """Controller rates a study needs (one emulation group each): every rate factor's values
    and the nominal rate (the other factors' levels run at it)."""
    r = set(factors.get("control_rate_Hz", [])) | set(factors.get("frictionless_control_rate_Hz",
                                                                  []))
    return sorted({float(x) for x in r} | {float(nominal_rate_Hz)})
