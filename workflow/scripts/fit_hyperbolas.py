"""Rule fit_hyperbolas: lmfit of Eq. 7 (kappa_v = 0, F_AE,max fixed) to each dataset."""

import sys
from pathlib import Path

if "snakemake" not in globals():  # run on its own for debugging, see README
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from qrmuscle.mock import mock_snakemake

    snakemake = mock_snakemake(Path(__file__).stem, muscle="rat_gastrocnemius")
sys.path.insert(0, str(Path(snakemake.scriptdir).parent))

from qrmuscle.artefacts import read_parquet, write_parquet  # noqa: E402
from qrmuscle.fit import fit_table  # noqa: E402
from qrmuscle.smk import prov, setup  # noqa: E402

log = setup(snakemake)
par = read_parquet(snakemake.input.parameters).iloc[0]
datasets = {
    name: read_parquet(snakemake.input[name]) for name in ("sim_qrf", "sim_qrm", "hw_qrf", "hw_qrm")
}
for name, d in datasets.items():  # flagged rows (negative tension) are no operating points
    if "negative_tension" in d and d["negative_tension"].any():
        log.info("%s: %d points with negative tension left out of the fits", name,
                 int(d["negative_tension"].sum()))
        datasets[name] = d[~d["negative_tension"]].reset_index(drop=True)
# the hardware datasets get an extra row with F_AE,max free (the rig's isometric force is lower)
table = fit_table(datasets, par, snakemake.params.fit, free_F_max=("hw_qrf", "hw_qrm"))
log.info("fits:\n%s", table.to_string())
write_parquet(snakemake.output.fits, table, prov(snakemake, "fits"))
