"""Rule reproduction: SPEC section 6 numbers beside the pipeline's (Parquet and markdown), the
hardware rows as medians over the report seeds; the per-seed table docs/calibration.md quotes."""

import sys
from pathlib import Path

if "snakemake" not in globals():  # run on its own for debugging, see README
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from qrmuscle.mock import mock_snakemake

    snakemake = mock_snakemake(Path(__file__).stem, muscle="rat_gastrocnemius")
sys.path.insert(0, str(Path(snakemake.scriptdir).parent))
from qrmuscle.artefacts import read_parquet, write_parquet, write_text_artefact  # noqa: E402
from qrmuscle.pipeline import muscle_from_row  # noqa: E402
from qrmuscle.reproduction import (  # noqa: E402
    markdown,
    qrf_check,
    reproduction_table,
    seed_table_markdown,
)
from qrmuscle.smk import prov, setup  # noqa: E402

log = setup(snakemake)
P = snakemake.params
inp = {k: read_parquet(v) for k, v in snakemake.input.items()}
par = inp["parameters"].iloc[0].to_dict()
traj = inp["trajectories"]
F_s0 = float(traj.loc[traj["time_s"] == 0.0, "force_N"].iloc[0])
qtraj = inp["qrf_trajectories"]
at_release = qtraj[qtraj["time_s"] == 0.0].set_index("F_ext_N")["force_N"]
pts = inp["sim_qrf"]
check = qrf_check(pts, at_release.loc[pts["F_ext_N"]].to_numpy(), muscle_from_row(par, P.q_AE),
                  P.load_bandwidth_Hz, P.t_eval_s, P.solver["rtol"], P.solver["atol"])
log.info("QR_F check:\n%s", check.to_string())
table = reproduction_table(par, check, inp["sim_qrm"], inp["convergence"], inp["seed_fits"],
                           inp["hw_qrm"], inp["kappa_points"], F_s0, P.convergence_tolerance)
log.info("\n%s", table.to_string())
write_parquet(snakemake.output.table, table, prov(snakemake, "reproduction"))
write_text_artefact(snakemake.output.markdown, markdown(table, snakemake.wildcards.muscle,
                                                bool(table["paper_muscle"].all())),
                    prov(snakemake, "table_markdown"))
write_text_artefact(snakemake.output.seeds, seed_table_markdown(inp["seed_fits"], inp["hw_qrm"]),
                    prov(snakemake, "table_markdown"))
