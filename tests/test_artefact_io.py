"""Artefact I/O (qrmuscle.io.artefacts): the package versions in every provenance document, the
Parquet encoding of the columns."""

from importlib import metadata

import numpy as np
import pyarrow.parquet as pq

from qrmuscle.io import artefacts


def test_package_versions_are_the_installed_ones_and_a_fresh_dict():
    """Looked up once per process, returned as a new dict each call (a caller that edits its
    provenance document cannot change the next one's)."""
    a = artefacts.package_versions()
    assert set(a) == set(artefacts.PACKAGES)
    for name, version in a.items():
        assert version == metadata.version(name)
    a["numpy"] = "edited"
    assert artefacts.package_versions()["numpy"] == metadata.version("numpy")
    assert artefacts.package_versions(("no-such-package-qrm",)) == {"no-such-package-qrm": None}


def test_parquet_dictionary_only_where_it_pays(tmp_path):
    """A column with few distinct values is dictionary encoded; one of 200 000 distinct doubles
    falls back to plain encoding once its dictionary page reaches DICTIONARY_PAGE_BYTES (not at
    Arrow's 1 MiB); both read back bit for bit."""
    rng = np.random.default_rng(1)
    n = 200_000
    cols = {"run_id": np.repeat(np.arange(50), n // 50), "signal": rng.standard_normal(n)}
    path = tmp_path / "t.parquet"
    artefacts.write_parquet(path, cols, {"test": True})
    back = artefacts.read_parquet(path)
    for c, v in cols.items():
        np.testing.assert_array_equal(back[c].to_numpy(), v)
    meta = pq.ParquetFile(path).metadata.row_group(0)
    run_id, signal = meta.column(0), meta.column(1)
    assert run_id.has_dictionary_page and run_id.total_compressed_size < 2000
    dict_bytes = signal.data_page_offset - signal.dictionary_page_offset
    assert 0 < dict_bytes <= artefacts.DICTIONARY_PAGE_BYTES + 1024
    assert "PLAIN" in signal.encodings


def test_parquet_refuses_infinite_values_and_keeps_nan(tmp_path):
    """NaN is a missing value and is written; +-inf in a real or complex column is refused
    with the path and the column named, and nothing is left behind."""
    import pytest

    ok = tmp_path / "ok.parquet"
    artefacts.write_parquet(ok, {"x": np.array([1.0, np.nan, 3.0])}, {"test": True})
    assert np.isnan(artefacts.read_parquet(ok)["x"][1])
    for bad in (np.array([1.0, -np.inf]), np.array([1.0, np.nan, np.inf], dtype=np.float32),
                np.array([1 + 1j, complex(np.inf, 0.0)])):
        path = tmp_path / "bad.parquet"
        with pytest.raises(ValueError, match=r"bad\.parquet: column x has infinite values"):
            artefacts.write_parquet(path, {"x": bad}, {"test": True})
        assert not path.exists() and not list(tmp_path.glob(".bad*"))


def test_a_killed_writers_part_file_is_taken_over_by_the_next_write(tmp_path):
    """A job killed while writing (SIGKILL) leaves ``.<name>.part``; the rerun's write uses the
    same name, so the artefact is complete and nothing half-written is left (the resume of
    tests/test_trust.py), for Parquet and PNG alike; the artefact has the umask's mode, not the
    stale file's."""
    import os

    from matplotlib.figure import Figure

    path = tmp_path / "rec.parquet"
    stale = tmp_path / ".rec.parquet.part"
    stale.write_bytes(b"PAR1 half a file")
    stale.chmod(0o600)
    artefacts.write_parquet(path, {"x": np.arange(3.0)}, {"test": True})
    np.testing.assert_array_equal(artefacts.read_parquet(path)["x"], [0.0, 1.0, 2.0])
    umask = os.umask(0)
    os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask
    png = tmp_path / "fig.png"
    (tmp_path / ".fig.png.part").write_bytes(b"\x89PNG half")
    artefacts.write_png(Figure(figsize=(1, 1)), png, {"test": True})
    assert png.read_bytes().startswith(b"\x89PNG\r\n\x1a\n")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fig.png", "rec.parquet"]
