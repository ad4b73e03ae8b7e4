"""Compare two results/ trees: every Parquet table's data (NaN-aware, exact, provenance
metadata ignored) and every PNG's pixels (text chunks, which carry provenance, ignored); the
manifest by its paths and rules (its file hashes include provenance).

    python tools/compare_results.py OLD/results NEW/results [--allow-new-columns]

Prints one line per difference and a summary; exit status 1 if any table or figure differs
or is missing on one side.  Used for refactors that must not change behaviour (issue 22).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq


# The manifest's columns that hash each artefact's file bytes, provenance included (the source
# digest, the dirty flag): a change of code or commit alone changes them, so they are provenance;
# the files' data is compared file by file.  Its paths and rules are compared.
MANIFEST_FILE_HASHES = ["sha256", "bytes"]


def _table(path: Path) -> pd.DataFrame:
    return pq.read_table(path).replace_schema_metadata(None).to_pandas()


def _pixels(path: Path) -> np.ndarray:
    from PIL import Image

    with Image.open(path) as im:
        return np.asarray(im.convert("RGBA"))


def compare(old: Path, new: Path, allow_new_columns: bool = False) -> list[str]:
    diffs = []
    rel = lambda root: {p.relative_to(root) for p in root.rglob("*")  # noqa: E731
                        if p.suffix in (".parquet", ".png") and "benchmarks" not in p.parts}
    a, b = rel(old), rel(new)
    for p in sorted(a - b):
        diffs.append(f"missing in new: {p}")
    for p in sorted(b - a):
        diffs.append(f"only in new: {p}")
    for p in sorted(a & b):
        if p.suffix == ".parquet":
            x, y = _table(old / p), _table(new / p)
            if p.name == "manifest.parquet":  # its sha256 and bytes hash each artefact's whole
                x, y = (d.drop(columns=MANIFEST_FILE_HASHES) for d in (x, y))  # file: provenance
            if allow_new_columns:
                y = y[[c for c in y.columns if c in x.columns]]
            try:
                pd.testing.assert_frame_equal(x, y, check_exact=True)
            except AssertionError as e:
                diffs.append(f"table differs: {p}: {str(e).splitlines()[0:3]}")
        else:
            x, y = _pixels(old / p), _pixels(new / p)
            if x.shape != y.shape or not np.array_equal(x, y):
                n = int(np.any(x != y, axis=-1).sum()) if x.shape == y.shape else -1
                diffs.append(f"figure differs: {p} ({n} pixels)")
    return diffs


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old", type=Path)
    ap.add_argument("new", type=Path)
    ap.add_argument("--allow-new-columns", action="store_true")
    args = ap.parse_args(argv)
    diffs = compare(args.old, args.new, args.allow_new_columns)
    for d in diffs:
        print(d)
    n = len({p for p in args.old.rglob("*") if p.suffix in (".parquet", ".png")})
    print(f"{len(diffs)} differences over {n} artefacts")
    return 1 if diffs else 0


if __name__ == "__main__":
    sys.exit(main())
