"""Rules fig3_qrf, fig4_qrm, fig5_hw_trajectories, fig6_sim_trajectories, fig7_kappa."""

import matplotlib.pyplot as plt
import pandas as pd

from qrmuscle import figures
from qrmuscle.artefacts import read_parquet, write_png
from qrmuscle.extract import recordings_signals
from qrmuscle.smk import prov, setup, snakemake_or_mock

snakemake = snakemake_or_mock(globals(), "fig3_qrf", muscle="rat_gastrocnemius")
log = setup(snakemake)
inp = {k: read_parquet(v) for k, v in snakemake.input.items()}
par = inp.pop("parameters").iloc[0].to_dict()
name = snakemake.params.figure
fits = inp.pop("fits", None)
hw_fit = None
if fits is not None:
    fits = fits.set_index("dataset")
    key = {"fig3_qrf": "hw_qrf", "fig4_qrm": "hw_qrm"}.get(name)
    hw_fit = fits.loc[key].to_dict() if key in fits.index else None
if name == "fig3_qrf":
    fig = figures.fig3_qrf(par, inp["sim_qrf"], inp.get("hw_qrf"), hw_fit)
elif name == "fig4_qrm":
    fig = figures.fig4_qrm(par, inp["sim_qrm"], inp.get("hw_qrm"), hw_fit)
elif name == "fig5_hw_trajectories":
    rec, pts = inp["recordings"], inp["hw_qrm"]
    first = {"repeat": 0, "seed": rec["seed"].min()} if "seed" in rec else {"repeat": 0}
    rec = rec[(rec[list(first)] == pd.Series(first)).all(axis=1)]  # one run per mass
    pts = pts[(pts[list(first)] == pd.Series(first)).all(axis=1)]
    sig = recordings_signals(rec, snakemake.params.extract)
    fig = figures.fig5_hw_trajectories(par, sig, pts)
elif name == "fig6_sim_trajectories":
    fig = figures.fig6_sim_trajectories(par, inp["trajectories"], inp["sim_qrm"])
elif name == "fig7_kappa":
    traj = inp["trajectories"]
    F_s0 = float(traj.loc[traj["time_s"] == 0.0, "force_N"].iloc[0])
    fig = figures.fig7_kappa(par, traj, inp["kappa_points"], F_s0, par["k_SE_N_m"],
                             inp.get("hw_kappa_points"))
else:
    raise ValueError(f"unknown figure {name!r}")
write_png(fig, snakemake.output.png, prov(snakemake, "figure"))
plt.close(fig)
log.info("wrote %s", snakemake.output.png)
