"""Rule beyond_identifiability: simulation-in-the-loop fits of D_PDE,max, R_PDE and k_SE from
QR_F, QR_M and both, on seeded noisy simulated data and on the emulated rig's points."""

import sys
from pathlib import Path

if "snakemake" not in globals():  # run on its own for debugging, see README
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from qrmuscle.mock import mock_snakemake

    snakemake = mock_snakemake(Path(__file__).stem, muscle="rat_gastrocnemius")
sys.path.insert(0, str(Path(snakemake.scriptdir).parent))
import pandas as pd  # noqa: E402

from qrmuscle import identifiability as idf  # noqa: E402
from qrmuscle.artefacts import read_parquet, write_parquet  # noqa: E402
from qrmuscle.smk import prov, setup  # noqa: E402

log = setup(snakemake)
P = snakemake.params
par = read_parquet(snakemake.input.parameters).iloc[0]
qrf_pts = read_parquet(snakemake.input.qrf_points)
qrm_pts = read_parquet(snakemake.input.qrm_points)
parts = [
    idf.study(par, P.model, P.solver, P.t_release_s, P.t_eval_s, P.force_min_N,
              P.identifiability, source, qrf_pts, qrm_pts, log=log.info,
              r_squared_min=P.r_squared_min)
    for source in ("sim", "hw")
]
table = pd.concat(parts, ignore_index=True)
write_parquet(snakemake.output.table, table,
              prov(snakemake, "identifiability", seed=P.identifiability["seed"]))
