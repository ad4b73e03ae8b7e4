"""Rule reproduction: SPEC section 6 numbers beside the pipeline's (Parquet and markdown)."""

from qrmuscle.artefacts import read_parquet, write_parquet, write_text_artefact
from qrmuscle.reproduction import markdown, reproduction_table
from qrmuscle.smk import prov, setup, snakemake_or_mock

snakemake = snakemake_or_mock(globals(), "reproduction", muscle="rat_gastrocnemius")
log = setup(snakemake)
inp = {k: read_parquet(v) for k, v in snakemake.input.items()}
par = inp["parameters"].iloc[0].to_dict()
traj = inp["trajectories"]
F_s0 = float(traj.loc[traj["time_s"] == 0.0, "force_N"].iloc[0])
table = reproduction_table(par, inp["sim_qrf"], inp["sim_qrm"], inp["fits"], inp["hw_qrm"], F_s0)
log.info("\n%s", table.to_string())
write_parquet(snakemake.output.table, table, prov(snakemake, "reproduction"))
write_text_artefact(snakemake.output.markdown, markdown(table, snakemake.wildcards.muscle,
                                                bool(table["paper_muscle"].all())),
                    prov(snakemake, "table_markdown"))
