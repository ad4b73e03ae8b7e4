"""Rules emulate_qrf, emulate_qrm: the emulated rig's 1 kHz recordings (paper Sect. 2.4)."""

import sys
from pathlib import Path

if "snakemake" not in globals():  # run on its own for debugging, see README
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from qrmuscle.mock import mock_snakemake

    snakemake = mock_snakemake(Path(__file__).stem, muscle="rat_gastrocnemius")
sys.path.insert(0, str(Path(snakemake.scriptdir).parent))
import numpy as np  # noqa: E402

from qrmuscle.artefacts import read_parquet, write_parquet  # noqa: E402
from qrmuscle.config import qrf_forces_N, rig_values  # noqa: E402
from qrmuscle.pipeline import geometry_from, muscle_from_row  # noqa: E402
from qrmuscle.rig import Rig, qrf_sweep, qrm_sweep, scale_to_muscle  # noqa: E402
from qrmuscle.smk import prov, setup  # noqa: E402

log = setup(snakemake)
P = snakemake.params
par = read_parquet(snakemake.input.parameters).iloc[0]
muscle = muscle_from_row(par, P.model["q_AE"])
geometry = geometry_from(P.model)
rig = Rig.from_config(rig_values(P.rig))
if P.scale_rig:  # the paper's rig sized for this muscle (rig.RIG_SCALING; 1.0 for the paper's)
    rig = scale_to_muscle(rig, muscle.F_max_N, muscle.k_SE_N_m, muscle.D_PDE_max_N_s_m,
                          min(P.hw_masses_kg))
    log.info("rig sized for %s: %s", muscle.name, rig)
if P.kind == "qrf":
    forces = qrf_forces_N(muscle.F_max_N, P.qrf["force_min_N"], P.qrf["steps"])
    table, _ = qrf_sweep(muscle, geometry, rig, forces, P.qrf["repeats"], P.t_release_s,
                         P.record_after_s, P.seed)
    kind = "hw_qrf_recordings"
else:
    table, _ = qrm_sweep(muscle, geometry, rig, np.asarray(P.hw_masses_kg), P.repeats,
                         P.t_release_s, P.record_after_s, P.seed)
    kind = "hw_qrm_recordings"
log.info("%s: %d runs, %d samples", P.kind, int(table["run_id"].max()) + 1, table["run_id"].size)
write_parquet(snakemake.output.recordings, table, prov(snakemake, kind, seed=P.seed))
