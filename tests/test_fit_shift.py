"""tools/fit_shift.py: a fit's shift in standard errors of the report seeds' mean."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

REPO = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("fit_shift", REPO / "tools" / "fit_shift.py")
fit_shift = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(fit_shift)


def _tree(root, D_pooled, D_seeds):
    m = root / "m1"
    (m / "hw").mkdir(parents=True)
    pd.DataFrame([{"dataset": d, "D_PDE_max_N_s_m": D_pooled, "R_PDE": 0.2, "r_squared": 0.9}
                  for d in fit_shift.DATASETS]).to_parquet(m / "fits.parquet")
    pd.DataFrame([{"dataset": d, "seed": i, "D_PDE_max_N_s_m": x, "R_PDE": 0.2 + 0.01 * i}
                  for d in fit_shift.DATASETS for i, x in enumerate(D_seeds)]
                 ).to_parquet(m / "hw" / "seed_fits.parquet")


def test_shift_is_in_standard_errors_of_the_seed_mean(tmp_path):
    _tree(tmp_path / "old", 100.0, [90.0, 110.0])
    _tree(tmp_path / "new", 105.0, [90.0, 110.0, 95.0, 105.0])
    (tmp_path / "new" / "only_new").mkdir()  # a muscle without fits: not a row
    rows = fit_shift.fit_shift_rows(tmp_path / "old", tmp_path / "new")
    assert [r["dataset"] for r in rows] == list(fit_shift.DATASETS)
    se = np.std([90.0, 110.0, 95.0, 105.0], ddof=1) / 2.0
    assert rows[0]["D_shift_se"] == pytest.approx(5.0 / se)
    assert rows[0]["R_shift_se"] == 0.0
    assert "| m1 | hw_qrf | 100 / 105 | +1.10 |" in fit_shift.markdown(rows)  # 5 / 4.56
