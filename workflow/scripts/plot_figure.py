"""Rules fig3_qrf, fig4_qrm, fig5_hw_trajectories, fig6_sim_trajectories, fig7_kappa: the
figure ``params.figure`` of the registry ``qrmuscle.report.figures.FIGURES``."""

from qrmuscle.io.warm import hand_over

hand_over(globals())  # a warm local run: the server's fork runs this script (io/warm.py)

import matplotlib.pyplot as plt

from qrmuscle.report import figures
from qrmuscle.io.artefacts import read_parquet, write_png
from qrmuscle.io.smk import prov, setup, snakemake_or_mock

snakemake = snakemake_or_mock(globals(), "fig3_qrf", muscle="rat_gastrocnemius")
log = setup(snakemake)
inputs = {k: read_parquet(v) for k, v in snakemake.input.items()}
fig = figures.draw(snakemake.params.figure, inputs, snakemake.params)
write_png(fig, snakemake.output.png, prov(snakemake, "figure"))
plt.close(fig)
log.info("wrote %s", snakemake.output.png)
