"""How far a change moved the hardware fits, in the fits' own noise: for every muscle in both
results/ trees, the pooled hw_qrf and hw_qrm fits (``fits.parquet``) of OLD and NEW, and the
shift of D_PDE,max and R_PDE in standard errors of the report seeds' mean (the spread of the
per-seed fits of NEW, ``hw/seed_fits.parquet``, over sqrt(n_seeds)).  A shift well inside 1 is
what a change that keeps the conclusions looks like; a change of the noise realisation alone
moves a fit by about 1.

    python tools/fit_shift.py OLD/results NEW/results

Prints a markdown table (docs/performance.md quotes one, dated).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd

DATASETS = ("hw_qrf", "hw_qrm")


def fit_shift_rows(old: Path, new: Path) -> list[dict]:
    """One row per (muscle, dataset) present in both trees, muscles sorted by name."""
    rows = []
    for d in sorted(p.parent.name for p in Path(new).glob("*/fits.parquet")):
        if not (Path(old) / d / "fits.parquet").exists():
            continue
        a = pd.read_parquet(Path(old) / d / "fits.parquet").set_index("dataset")
        b = pd.read_parquet(Path(new) / d / "fits.parquet").set_index("dataset")
        seeds = pd.read_parquet(Path(new) / d / "hw" / "seed_fits.parquet")
        for ds in DATASETS:
            s = seeds[seeds["dataset"] == ds]
            row = {"muscle": d, "dataset": ds}
            for col, name in (("D_PDE_max_N_s_m", "D"), ("R_PDE", "R")):
                se = s[col].std(ddof=1) / np.sqrt(len(s))
                row[f"{name}_old"], row[f"{name}_new"] = a.loc[ds, col], b.loc[ds, col]
                row[f"{name}_shift_se"] = (b.loc[ds, col] - a.loc[ds, col]) / se
            row["r2_old"], row["r2_new"] = a.loc[ds, "r_squared"], b.loc[ds, "r_squared"]
            rows.append(row)
    return rows


def markdown(rows: list[dict]) -> str:
    head = ("| muscle | fit | D_PDE,max old / new | shift (SE) | R_PDE old / new | shift (SE) "
            "| R² old / new |")
    out = [head, "| --- | --- | --- | ---: | --- | ---: | --- |"]
    for r in rows:
        out.append(f"| {r['muscle']} | {r['dataset']} | {r['D_old']:.4g} / {r['D_new']:.4g} | "
                   f"{r['D_shift_se']:+.2f} | {r['R_old']:.3g} / {r['R_new']:.3g} | "
                   f"{r['R_shift_se']:+.2f} | {r['r2_old']:.3f} / {r['r2_new']:.3f} |")
    return "\n".join(out)


if __name__ == "__main__":
    print(markdown(fit_shift_rows(Path(sys.argv[1]), Path(sys.argv[2]))))
