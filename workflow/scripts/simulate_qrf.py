"""Rule simulate_qrf: isometric pre-phase, release, isotonic QR_F at each force (Eq. 14)."""

from qrmuscle.artefacts import read_parquet, write_parquet
from qrmuscle.config import qrf_forces_N
from qrmuscle.pipeline import geometry_from, muscle_from_row, solver_from
from qrmuscle.protocols import lane_params, simulate_qrf
from qrmuscle.records import qrf_trajectory_table
from qrmuscle.smk import prov, setup, snakemake_or_mock

snakemake = snakemake_or_mock(globals(), "simulate_qrf", muscle="rat_gastrocnemius")
log = setup(snakemake)
par = read_parquet(snakemake.input.parameters).iloc[0]
P = snakemake.params
muscle = muscle_from_row(par, P.model["q_AE"])
geometry = geometry_from(P.model)
forces = qrf_forces_N(muscle.F_max_N, P.qrf["force_min_N"], P.qrf["steps"])
res = simulate_qrf(
    muscle, geometry, solver_from(P.solver), forces, P.t_release_s, P.qrf["t_eval_s"], P.output["dt_s"],
    dt_pre_s=P.output["prephase_dt_s"],
)
p_full = lane_params(muscle, geometry, forces.size)
log.info("QR_F: %d forces, velocity range %.6g .. %.6g m/s", forces.size,
         res.velocity_m_s.min(), res.velocity_m_s.max())
write_parquet(
    snakemake.output.trajectories,
    qrf_trajectory_table(res, p_full),
    prov(snakemake, "sim_qrf_trajectories"),
)
