"""Rule calibrate_rig: search the rig's unknown values (within physical bounds) so that the
emulated rig's fits come closest to the paper's hardware numbers.  Not part of `all`: its
result is copied into config/config.yaml (hw.rig) so the default run does not repeat it.  Its
noise comes from calibration.seeds only (the report's hw.seeds are never searched on).  Also
writes the sensitivity of every target to every searched value at the result
(docs/calibration.md, "what determines what")."""

import numpy as np
import pandas as pd
import yaml

from qrmuscle import calibrate
from qrmuscle.artefacts import atomic_write_text, read_parquet, write_parquet
from qrmuscle.config import qrf_forces_N, rig_values
from qrmuscle.pipeline import geometry_from, muscle_from_row
from qrmuscle.smk import prov, setup, snakemake_or_mock

snakemake = snakemake_or_mock(globals(), "calibrate_rig", muscle="rat_gastrocnemius")
log = setup(snakemake)
params = snakemake.params
par = read_parquet(snakemake.input.parameters).iloc[0]
muscle = muscle_from_row(par, params.model["q_AE"])
ctx = dict(
    muscle=muscle, geometry=geometry_from(params.model),
    forces_N=qrf_forces_N(muscle.F_max_N, params.qrf["force_min_N"], params.qrf["steps"]),
    masses_kg=np.asarray(params.masses_kg), qrf_repeats=params.search["qrf_repeats"],
    qrm_repeats=params.search["qrm_repeats"], t_release_s=params.t_release_s,
    t_eval_s=params.qrf["t_eval_s"], qrf_after_s=params.hw["qrf_record_after_s"],
    qrm_after_s=params.hw["qrm_record_after_s"], filt=params.extract,
    conv_window_s=params.extract["convergence_window_s"], fit_cfg=params.fit,
    seed=list(params.seeds),
)
base = rig_values(params.hw["rig"])
names = list(calibrate.SEARCHED)
history, best, best_row = calibrate.search(
    base, ctx, names, n_iterations=params.search["n_iterations"],
    workers=snakemake.threads, log=log.info, step=params.search["jacobian_step"],
    max_minutes=params.search["max_minutes"],
)
# the sensitivity of every target to every bounded value (searched or not) at the result
all_names = list(calibrate.BOUNDS)
sens, sens_history = calibrate.sensitivity(
    {**base, **best}, ctx, all_names, {n: {**base, **best}[n] for n in all_names},
    workers=snakemake.threads, log=log.info, step=params.search["profile_step"])
hist = pd.DataFrame(history + sens_history)
hist["error"] = hist["error"].astype(str)
meta = prov(snakemake, "calibration", seed=list(params.seeds))
write_parquet(snakemake.output.search, hist, meta)
write_parquet(snakemake.output.sensitivity, pd.DataFrame(sens), meta)
rig = {k: dict(v) for k, v in params.hw["rig"].items()}
for k, v in best.items():
    rig[k]["value"] = float(f"{v:.4g}")
lines = ["# Calibrated rig values (rule calibrate_rig); paste under hw.rig in config.yaml.",
         f"# search loss {best_row['loss']:.4g}; within bands: "
         f"{calibrate.within(best_row)}"]
atomic_write_text(snakemake.output.rig, "\n".join(lines) + "\n" + yaml.safe_dump(
    {"rig": rig}, sort_keys=False, width=120))
