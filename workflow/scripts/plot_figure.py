"""Rules fig3_qrf, fig4_qrm, fig5_hw_trajectories, fig6_sim_trajectories, fig7_kappa: the
figure ``params.figure`` of the registry ``qrmuscle.report.figures.FIGURES``."""

from qrmuscle.io.warm import hand_over

hand_over(globals())  # a warm local run: the server's fork runs this script (io/warm.py)

import matplotlib.pyplot as plt

from qrmuscle.analysis.extract_recordings import recording_columns_used
from qrmuscle.report import figures
from qrmuscle.io.artefacts import parquet_columns, read_parquet, write_png
from qrmuscle.io.smk import prov, setup, snakemake_or_mock


def read_input(name, path):
    """An input table; of Fig. 5's recordings only the columns the extraction reads."""
    if name == "recordings":
        return read_parquet(path, columns=recording_columns_used(parquet_columns(path)))
    return read_parquet(path)


snakemake = snakemake_or_mock(globals(), "fig3_qrf", muscle="rat_gastrocnemius")
log = setup(snakemake)
inputs = {k: read_input(k, v) for k, v in snakemake.input.items()}
fig = figures.draw(snakemake.params.figure, inputs, snakemake.params)
write_png(fig, snakemake.output.png, prov(snakemake, "figure"))
plt.close(fig)
log.info("wrote %s", snakemake.output.png)
