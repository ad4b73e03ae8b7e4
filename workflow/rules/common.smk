# Shared helpers: config validation (before any job runs), config subsets for params:.

import sys
from pathlib import Path

from snakemake.utils import validate

sys.path.insert(0, str(Path(workflow.basedir) / "workflow"))

from qrmuscle.config import (  # noqa: E402
    canonical_order,
    check_config,
    muscle_force_min_N,
    muscle_hw_masses,
    muscle_masses,
    muscle_qrf,
    study_config,
)

check_config(config)
validate(config, schema="../schemas/config.schema.yaml")
_ordered = canonical_order(dict(config))  # key order of the file never triggers a rerun
config.clear()
config.update(_ordered)

MUSCLES = sorted(config["muscles"])
ENV = "../envs/pipeline.yaml"


wildcard_constraints:
    muscle="|".join(MUSCLES),


def subset(section, *keys):
    """The named keys of a config section, in a fixed order (stable params, no spurious reruns)."""
    return {k: config[section][k] for k in keys}


def muscle_cfg(wildcards):
    return dict(sorted(config["muscles"][wildcards.muscle].items()))


def masses(wildcards):
    return muscle_masses(config, wildcards.muscle)


def hw_masses(wildcards):
    return muscle_hw_masses(config, wildcards.muscle)


FIGURES = [
    "fig3_qrf",
    "fig4_qrm",
    "fig5_hw_trajectories",
    "fig6_sim_trajectories",
    "fig7_kappa",
]


# The later .smk files add their default-run artefacts with EXTRA_TARGETS.append(fn), where
# fn() returns a list of paths. all_outputs() (rule all, the manifest) includes them.
EXTRA_TARGETS = []


def all_outputs():
    out = []
    for m in MUSCLES:
        r = f"results/{m}"
        out += [
            f"{r}/parameters.parquet",
            f"{r}/sim/qrf_trajectories.parquet",
            f"{r}/sim/qrf_points.parquet",
            f"{r}/sim/qrm_trajectories.parquet",
            f"{r}/sim/qrm_events.parquet",
            f"{r}/sim/qrm_points.parquet",
            f"{r}/sim/kappa_points.parquet",
            f"{r}/fits.parquet",
            f"{r}/reproduction.parquet",
            f"{r}/reproduction.md",
            f"{r}/hw/qrf_recordings.parquet",
            f"{r}/hw/qrm_recordings.parquet",
            f"{r}/hw/qrf_points.parquet",
            f"{r}/hw/qrm_points.parquet",
            f"{r}/hw/kappa_points.parquet",
        ]
        out += [f"{r}/figures/{f}.png" for f in FIGURES]
    for targets in EXTRA_TARGETS:
        out += targets()
    return out
