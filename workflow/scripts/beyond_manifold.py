"""Rule beyond_manifold: quick releases against a mass plus a constant force (the states in
between the isotonic and the spring-mass limits); operating points at v_max."""

import sys
from pathlib import Path

if "snakemake" not in globals():  # run on its own for debugging, see README
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from qrmuscle.mock import mock_snakemake

    snakemake = mock_snakemake(Path(__file__).stem, muscle="rat_gastrocnemius")
sys.path.insert(0, str(Path(snakemake.scriptdir).parent))
from qrmuscle.artefacts import read_parquet, write_parquet  # noqa: E402
from qrmuscle.manifold import simulate_manifold  # noqa: E402
from qrmuscle.pipeline import geometry_from, muscle_from_row, solver_from  # noqa: E402
from qrmuscle.smk import prov, setup  # noqa: E402

log = setup(snakemake)
P = snakemake.params
par = read_parquet(snakemake.input.parameters).iloc[0]
muscle = muscle_from_row(par, P.model["q_AE"])
M = P.manifold
pts = simulate_manifold(muscle, geometry_from(P.model), solver_from(P.solver), M["masses_kg"],
                        M["load_fractions"], P.t_release_s, M["convergence_tolerance"],
                        M["t_max_time_scales"])
flagged = pts[~pts["converged"]]
for _, r in flagged.iterrows():
    log.warning("flagged: mass_kg=%g F_load_N=%g: %s", r["mass_kg"], r["F_load_N"], r["reason"])
log.info("%d conditions; kappa_v at v_max from %.3g to %.3g; max |Eq. 7 residual| %.3g",
         len(pts), pts["kappa_at_vmax"].min(), pts["kappa_at_vmax"].max(),
         abs(pts["hyperbola_residual"]).max())
write_parquet(snakemake.output.points, pts, prov(snakemake, "manifold_points"))
