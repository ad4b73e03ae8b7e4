"""External data (docs/external_data.md): the input contract, its errors, the extraction's
known answers on synthetic input, and one Snakemake run on a working directory's data."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
import yaml

from pipeline_helpers import REPO, make_workdir, planned_jobs, snakemake
from qrmuscle.analysis import extract_trajectories
from qrmuscle.analysis.datasets import analyse
from qrmuscle.data.external import ExternalDataError, load_all, load_dataset
from qrmuscle.physics.theory import G_M_S2, spring_mass_vmax_m_s

CFG = yaml.safe_load((REPO / "config" / "config.yaml").read_text())
EXTRACT = CFG["extract"]
FIT = CFG["fit"]
FIT_COLUMNS = ["dataset", "D_PDE_max_N_s_m", "R_PDE", "D_stderr", "R_stderr", "r_squared",
               "n_points"]


def _analyse(ds, kappa_targets=(0.25, 0.75)):
    return analyse(ds, EXTRACT, CFG["qrf"]["t_eval_s"], list(kappa_targets), 1e-4, FIT)


def write_dataset(root: Path, name: str, meta: dict, files: dict) -> Path:
    """A dataset folder: dataset.yaml from ``meta`` and each {file name: text}."""
    folder = root / name
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "dataset.yaml").write_text(yaml.safe_dump(meta, sort_keys=False))
    for fname, text in files.items():
        (folder / fname).write_text(text)
    return folder


def table_text(columns: dict, delimiter: str, fmt="{:.17g}") -> str:
    names = list(columns)
    rows = zip(*(columns[n] for n in names))
    lines = [delimiter.join(names)] + [delimiter.join(fmt.format(x) for x in r) for r in rows]
    return "\n".join(lines) + "\n"


# --- fv_trajectories: a parabola in time with a known vertex -----------------------------------

T0_S, A_M_S, B_M_S3 = 0.0123, 0.3, 400.0  # v(t) = -A + B (t - T0)^2, v_max = -A at T0


def fv_signals(scale):
    t = np.round(np.arange(0.0, 0.05, 0.001), 9)
    v = -scale * A_M_S + B_M_S3 * (t - T0_S) ** 2
    F = 2.0 + 10.0 * t + 30.0 * t**2  # quadratic: the vertex force is exact too
    return t, v, F


def fv_dataset(root, sign="shortening_negative", with_time=True, name="fv_synth",
               masses=(0.1, 0.2, 0.3)):
    files, runs = {}, []
    for i, m in enumerate(masses):
        t, v, F = fv_signals(1.0 + i)
        cols = {"t": t} if with_time else {}
        cols["vel"] = -v if sign == "shortening_positive" else v
        cols["force"] = F
        files[f"r{i}.tsv"] = table_text(cols, "\t")
        runs.append({"file": f"r{i}.tsv", "mass_kg": m})
    columns = {"velocity_m_s": "vel", "force_N": "force"}
    if with_time:
        columns = {"time_s": "t", **columns}
    meta = {"description": "synthetic parabolas", "source": "tests/test_external.py",
            "kind": "fv_trajectories", "F_max_N": 10.0, "velocity_sign": sign,
            "delimiter": "\t", "columns": columns, "runs": runs, "k_SE_N_m": 2000.0}
    return write_dataset(root, name, meta, files)


@pytest.mark.parametrize("sign", ["shortening_negative", "shortening_positive"])
@pytest.mark.parametrize("with_time", [True, False])
def test_fv_trajectories_recover_the_vertex(tmp_path, sign, with_time):
    ds = load_dataset(fv_dataset(tmp_path, sign, with_time))
    assert ds.kind == "fv_trajectories" and ds.protocol == "qrm" and not ds.has_kappa
    for run in ds.runs:  # the pipeline's convention whatever the file's: shortening negative
        assert run.data["velocity_m_s"].min() < 0
    out = _analyse(ds)
    pts = out["points"].sort_values("mass_kg")
    scale = np.array([1.0, 2.0, 3.0])
    np.testing.assert_allclose(pts["v_max_m_s"], -scale * A_M_S, rtol=1e-12)
    F_T0 = 2.0 + 10.0 * T0_S + 30.0 * T0_S**2
    np.testing.assert_allclose(pts["force_at_vmax_N"], F_T0, rtol=1e-12)
    if with_time:
        np.testing.assert_allclose(pts["t_vmax_s"], T0_S, rtol=1e-9)
    else:
        assert "t_vmax_s" not in pts
    np.testing.assert_allclose(pts["weight_N"], pts["mass_kg"] * G_M_S2, rtol=1e-15)
    np.testing.assert_allclose(  # Eq. A11 with F_s0 = F_max_N
        pts["v_spring_mass_m_s"], -(10.0 - pts["mass_kg"] * G_M_S2)
        / np.sqrt(2000.0 * pts["mass_kg"]), rtol=1e-12)
    assert list(out["fits"]["dataset"]) == ["fv_synth", "fv_synth_Ffree"]
    assert set(FIT_COLUMNS) <= set(out["fits"].columns)


def test_parabola_vertex_on_a_nonuniform_grid():
    x = np.array([0.0, 0.7, 1.0, 1.9, 3.0])
    y = 2.0 * (x - 1.234) ** 2 - 5.0
    xs, ys = extract_trajectories.parabola_vertex(x, y, int(np.argmin(y)))
    assert xs == pytest.approx(1.234, rel=1e-12) and ys == pytest.approx(-5.0, rel=1e-12)


def test_fit_recovers_hyperbola_parameters_from_exact_points(tmp_path):
    """QR_F trajectories with constant (v, F) on a known Eq. 7 hyperbola: the fit returns it."""
    from qrmuscle.physics.theory import hyperbola_velocity_m_s

    F_max, D, R = 12.0, 300.0, 0.2
    forces = np.array([1.0, 3.0, 5.0, 7.0, 9.0, 11.0])
    t = np.round(np.arange(0.0, 0.8, 0.01), 9)
    files, runs = {}, []
    for i, F in enumerate(forces):
        v = float(hyperbola_velocity_m_s(F, F_max, D, R, 0.0))  # Eq. 7
        files[f"f{i}.csv"] = table_text(
            {"time": t, "v": np.full(t.size, v), "F": np.full(t.size, F)}, ",")
        runs.append({"file": f"f{i}.csv", "F_ext_N": float(F)})
    meta = {"description": "points on a hyperbola", "source": "test", "kind": "fv_trajectories",
            "F_max_N": F_max, "velocity_sign": "shortening_negative",
            "columns": {"time_s": "time", "velocity_m_s": "v", "force_N": "F"}, "runs": runs}
    ds = load_dataset(write_dataset(tmp_path, "qrf_exact", meta, files))
    assert ds.protocol == "qrf"
    out = _analyse(ds)
    fit = out["fits"].set_index("dataset").loc["qrf_exact"]
    assert fit["D_PDE_max_N_s_m"] == pytest.approx(D, rel=1e-6)
    assert fit["R_PDE"] == pytest.approx(R, rel=1e-6)
    assert fit["r_squared"] == pytest.approx(1.0, abs=1e-10)
    free = out["fits"].set_index("dataset").loc["qrf_exact_Ffree"]
    assert free["F_max_N"] == pytest.approx(F_max, rel=1e-6)


# --- recordings: cubic positions, which the Savitzky-Golay filter differentiates exactly ------

TV0_S, V1_M_S = 0.020, -0.05  # v2 = -a + b (t - TV0)^2, v1 constant
A_REC = (0.3, 0.26, 0.22)  # a per run (no kappa crossing falls on a sample)


def recording_columns(a, b=500.0, t_end=0.3):
    t = np.round(np.arange(-0.05, t_end + 1e-9, 0.001), 9)
    y2 = 0.15 - a * t + b / 3.0 * ((t - TV0_S) ** 3 + TV0_S**3)  # dy2/dt = -a + b (t - TV0)^2
    y1 = 0.10 + V1_M_S * t
    F = 5.0 + 20.0 * t
    return t, y1, y2, F


def rec_dataset(root, sign="shortening_negative", with_y1=True, name="rec_synth"):
    files, runs = {}, []
    for i, (a, m) in enumerate(zip(A_REC, (0.1, 0.2, 0.3))):
        t, y1, y2, F = recording_columns(a)
        s = -1.0 if sign == "shortening_positive" else 1.0
        cols = {"time": t, "carriage": s * y2, "loadcell": F}
        if with_y1:
            cols["motor"] = s * y1
        files[f"run{i}.csv"] = table_text(cols, ",")
        runs.append({"file": f"run{i}.csv", "mass_kg": m})
    columns = {"time_s": "time", "y2_m": "carriage", "force_N": "loadcell"}
    if with_y1:
        columns["y1_m"] = "motor"
    meta = {"description": "synthetic cubic recordings", "source": "test", "kind": "recordings",
            "F_max_N": 10.0, "velocity_sign": sign, "columns": columns, "runs": runs}
    return write_dataset(root, name, meta, files)


@pytest.mark.parametrize("sign", ["shortening_negative", "shortening_positive"])
def test_recordings_recover_vmax_force_and_kappa(tmp_path, sign):
    ds = load_dataset(rec_dataset(tmp_path, sign))
    assert ds.kind == "recordings" and ds.has_kappa
    out = _analyse(ds)
    pts = out["points"].sort_values("mass_kg")
    a = np.array(A_REC)
    np.testing.assert_allclose(pts["v_max_m_s"], -a, rtol=1e-9)
    np.testing.assert_allclose(pts["t_vmax_s"], TV0_S, atol=1e-12)
    np.testing.assert_allclose(pts["force_at_vmax_N"], 5.0 + 20.0 * TV0_S, rtol=1e-9)
    np.testing.assert_allclose(pts["kappa_at_vmax"], 1.0 - V1_M_S / -a, rtol=1e-9)  # Eq. 3
    kap = out["kappa_points"]
    assert set(kap.columns) >= {"file", "mass_kg", "kappa_target", "time_s", "force_N",
                                "velocity_m_s"}
    # kappa_v = c where (1 - c) v2 = v1: v2 = v1 / (1 - c), t = TV0 +- sqrt((a + v2) / b);
    # reported only between two samples after release (t > 1 ms)
    n_expected = 0
    for file, aa in zip(("run0.csv", "run1.csv", "run2.csv"), A_REC):
        for c in (0.25, 0.75):
            v2 = V1_M_S / (1.0 - c)
            r = np.sqrt((aa + v2) / 500.0)
            expected = [t for t in (TV0_S - r, TV0_S + r) if t > 0.001]
            g = kap[(kap["file"] == file) & (kap["kappa_target"] == c)]
            np.testing.assert_allclose(g["time_s"].to_numpy(), expected, atol=2e-5)
            # linear interpolation of a parabola sampled at 1 ms: error <= b dt^2/4 = 1.25e-4
            np.testing.assert_allclose(g["velocity_m_s"].to_numpy(), v2, atol=1.3e-4)
            n_expected += len(expected)
    assert len(kap) == n_expected == 10
    traj = out["kappa_trajectories"]  # kappa_v(t) = 1 - v1 / v2 (Eq. 3), exact for cubics
    assert traj["time_s"].min() >= 0
    v2 = -np.array([dict(zip(("run0.csv", "run1.csv", "run2.csv"), A_REC))[f]
                    for f in traj["file"]]) + 500.0 * (traj["time_s"] - TV0_S) ** 2
    defined = traj["kappa_v"].notna().to_numpy()
    np.testing.assert_array_equal(defined, (traj["time_s"] > 0) & (np.abs(v2) >= 1e-4))
    np.testing.assert_allclose(traj["kappa_v"][defined], (1.0 - V1_M_S / v2)[defined],
                               rtol=1e-7)


def test_recordings_without_y1_have_no_kappa(tmp_path):
    ds = load_dataset(rec_dataset(tmp_path, with_y1=False))
    assert not ds.has_kappa
    out = _analyse(ds)
    assert out["kappa_points"] is None and out["kappa_trajectories"] is None
    assert "kappa_at_vmax" not in out["points"]
    np.testing.assert_allclose(out["points"]["v_max_m_s"].sort_values(), [-0.3, -0.26, -0.22],
                               rtol=1e-9)


def test_qrf_recordings_read_the_velocity_at_t_eval(tmp_path):
    files, runs = {}, []
    t = np.round(np.arange(-0.1, 0.6 + 1e-9, 0.001), 9)
    for i, F_ext in enumerate([2.0, 4.0, 6.0]):
        k = 0.1 * (i + 1)
        y2 = 0.15 - k * t - 0.1 * t**2  # v2(0.5) = -k - 0.1
        files[f"q{i}.csv"] = table_text({"t": t, "y2": y2, "F": F_ext + 0.0 * t}, ",")
        runs.append({"file": f"q{i}.csv", "F_ext_N": F_ext})
    meta = {"description": "isotonic", "source": "test", "kind": "recordings", "F_max_N": 8.0,
            "columns": {"time_s": "t", "y2_m": "y2", "force_N": "F"}, "runs": runs}
    ds = load_dataset(write_dataset(tmp_path, "qrf_rec", meta, files))
    pts = _analyse(ds)["points"].sort_values("F_ext_N")
    np.testing.assert_allclose(pts["velocity_m_s"], [-0.2, -0.3, -0.4], rtol=1e-9)
    np.testing.assert_allclose(pts["force_N"], [2.0, 4.0, 6.0], rtol=1e-12)


# --- every error of the contract names dataset, file, column (or key) and row ---------------


def _replace_line(folder, file, row, text):
    p = folder / file
    lines = p.read_text().splitlines()
    lines[row] = text  # row 1 = the first data row (line 2)
    p.write_text("\n".join(lines) + "\n")


def _edit_meta(folder, fn):
    p = folder / "dataset.yaml"
    meta = yaml.safe_load(p.read_text())
    fn(meta)
    p.write_text(yaml.safe_dump(meta, sort_keys=False))


ERRORS = {
    "missing column": (
        lambda f: _replace_line(f, "r1.tsv", 0, "t\tvel\tforces"),
        "r1.tsv", "'force' (force_N)", None, "missing"),
    "non-numeric value": (
        lambda f: _replace_line(f, "r0.tsv", 3, "0.002\tfast\t2.0"),
        "r0.tsv", "'vel' (velocity_m_s)", 3, "value 'fast' is not a finite number"),
    "NaN value": (
        lambda f: _replace_line(f, "r2.tsv", 5, "0.004\t-0.2\tnan"),
        "r2.tsv", "'force' (force_N)", 5, "value 'nan' is not a finite number"),
    "empty value": (
        lambda f: _replace_line(f, "r0.tsv", 2, "0.001\t\t2.0"),
        "r0.tsv", "'vel' (velocity_m_s)", 2, "is empty"),
    "time not increasing": (
        lambda f: _replace_line(f, "r1.tsv", 7, "0.005\t-0.1\t2.0"),
        "r1.tsv", "'t' (time_s)", 7, "strictly increasing"),
    "run file missing": (
        lambda f: _edit_meta(f, lambda m: m["runs"][1].update(file="r9.tsv")),
        "r9.tsv", None, None, "does not exist"),
    "mass zero": (
        lambda f: _edit_meta(f, lambda m: m["runs"][2].update(mass_kg=0.0)),
        "dataset.yaml", "'runs[2].mass_kg'", None,
        "mass_kg = 0.0 must be > 0 (run of file 'r2.tsv')"),
    "mass negative": (
        lambda f: _edit_meta(f, lambda m: m["runs"][0].update(mass_kg=-0.2)),
        "dataset.yaml", "'runs[0].mass_kg'", None, "must be > 0"),
    "weight above F_max": (
        lambda f: _edit_meta(f, lambda m: m["runs"][0].update(mass_kg=1.2)),
        "dataset.yaml", "'runs[0].mass_kg'", None, "must be below F_max_N / g"),
    "unknown kind": (
        lambda f: _edit_meta(f, lambda m: m.update(kind="points")),
        "dataset.yaml", "'kind'", None,
        "unknown kind 'points' (one of: fv_trajectories, recordings, lever)"),
    "unknown velocity_sign": (
        lambda f: _edit_meta(f, lambda m: m.update(velocity_sign="positive")),
        "dataset.yaml", "'velocity_sign'", None, "unknown velocity_sign 'positive'"),
    "unknown key": (
        lambda f: _edit_meta(f, lambda m: m.update(F_max=3.0)),
        "dataset.yaml", "'F_max'", None, "unknown key(s) 'F_max'"),
    "missing F_max_N": (
        lambda f: _edit_meta(f, lambda m: m.pop("F_max_N")),
        "dataset.yaml", "'F_max_N'", None, "required key 'F_max_N' is missing"),
    "both loads": (
        lambda f: _edit_meta(f, lambda m: m["runs"][1].update(F_ext_N=2.0)),
        "dataset.yaml", "'runs[1]'", None, "exactly one of mass_kg (QR_M) or F_ext_N (QR_F)"),
}


@pytest.mark.parametrize("case", list(ERRORS))
def test_bad_dataset_error_names_dataset_file_column_row(tmp_path, case):
    edit, file, column, row, what = ERRORS[case]
    folder = fv_dataset(tmp_path, name="bad_one")
    edit(folder)
    with pytest.raises(ExternalDataError) as info:
        load_dataset(folder)
    e, msg = info.value, str(info.value)
    assert e.dataset == "bad_one" and msg.startswith("dataset 'bad_one', ")
    assert e.file == file and f"file '{file}'" in msg
    assert e.column == column
    if column is not None:
        assert column in msg
    assert e.row == row
    if row is not None:
        assert f"row {row} (line {row + 1})" in msg
    assert what in msg, msg


def test_extraction_errors_name_dataset_and_file(tmp_path):
    folder = rec_dataset(tmp_path, name="short_rec")
    lines = (folder / "run1.csv").read_text().splitlines()
    (folder / "run1.csv").write_text("\n".join(lines[:1] + lines[48:54]) + "\n")  # 6 samples
    ds = load_dataset(folder)
    with pytest.raises(ExternalDataError, match=r"^dataset 'short_rec', file run_id=run1\.csv: "
                       r"recording of 6 samples is shorter than the filter \(11\)"):
        _analyse(ds)
    folder = fv_dataset(tmp_path, name="no_shortening")
    p = folder / "r2.tsv"
    text = p.read_text().splitlines()
    rows = [r.split("\t") for r in text[1:]]
    p.write_text("\n".join(text[:1] + [f"{a}\t{abs(float(b)) + 0.01}\t{c}" for a, b, c in rows]))
    with pytest.raises(ExternalDataError, match=r"^dataset 'no_shortening', file 'r2\.tsv': no "
                       r"shortening"):
        _analyse(load_dataset(folder))


def test_wrong_delimiter_is_named(tmp_path):
    folder = fv_dataset(tmp_path)
    _edit_meta(folder, lambda m: m.update(delimiter=","))
    with pytest.raises(ExternalDataError, match=r"header with delimiter ','"):
        load_dataset(folder)


def test_load_all_reports_every_bad_dataset_and_ignores_folders_without_yaml(tmp_path):
    fv_dataset(tmp_path, name="good")
    for name in ("bad_a", "bad_b"):
        _edit_meta(fv_dataset(tmp_path, name=name), lambda m: m.update(kind="nope"))
    (tmp_path / "notes").mkdir()
    with pytest.raises(ExternalDataError) as info:
        load_all(tmp_path)
    msg = str(info.value)
    assert "dataset 'bad_a'" in msg and "dataset 'bad_b'" in msg and "'good'" not in msg
    shutil.rmtree(tmp_path / "bad_a")
    shutil.rmtree(tmp_path / "bad_b")
    assert list(load_all(tmp_path)) == ["good"]


def _same(x, y, where="datasets"):
    """Deep equality of loaded datasets: dataclass fields, containers, tables (values and
    dtypes), arrays (NaN where NaN), scalars of the same type."""
    import dataclasses

    import pandas as pd

    if isinstance(x, (pd.DataFrame, pd.Series)):
        assert type(x) is type(y) and x.equals(y), where
        if isinstance(x, pd.DataFrame):
            assert list(x.dtypes) == list(y.dtypes), where
    elif isinstance(x, np.ndarray):
        assert x.dtype == y.dtype and np.array_equal(x, y, equal_nan=x.dtype.kind == "f"), where
    elif dataclasses.is_dataclass(x):
        assert type(x) is type(y), where
        for f in dataclasses.fields(x):
            _same(getattr(x, f.name), getattr(y, f.name), f"{where}.{f.name}")
    elif isinstance(x, dict):
        assert list(x) == list(y), where
        for k in x:
            _same(x[k], y[k], f"{where}[{k!r}]")
    elif isinstance(x, (list, tuple)):
        assert type(x) is type(y) and len(x) == len(y), where
        for i, (a, b) in enumerate(zip(x, y)):
            _same(a, b, f"{where}[{i}]")
    elif isinstance(x, float) and np.isnan(x):
        assert isinstance(y, float) and np.isnan(y), where
    else:
        assert type(x) is type(y) and x == y, (where, x, y)


def test_the_parse_cache_gives_the_validated_datasets_and_follows_every_file(tmp_path,
                                                                            monkeypatch):
    """load_all(cache_dir=...) (the workflow's parse): a second call reads the cache, and
    gives what validation gives; an edited run file is validated again (a bad value refused
    as without the cache, nothing cached for it), a damaged cache is rebuilt."""
    root, cache = tmp_path / "ext", tmp_path / "cache"
    fv_dataset(root, name="good")
    rec_dataset(root, name="rec")
    shutil.copytree(REPO / "data" / "external" / "reuvers2025_GMs1", root / "reuvers2025_GMs1")
    fresh = load_all(root)
    first = load_all(root, cache_dir=cache)
    (kept,) = cache.glob("external-*.pickle")
    _same(fresh, first)
    import qrmuscle.data.external as external

    with monkeypatch.context() as m:  # read back: no file is read or validated again
        m.setattr(external, "load_dataset", lambda folder: pytest.fail(f"{folder} re-read"))
        _same(fresh, load_all(root, cache_dir=cache))
    assert list(cache.glob("external-*.pickle")) == [kept]
    run_file = sorted((root / "rec").glob("*.csv"))[0]
    text = run_file.read_text()
    _replace_line(root / "rec", run_file.name, 2, "0.001,nan,1.0,0.0")
    with pytest.raises(ExternalDataError, match="dataset 'rec'"):
        load_all(root, cache_dir=cache)
    assert list(cache.glob("external-*.pickle")) == [kept]  # the bad state is not cached
    run_file.write_text(text)
    kept.write_bytes(b"not a pickle")
    _same(fresh, load_all(root, cache_dir=cache))
    assert kept.read_bytes()[:1] == b"\x80"  # rebuilt: a pickle again


# --- the shipped examples -------------------------------------------------------------------


def test_shipped_examples_are_small_valid_and_cover_both_kinds():
    root = REPO / "data" / "external"
    published = {p.parent for p in root.glob("*/LICENSE")}  # copies of published data
    total = sum(p.stat().st_size for p in root.rglob("*")
                if p.is_file() and p.parent not in published)
    assert total < 1_000_000  # the synthetic examples stay small
    for folder in published:  # each copy carries its licence and gzip-compressed trials
        assert "MIT" in (folder / "LICENSE").read_text()
        assert all(p.suffix == ".gz" for p in folder.iterdir()
                   if p.name not in ("LICENSE", "README.md", "dataset.yaml"))
    ds = load_all(root)
    assert {"example_rig_qrm", "example_model_fv"} <= set(ds)
    assert ds["example_rig_qrm"].kind == "recordings" and ds["example_rig_qrm"].has_kappa
    fv = ds["example_model_fv"]
    assert fv.kind == "fv_trajectories" and fv.velocity_sign == "shortening_positive"
    assert fv.delimiter == "\t"
    for name in ds:
        assert (root / name / "README.md").is_file()


def test_model_example_points_obey_the_model_identity():
    """At v_max of the model's QR_M the acceleration is zero, so F = m g (Eq. 15); the
    example's 1 ms samples give it to 0.1 %, and v_max lies just beyond the kappa_v = 1
    spring-mass value of Eq. A11 (the paper's Fig. 7: very similar)."""
    ds = load_dataset(REPO / "data" / "external" / "example_model_fv")
    pts = _analyse(ds)["points"]
    np.testing.assert_allclose(pts["force_at_vmax_N"], pts["mass_kg"] * G_M_S2, rtol=1e-3)
    vsm = spring_mass_vmax_m_s(ds.F_max_N, ds.k_SE_N_m, pts["mass_kg"].to_numpy())
    ratio = pts["v_max_m_s"].to_numpy() / vsm
    assert np.all((ratio > 1.0) & (ratio < 1.05)), ratio


# --- Snakemake: discovery relative to the working directory, parse-time validation ----------


def test_snakemake_analyses_the_working_directorys_datasets(tmp_path):
    wd = make_workdir(tmp_path / "wd")
    fv_dataset(wd / "data" / "external", name="synth_fv")
    rec_dataset(wd / "data" / "external", with_y1=True, name="synth_rec")
    dry = snakemake(wd, "-n", "-j1")
    jobs = planned_jobs(dry.stdout + dry.stderr)
    assert jobs.get("external_analysis") == 1 and jobs.get("external_analysis_kappa") == 1
    targets = [f"results/external/synth_fv/{f}" for f in ("points.parquet", "fits.parquet",
                                                          "fv.png")]
    targets += [f"results/external/synth_rec/{f}" for f in ("points.parquet", "fits.parquet",
                                                            "fv.png", "kappa_points.parquet",
                                                            "kappa_trajectories.parquet")]
    snakemake(wd, "-j2", *targets)
    res = wd / "results" / "external"
    assert set(FIT_COLUMNS) <= set(pq.read_schema(res / "synth_fv" / "fits.parquet").names)
    from qrmuscle.io.artefacts import read_parquet, read_provenance

    pts = read_parquet(res / "synth_rec" / "points.parquet")
    np.testing.assert_allclose(sorted(pts["v_max_m_s"]), [-0.3, -0.26, -0.22], rtol=1e-9)
    prov = read_provenance(res / "synth_rec" / "kappa_points.parquet")
    assert prov["artefact_kind"] == "external_kappa_points"
    assert prov["inputs"]["run_000"]["path"] == "data/external/synth_rec/run0.csv"
    assert read_provenance(res / "synth_fv" / "fv.png")["rule"] == "external_analysis"
    assert not (res / "synth_fv" / "kappa_points.parquet").exists()
    kt = read_parquet(res / "synth_rec" / "kappa_trajectories.parquet")
    assert read_provenance(res / "synth_rec" / "kappa_trajectories.parquet")[
        "artefact_kind"] == "external_kappa_trajectories"
    assert kt["kappa_v"].notna().any()


def test_snakemake_refuses_a_bad_dataset_before_any_job(tmp_path):
    wd = make_workdir(tmp_path / "wd")
    folder = fv_dataset(wd / "data" / "external", name="broken")
    _replace_line(folder, "r1.tsv", 4, "0.003\t-0.25\tabc")
    r = snakemake(wd, "-j1", check=False)
    assert r.returncode != 0
    out = r.stdout + r.stderr
    assert ("dataset 'broken', file 'r1.tsv', column 'force' (force_N), row 4 (line 5): "
            "value 'abc' is not a finite number") in out, out[-3000:]
    assert not (wd / "results").exists()
