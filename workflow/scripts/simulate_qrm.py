"""Rule simulate_qrm: isometric pre-phase, release, QR_M against each mass (Eqs. 13, 15)."""

import numpy as np

from qrmuscle.artefacts import read_parquet, write_parquet
from qrmuscle.pipeline import geometry_from, muscle_from_row, solver_from
from qrmuscle.protocols import simulate_qrm
from qrmuscle.records import qrm_event_table, qrm_trajectory_table
from qrmuscle.smk import prov, setup, snakemake_or_mock

snakemake = snakemake_or_mock(globals(), "simulate_qrm", muscle="rat_gastrocnemius")
log = setup(snakemake)
par = read_parquet(snakemake.input.parameters).iloc[0]
P = snakemake.params
muscle = muscle_from_row(par, P.model["q_AE"])
res = simulate_qrm(
    muscle,
    geometry_from(P.model),
    solver_from(P.solver),
    np.asarray(P.masses_kg, dtype=float),
    P.t_release_s,
    P.output["dt_s"],
    P.qrm["kappa_targets"],
    convergence_tol=P.qrm["convergence_tolerance"],
    t_max_s=P.qrm["t_max_s"],
    dt_pre_s=P.output["prephase_dt_s"],
)
for m, t in zip(res.mass_kg, res.t_end_s):
    log.info("QR_M mass %.6g kg: converged at t = %.6g s after release", m, t)
write_parquet(
    snakemake.output.trajectories, qrm_trajectory_table(res), prov(snakemake, "sim_qrm_trajectories")
)
write_parquet(
    snakemake.output.events,
    qrm_event_table(res, P.qrm["kappa_targets"]),
    prov(snakemake, "sim_qrm_events"),
)
