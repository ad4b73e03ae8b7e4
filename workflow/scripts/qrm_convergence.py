"""Rule qrm_convergence: every QR_M mass integrated to the fixed time qrm.convergence_horizon_s
without the stop event; the state there against the kappa_v = 0 hyperbola (Eq. 7)."""

from qrmuscle.io.warm import hand_over

hand_over(globals())  # a warm local run: the server's fork runs this script (io/warm.py)

import numpy as np

from qrmuscle.io.artefacts import read_parquet, write_parquet
from qrmuscle.protocols.build import geometry_from, muscle_from_row, solver_from
from qrmuscle.protocols.quick_release import qrm_convergence_at
from qrmuscle.io.smk import prov, setup, snakemake_or_mock

snakemake = snakemake_or_mock(globals(), "qrm_convergence", muscle="rat_gastrocnemius")
log = setup(snakemake)
params = snakemake.params
par = read_parquet(snakemake.input.parameters).iloc[0]
res = qrm_convergence_at(muscle_from_row(par, params.model["q_AE"]), geometry_from(params.model),
                         solver_from(params.solver), np.asarray(params.masses_kg, dtype=float),
                         params.t_release_s, params.horizon_s)
log.info("state %g s after release: max relative deviation from Eq. 7 %.3g", params.horizon_s,
         float(np.max(res["rel_deviation"])))
write_parquet(snakemake.output.table, res, prov(snakemake, "sim_qrm_convergence"))
