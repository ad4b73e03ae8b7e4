"""Rule rig_ablation: the configured rig (hw.rig) on the report seeds, and with each of its
second-pass mechanisms switched off alone (docs/calibration.md, "what each mechanism does").
Part of the target `calibrate`, not of `all`."""

import numpy as np
import pandas as pd

from qrmuscle import calibrate
from qrmuscle.artefacts import read_parquet, write_parquet
from qrmuscle.config import qrf_forces_N, rig_values
from qrmuscle.pipeline import geometry_from, muscle_from_row
from qrmuscle.smk import prov, setup, snakemake_or_mock

snakemake = snakemake_or_mock(globals(), "rig_ablation", muscle="rat_gastrocnemius")
log = setup(snakemake)
params = snakemake.params
par = read_parquet(snakemake.input.parameters).iloc[0]
muscle = muscle_from_row(par, params.model["q_AE"])
ctx = dict(
    muscle=muscle, geometry=geometry_from(params.model),
    forces_N=qrf_forces_N(muscle.F_max_N, params.qrf["force_min_N"], params.qrf["steps"]),
    masses_kg=np.asarray(params.masses_kg), qrf_repeats=params.qrf["repeats"],
    qrm_repeats=params.hw["qrm_repeats"], t_release_s=params.t_release_s,
    t_eval_s=params.qrf["t_eval_s"], qrf_after_s=params.hw["qrf_record_after_s"],
    qrm_after_s=params.hw["qrm_record_after_s"], filt=params.extract,
    conv_window_s=params.extract["convergence_window_s"], fit_cfg=params.fit,
    seed=list(params.seeds),
)
rows = calibrate.ablation(rig_values(params.hw["rig"]), ctx, workers=snakemake.threads,
                          log=log.info)
table = pd.DataFrame(rows)
table["error"] = table["error"].astype(str)
log.info("\n%s", table.to_string())
write_parquet(snakemake.output.table, table, prov(snakemake, "rig_ablation",
                                                  seed=list(params.seeds)))
