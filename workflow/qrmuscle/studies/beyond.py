"""Glue for workflow/rules/beyond.smk: the default-run targets."""

from __future__ import annotations


def targets(muscles) -> list[str]:
    """The beyond-the-paper artefacts of the default run, per muscle."""
    out = []
    for m in muscles:
        r = f"results/{m}"
        out += [
            f"{r}/manifold/points.parquet",
            f"{r}/identifiability.parquet",
            f"{r}/design/sensitivity.parquet",
            f"{r}/figures/fig8_manifold.png",
            f"{r}/figures/fig9_identifiability.png",
            f"{r}/figures/fig10_design.png",
        ]
    return out

