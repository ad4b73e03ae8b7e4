"""Rule simulate_qrf: isometric pre-phase, release, isotonic QR_F at each force against a load
with a first-order force lag (qrf.load_bandwidth_Hz), integrated to t_eval_s (Eqs. 13, 14)."""

import sys
from pathlib import Path

if "snakemake" not in globals():  # run on its own for debugging, see README
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from qrmuscle.mock import mock_snakemake

    snakemake = mock_snakemake(Path(__file__).stem, muscle="rat_gastrocnemius")
sys.path.insert(0, str(Path(snakemake.scriptdir).parent))

from qrmuscle.artefacts import read_parquet, write_parquet  # noqa: E402
from qrmuscle.config import qrf_forces_N  # noqa: E402
from qrmuscle.pipeline import geometry_from, muscle_from_row, solver_from  # noqa: E402
from qrmuscle.protocols import lane_params, simulate_qrf  # noqa: E402
from qrmuscle.records import qrf_trajectory_table  # noqa: E402
from qrmuscle.smk import prov, setup  # noqa: E402

log = setup(snakemake)
par = read_parquet(snakemake.input.parameters).iloc[0]
P = snakemake.params
muscle = muscle_from_row(par, P.model["q_AE"])
geometry = geometry_from(P.model)
forces = qrf_forces_N(muscle.F_max_N, P.qrf["force_min_N"], P.qrf["steps"])
res = simulate_qrf(
    muscle, geometry, solver_from(P.solver), forces, P.t_release_s, P.qrf["t_eval_s"], P.output["dt_s"],
    dt_pre_s=P.output["prephase_dt_s"], load_bandwidth_Hz=P.qrf["load_bandwidth_Hz"],
)
p_full = lane_params(muscle, geometry, forces.size)
log.info("QR_F: %d forces, velocity range %.6g .. %.6g m/s", forces.size,
         res.velocity_m_s.min(), res.velocity_m_s.max())
write_parquet(
    snakemake.output.trajectories,
    qrf_trajectory_table(res, p_full),
    prov(snakemake, "sim_qrf_trajectories"),
)
