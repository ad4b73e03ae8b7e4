"""Rule calibrate_rig: search the rig's unknown values (within physical bounds) so that the
emulated rig's fits come closest to the paper's hardware numbers.  Not part of `all`: its
result is copied into config/config.yaml (hw.rig) so the default run does not repeat it.  Its
noise comes from calibration.seeds only (the report's hw.seeds are never searched on)."""

import sys
from pathlib import Path

if "snakemake" not in globals():  # run on its own for debugging, see README
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from qrmuscle.mock import mock_snakemake

    snakemake = mock_snakemake(Path(__file__).stem, muscle="rat_gastrocnemius")
sys.path.insert(0, str(Path(snakemake.scriptdir).parent))
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import yaml  # noqa: E402

from qrmuscle import calibrate  # noqa: E402
from qrmuscle.artefacts import atomic_write_text, read_parquet, write_parquet  # noqa: E402
from qrmuscle.config import qrf_forces_N, rig_values  # noqa: E402
from qrmuscle.pipeline import geometry_from, muscle_from_row  # noqa: E402
from qrmuscle.smk import prov, setup  # noqa: E402

log = setup(snakemake)
P = snakemake.params
par = read_parquet(snakemake.input.parameters).iloc[0]
muscle = muscle_from_row(par, P.model["q_AE"])
ctx = dict(
    muscle=muscle, geometry=geometry_from(P.model),
    forces_N=qrf_forces_N(muscle.F_max_N, P.qrf["force_min_N"], P.qrf["steps"]),
    masses_kg=np.asarray(P.masses_kg), qrf_repeats=P.search["qrf_repeats"],
    qrm_repeats=P.search["qrm_repeats"], t_release_s=P.t_release_s,
    t_eval_s=P.qrf["t_eval_s"], qrf_after_s=P.hw["qrf_record_after_s"],
    qrm_after_s=P.hw["qrm_record_after_s"], filt=P.extract,
    conv_window_s=P.extract["convergence_window_s"], fit_cfg=P.fit, seed=list(P.seeds),
)
base = rig_values(P.hw["rig"])
history, best, best_row = calibrate.search(
    base, ctx, list(calibrate.BOUNDS), n_lhs=P.search["n_lhs"],
    n_nelder_mead=P.search["n_nelder_mead"], seed=P.seeds[0], workers=snakemake.threads,
    log=log.info,
)
hist = pd.DataFrame(history)
hist["error"] = hist["error"].astype(str)
write_parquet(snakemake.output.search, hist, prov(snakemake, "calibration", seed=list(P.seeds)))
rig = {k: dict(v) for k, v in P.hw["rig"].items()}
for k, v in best.items():
    rig[k]["value"] = float(f"{v:.4g}")
lines = ["# Calibrated rig values (rule calibrate_rig); paste under hw.rig in config.yaml.",
         f"# search loss {best_row['loss']:.4g}; within bands: "
         f"{calibrate.within(best_row)}"]
atomic_write_text(snakemake.output.rig, "\n".join(lines) + "\n" + yaml.safe_dump(
    {"rig": rig}, sort_keys=False, width=120))
