"""Configuration checks that run before any job: unknown keys (with the nearest valid key),
the JSON schema, and the cross-field bounds a schema cannot express."""

from __future__ import annotations

import difflib
from pathlib import Path

import numpy as np
import yaml

from .theory import G_M_S2

SCHEMA_PATH = Path(__file__).resolve().parents[1] / "schemas" / "config.schema.yaml"


class ConfigError(ValueError):
    """A config value outside its bounds; the message names key, value and bound."""


def load_schema(path=SCHEMA_PATH) -> dict:
    with open(path) as f:
        return yaml.safe_load(f)


def unknown_keys(config, schema, prefix="") -> list[str]:
    """Messages for keys the schema does not know, each with the nearest valid key."""
    out = []
    if not isinstance(config, dict) or schema.get("type") != "object":
        return out
    props = schema.get("properties", {})
    extra = schema.get("additionalProperties", True)
    for key, value in config.items():
        where = f"{prefix}{key}"
        if key in props:
            out += unknown_keys(value, props[key], where + ".")
        elif isinstance(extra, dict):
            out += unknown_keys(value, extra, where + ".")
        elif extra is False:
            near = difflib.get_close_matches(str(key), list(props), n=1, cutoff=0.5)
            hint = f"; did you mean '{prefix}{near[0]}'?" if near else ""
            valid = ", ".join(sorted(props))
            out.append(f"unknown config key '{where}'{hint} (valid here: {valid})")
    return out


def _num(x):
    return isinstance(x, (int, float)) and not isinstance(x, bool) and np.isfinite(x)


def cross_field_errors(config) -> list[str]:
    """Bounds that involve two keys: weights below F_max, force range, muscle names."""
    errs = []
    qrf = config.get("qrf", {})
    for name, m in config.get("muscles", {}).items():
        F = m.get("F_max_N")
        if not _num(F) or F <= 0:
            continue
        fmin = qrf.get("force_min_N")
        if _num(fmin) and fmin >= F:
            errs.append(
                f"qrf.force_min_N = {fmin} must be below muscles.{name}.F_max_N = {F}"
            )
        key = f"muscles.{name}.masses_kg" if "masses_kg" in m else "qrm.masses_kg"
        masses = m.get("masses_kg", config.get("qrm", {}).get("masses_kg", []))
        hw_key = f"muscles.{name}.hw_masses_kg" if "hw_masses_kg" in m else "hw.qrm_masses_kg"
        hw_masses = m.get("hw_masses_kg", config.get("hw", {}).get("qrm_masses_kg", []))
        for k, ms in ((key, masses), (hw_key, hw_masses)):
            for mass in ms or []:
                if _num(mass) and mass > 0 and mass * G_M_S2 >= F:
                    errs.append(
                        f"{k}: mass {mass} kg of muscle '{name}' has weight "
                        f"{mass * G_M_S2:.6g} N >= F_max_N = {F} (bound: mass < "
                        f"{F / G_M_S2:.6g} kg)"
                    )
    fit = config.get("fit", {})
    for key in ("D_bounds_N_s_m", "R_bounds"):
        b = fit.get(key)
        if isinstance(b, list) and len(b) == 2 and all(_num(v) for v in b) and b[0] >= b[1]:
            errs.append(f"fit.{key} = {b}: lower bound must be below upper bound")
    errs += _beyond_errors(config)
    errs += _sweep_errors(config)
    errs += _seed_errors(config)
    return errs


def _seed_errors(config) -> list[str]:
    """Report seeds (hw.seeds) and calibration seeds (calibration.seeds) share no value: a
    hardware row judged on the noise the calibration was tuned on is in-sample."""
    hw = config.get("hw", {}).get("seeds") or []
    cal = config.get("calibration", {}).get("seeds") or []
    common = sorted(set(hw) & set(cal))
    if common:
        return [f"hw.seeds = {hw} and calibration.seeds = {cal} share {common}: the report "
                "seeds must be disjoint from the calibration seeds (bound: no common value)"]
    return []


def _sweep_errors(config) -> list[str]:
    """The sweep's mass fractions are ordered and, when it is on, its muscle exists."""
    sw = config.get("sweep")
    if not isinstance(sw, dict):
        return []
    errs = []
    muscles = sorted(config.get("muscles", {}))
    on = _num(sw.get("n_conditions")) and sw["n_conditions"] > 0
    if on and sw.get("muscle") not in muscles:
        errs.append(f"sweep.muscle = {sw.get('muscle')!r} is not one of muscles ({', '.join(muscles)})")
    lo, hi = sw.get("mass_fraction_min"), sw.get("mass_fraction_max")
    if _num(lo) and _num(hi) and lo > hi:
        errs.append(f"sweep.mass_fraction_min = {lo} must not exceed sweep.mass_fraction_max = {hi}")
    if on and sw.get("muscle") in muscles and _num(lo) and 0 < lo < 1:
        errs += _sweep_stiffness_errors(config, sw["muscle"], lo)
    return errs


def _sweep_stiffness_errors(config, name, fraction):
    """The sweep's compiled kernel is explicit only: a stiff lightest mass (the stiffest; see
    ``stiffness.predicted_steps``) is refused here, not after minutes of integration."""
    from .stiffness import eigenrates_1_s, predicted_steps, stiffness_message
    from .theory import derive_pde_parameters

    m = config["muscles"][name]
    try:
        R, D = derive_pde_parameters(m["F_max_N"], m["hill_A_N"], m["hill_B_m_s"], m["kappa_v"])
        qrm, solver = config["qrm"], config["solver"]
        mass = fraction * m["F_max_N"] / G_M_S2
        n = float(predicted_steps(m["F_max_N"], R, D, m["k_SE_N_m"], mass, qrm["t_max_s"],
                                  qrm["convergence_tolerance"], config["t_release_s"]))
        over = bool(eigenrates_1_s(m["F_max_N"], R, D, m["k_SE_N_m"], mass)[2])
    except (KeyError, TypeError, ValueError, ZeroDivisionError):
        return []  # reported by the schema and the other checks
    limit = int(config["solver"].get("max_steps", 500_000))
    if n > limit and over:
        return ["sweep: " + stiffness_message(name, m["k_SE_N_m"], D, fraction * m["F_max_N"]
                                              / G_M_S2, n, limit, "solver.max_steps")
                + " (the sweep's compiled kernel has no implicit fallback; or raise "
                "sweep.mass_fraction_min)"]
    return []


def _beyond_errors(config) -> list[str]:
    """Bounds of the beyond-the-paper studies: weights below every F_max, ordered bounds."""
    errs = []
    b = config.get("beyond")
    if not isinstance(b, dict):
        return errs
    lists = [("beyond.identifiability.qrm_masses_kg", b.get("identifiability", {}).get(
        "qrm_masses_kg", []))]
    lists += [(f"beyond.{d}.qrm_masses_kg", b.get(d, {}).get("qrm_masses_kg", []))
              for d in ("design", "design_full")]
    for name, m in config.get("muscles", {}).items():
        F = m.get("F_max_N")
        if not _num(F) or F <= 0:
            continue
        for key, ms in lists:
            for mass in ms or []:
                if _num(mass) and mass > 0 and mass * G_M_S2 >= F:
                    errs.append(f"{key}: mass {mass} kg of muscle '{name}' has weight "
                                f"{mass * G_M_S2:.6g} N >= F_max_N = {F} (bound: mass < "
                                f"{F / G_M_S2:.6g} kg)")
    ident = b.get("identifiability", {})
    v, sf = ident.get("bound_factors"), ident.get("start_factors")
    if isinstance(v, list) and len(v) == 2 and all(_num(x) for x in v):
        if not v[0] < 1.0 < v[1]:
            errs.append(f"beyond.identifiability.bound_factors = {v}: need lo < 1 < hi (the "
                        "true values must lie inside the bounds)")
        elif isinstance(sf, list) and all(_num(x) for x in sf):
            for name, f in zip(("D_PDE_max_N_s_m", "R_PDE", "k_SE_N_m"), sf):
                if not v[0] < f < v[1]:
                    errs.append(f"beyond.identifiability.start_factors: {name} factor {f} "
                                f"outside bound_factors ({v[0]}, {v[1]})")
    return errs


def _schema_error_message(err) -> str:
    path = ".".join(str(p) for p in err.absolute_path) or "(top level)"
    return f"config key '{path}': {err.message}"


def check_config(config, schema=None) -> None:
    """Raise ConfigError listing every problem; return None when the config is valid."""
    import jsonschema

    schema = schema or load_schema()
    errs = unknown_keys(config, schema)
    validator = jsonschema.Draft202012Validator(schema)
    for e in sorted(validator.iter_errors(config), key=lambda e: list(map(str, e.absolute_path))):
        if e.validator == "additionalProperties" and errs:
            continue  # already reported with a suggestion
        errs.append(_schema_error_message(e))
    if not errs:
        errs += cross_field_errors(config)
    if errs:
        raise ConfigError("invalid configuration:\n  - " + "\n  - ".join(errs))


def canonical_order(obj):
    """The config with every mapping's keys sorted, recursively (lists keep their order).

    Rules receive config subsets through ``params:``; Snakemake compares them by value *and*
    order, so a reordered config file must not look like a changed one.
    """
    if isinstance(obj, dict):
        return {k: canonical_order(obj[k]) for k in sorted(obj)}
    if isinstance(obj, list):
        return [canonical_order(v) for v in obj]
    return obj


def muscle_masses(config, muscle) -> list[float]:
    """QR_M mass sweep of one muscle: its own ``masses_kg`` or the global ``qrm.masses_kg``."""
    m = config["muscles"][muscle]
    return [float(x) for x in m.get("masses_kg", config["qrm"]["masses_kg"])]


def muscle_hw_masses(config, muscle) -> list[float]:
    """Emulated-rig QR_M masses of one muscle: its ``hw_masses_kg`` or ``hw.qrm_masses_kg``."""
    m = config["muscles"][muscle]
    return [float(x) for x in m.get("hw_masses_kg", config["hw"]["qrm_masses_kg"])]


def rig_values(rig_cfg) -> dict:
    """{name: value} of the ``hw.rig`` entries (each {value, unit, source})."""
    return {k: v["value"] for k, v in rig_cfg.items()}


def qrf_forces_N(F_max_N, force_min_N, steps) -> np.ndarray:
    """The QR_F force sweep: ``steps`` forces evenly spaced in [force_min_N, F_max_N)."""
    return np.linspace(force_min_N, F_max_N, steps, endpoint=False)
