"""Rule beyond_design: the emulated rig's fitted (D, R, R^2) against its build choices, one
emulation per controller rate (study `design` in `all`, `design_full` on demand)."""

import sys
from pathlib import Path

if "snakemake" not in globals():  # run on its own for debugging, see README
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from qrmuscle.mock import mock_snakemake

    snakemake = mock_snakemake(Path(__file__).stem, muscle="rat_gastrocnemius", study="design")
sys.path.insert(0, str(Path(snakemake.scriptdir).parent))
import pandas as pd  # noqa: E402

from qrmuscle import design  # noqa: E402
from qrmuscle.artefacts import read_parquet, write_parquet  # noqa: E402
from qrmuscle.config import rig_values  # noqa: E402
from qrmuscle.pipeline import geometry_from, muscle_from_row  # noqa: E402
from qrmuscle.rig import Rig, scale_to_muscle  # noqa: E402
from qrmuscle.smk import prov, setup  # noqa: E402

log = setup(snakemake)
P = snakemake.params
S = P.study
par = read_parquet(snakemake.input.parameters).iloc[0]
muscle = muscle_from_row(par, P.model["q_AE"])
rig = Rig.from_config(rig_values(P.rig))
if P.scale_rig:  # as the hardware rules: the paper's rig sized for this muscle
    rig = scale_to_muscle(rig, muscle.F_max_N, muscle.k_SE_N_m, muscle.D_PDE_max_N_s_m)
protocol = {k: S[k] for k in ("t_release_s", "qrf_record_after_s", "qrm_record_after_s",
                              "qrf_steps", "qrm_masses_kg", "repeats", "plant_step_s")}
protocol.update(t_eval_s=P.t_eval_s, force_min_N=P.force_min_N)
factors = dict(S["factors"])
lv = design.levels(factors, rig, muscle)
parts = [design.run_rate(lv, rate, muscle, geometry_from(P.model), rig, protocol, P.extract,
                         P.fit, P.seed, log=log.info)
         for rate in design.study_rates(factors, rig.control_rate_Hz)]
table = design.order_table(pd.concat(parts, ignore_index=True), design.FACTORS)
write_parquet(snakemake.output.table, table, prov(snakemake, "design_sensitivity", seed=P.seed))
log.info("%d rows", len(table))
