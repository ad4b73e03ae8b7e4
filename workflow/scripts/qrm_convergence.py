"""Rule qrm_convergence: every QR_M mass integrated to the fixed time qrm.convergence_horizon_s
without the stop event; the state there against the kappa_v = 0 hyperbola (Eq. 7)."""

import sys
from pathlib import Path

if "snakemake" not in globals():  # run on its own for debugging, see README
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from qrmuscle.mock import mock_snakemake

    snakemake = mock_snakemake(Path(__file__).stem, muscle="rat_gastrocnemius")
sys.path.insert(0, str(Path(snakemake.scriptdir).parent))
import numpy as np  # noqa: E402

from qrmuscle.artefacts import read_parquet, write_parquet  # noqa: E402
from qrmuscle.pipeline import geometry_from, muscle_from_row, solver_from  # noqa: E402
from qrmuscle.protocols import qrm_convergence_at  # noqa: E402
from qrmuscle.smk import prov, setup  # noqa: E402

log = setup(snakemake)
P = snakemake.params
par = read_parquet(snakemake.input.parameters).iloc[0]
res = qrm_convergence_at(muscle_from_row(par, P.model["q_AE"]), geometry_from(P.model),
                         solver_from(P.solver), np.asarray(P.masses_kg, dtype=float),
                         P.t_release_s, P.horizon_s)
log.info("state %g s after release: max relative deviation from Eq. 7 %.3g", P.horizon_s,
         float(np.max(res["rel_deviation"])))
write_parquet(snakemake.output.table, res, prov(snakemake, "sim_qrm_convergence"))
