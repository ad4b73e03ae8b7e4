"""Lever input (issue 32): every valid trial read, lab slips refused at parse time.

A trace that looks unlike its stated protocol is analysed as stated and carries
``protocol_check``; only what is certainly not the protocol is refused.  A fast step-ramp (a
3.3 mm step, then 3.8 mm of shortening in 40 ms, the length then held) is read, and its
force-velocity window lies on its ramp.  The three lab slips (mm under a column declared in m,
an inverted force channel, a single absurd sample) are refused naming the dataset, the file,
the column and the likely cause."""

from __future__ import annotations

import gzip
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from qrmuscle.analysis import lever as lf
from qrmuscle.data.external import ExternalDataError, load_dataset
from qrmuscle.protocols import lever as lm

REPO = Path(__file__).resolve().parents[1]
GMS1 = REPO / "data" / "external" / "reuvers2025_GMs1"
QR, SR = "GMs1_QR01_OR.csv.gz", "GMs1_SR01_OR.csv.gz"
NAME = "rig_b7"  # a dataset name without "mm", "m", "N" or "force" in it to pass by accident


def _truth():
    meta = yaml.safe_load((GMS1 / "dataset.yaml").read_text())
    return lf.peer_theta(next(e for e in meta["reference"]
                              if e["source"] == "true parameters")["parameters"])


def _dataset(tmp_path, edits=None, protocols=None, files=(QR, SR)):
    """A copy of two GMs1 trials; ``edits`` {file: fn(DataFrame) -> DataFrame}."""
    folder = tmp_path / NAME
    folder.mkdir()
    meta = yaml.safe_load((GMS1 / "dataset.yaml").read_text())
    meta["runs"] = [{"file": f, "protocol": (protocols or {}).get(f) or next(
        r["protocol"] for r in meta["runs"] if r["file"] == f)} for f in files]
    (folder / "dataset.yaml").write_text(yaml.safe_dump(meta, sort_keys=False))
    for f in files:
        shutil.copy(GMS1 / f, folder / f)
        if edits and f in edits:
            df = edits[f](pd.read_csv(folder / f))
            with gzip.open(folder / f, "wt") as fh:
                df.to_csv(fh, index=False)
    return folder


def _fast_ramp(df):
    """GMs1 SR01's time and stimulation (on 0.1 .. 0.4 s) with a new length course: held,
    a 3.3 mm step over 5 ms at 0.3 s, 3.8 mm of shortening in the next 40 ms, then held to
    the offset; the force simulated with the truth (the peer's model)."""
    t = df["time [s]"].to_numpy()
    L0 = float(df["Lmtc [m]"].iloc[0])
    step = 3.3e-3 * np.clip((t - 0.300) / 0.005, 0.0, 1.0)
    ramp = 3.8e-3 * np.clip((t - 0.305) / 0.040, 0.0, 1.0)
    L = L0 - step - ramp
    u = (df["STIM [ ]"].to_numpy() > 0.5).astype(float)
    P = lf.kernel_params(_truth(), lf.PEER_MODEL)
    inp = lm.Inputs.from_runs([L], [u], [float(t[1] - t[0])])
    F, _ = lm.simulate(P[None], lf.PEER_MODEL, inp, 0, 0, t.size - 1, substeps=lf.SUBSTEPS)
    df["Lmtc [m]"], df["Fsee [N]"] = L, F[0, : t.size]
    return df


def test_a_fast_step_ramp_is_read_and_its_plateau_lies_on_its_ramp(tmp_path):
    ds = load_dataset(_dataset(tmp_path, edits={SR: _fast_ramp}))
    run = next(r for r in ds.runs if r.file == SR)
    i, j = lf.classic_sr_window(run)
    t = run.t_s
    assert 0.305 <= t[i] and t[j - 1] <= 0.345, (t[i], t[j - 1])  # on the ramp
    v = np.polyfit(t[i:j], run.L_m[i:j], 1)[0]
    assert v == pytest.approx(-3.8e-3 / 0.040, rel=1e-6)  # the ramp's imposed velocity
    # and the ramp's end is where the lever stops: 40 ms after the step's end
    i_step = run.window[0] + int(np.argmin(np.gradient(run.L_m)[run.window[0]:run.window[1]]))
    e = lf.ramp_end(run, i_step, int(round(0.01 / run.dt_s)))
    assert t[e] == pytest.approx(0.345, abs=0.006)


def test_a_step_stated_as_a_step_ramp_is_analysed_as_stated_and_reported(tmp_path):
    """A quick release stated as a step-ramp, a step-ramp stated as a quick release and a
    quick release stated as isometric: read, each with what differs; the others clean."""
    q2, q3 = "GMs1_QR02_OR.csv.gz", "GMs1_QR03_OR.csv.gz"
    folder = _dataset(tmp_path, protocols={SR: "quick_release", QR: "step_ramp",
                                           q3: "isometric"},
                      files=(QR, SR, q2, q3, "GMs1_SR02_OR.csv.gz"))
    ds = load_dataset(folder)
    check = {r.file: r.protocol_check for r in ds.runs}
    assert "stated step_ramp" in check[QR] and "looks like a quick release" in check[QR]
    assert "stated quick_release" in check[SR] and "looks like a ramp" in check[SR]
    assert "stated isometric" in check[q3] and "mm shorter" in check[q3]
    assert check[q2] == "" and check["GMs1_SR02_OR.csv.gz"] == ""
    pred, _, _ = lf.predict(ds, _truth(), lf.PEER_MODEL, "truth")
    assert list(pred["protocol_check"]) == [check[f] for f in pred["file"]]


def test_a_step_ramp_without_a_length_change_is_refused(tmp_path):
    def hold(df):
        df["Lmtc [m]"] = float(df["Lmtc [m]"].iloc[0])
        return df
    with pytest.raises(ExternalDataError) as e:
        load_dataset(_dataset(tmp_path, edits={SR: hold}))
    msg = str(e.value)
    for part in (f"dataset '{NAME}'", f"file '{SR}'", "'Lmtc [m]' (length_m)", "no length step"):
        assert part in msg, (part, msg)


def _mm_as_m(df):
    df["Lmtc [m]"] = df["Lmtc [m]"] * 1e3  # a 44 mm MTC written in mm, the column says m
    return df


def _inverted(df):
    df["Fsee [N]"] = -df["Fsee [N]"]
    return df


def _one_absurd(df):
    df.loc[700, "Fsee [N]"] = 1e300
    return df


SLIPS = {
    "mm declared as m": (_mm_as_m, "'Lmtc [m]' (length_m)", "row 1",
                         ["lengths of 43.8 m", "mm declared as m?", "set `units:`"]),
    "inverted force": (_inverted, "'Fsee [N]' (force_N)", "row 201",
                       ["force mostly negative during stimulation", "inverted force channel"]),
    "one absurd sample": (_one_absurd, "'Fsee [N]' (force_N)", "row 701",
                          ["value 1e+300 N", "|force| <= 1e+05 N", "1 of 1020 samples",
                           "a glitch of the recorder"]),
}


@pytest.mark.parametrize("slip", sorted(SLIPS))
def test_lab_slips_are_refused_at_parse_time_naming_file_column_row_and_cause(slip, tmp_path):
    fn, column, row, cause = SLIPS[slip]
    with pytest.raises(ExternalDataError) as e:
        load_dataset(_dataset(tmp_path, edits={SR: fn}))
    msg = str(e.value)
    assert e.value.dataset == NAME and e.value.file == SR and e.value.column == column
    for part in (f"dataset '{NAME}'", f"file '{SR}'", f"column {column}", row, *cause):
        assert part in msg, (part, msg)


def test_the_magnitude_bounds_pass_a_mouse_and_a_human_muscle():
    """1 mm .. 1 m and 1e5 N hold a mouse EDL (MTC ~ 10 mm, 0.4 N) and a human
    gastrocnemius (MTC ~ 0.36 m, 1.5 kN) with a factor >= 2.5 to spare; a unit slip (x 1000)
    of either leaves them."""
    from qrmuscle.data import lever as dl

    for L_m, F_N in ((0.010, 0.4), (0.36, 1500.0)):
        assert dl.L_MTC_MIN_M * 2.5 <= L_m <= dl.L_MTC_MAX_M / 2.5
        assert F_N * 2.5 <= dl.F_ABS_MAX_N
        assert not (dl.L_MTC_MIN_M <= L_m * 1e3 <= dl.L_MTC_MAX_M) or \
            not (dl.L_MTC_MIN_M <= L_m * 1e-3 <= dl.L_MTC_MAX_M)


def test_rat_2_ships_with_rat_1s_settings_its_licence_and_source_file_names():
    """Rat 2's dataset.yaml is rat 1's with only the files, the description, the source and
    the references changed; every trial of its folder is a run under the source's file name."""
    import json

    rat1, rat2 = (REPO / "data" / "external" / f"reuvers2025_GMe{i}" for i in (1, 2))
    m1, m2 = (yaml.safe_load((d / "dataset.yaml").read_text()) for d in (rat1, rat2))
    changed = {"runs", "description", "source", "reference"}
    assert {k: v for k, v in m1.items() if k not in changed} == \
        {k: v for k, v in m2.items() if k not in changed}
    assert "MIT" in (rat2 / "LICENSE").read_text()
    files = sorted(p.name for p in rat2.glob("*.csv.gz"))
    assert sorted(r["file"] for r in m2["runs"]) == files
    assert all(f.startswith("GMe2_") and f.endswith("_OR.csv.gz") for f in files)
    runs = json.dumps(m2["runs"])
    assert (runs.count('"fit": false'), runs.count('"quick_release"'), runs.count('"step_ramp"'),
            runs.count('"isometric"')) == (52, 13, 12, 12)
    for e in m2["reference"]:  # the published SE stiffness at F_max is 2 sqrt(k_SE F_max)
        p = e["parameters"]
        assert e["k_SE_at_Fmax_N_m"] == pytest.approx(2 * (p["ksee"] * p["fmax"]) ** 0.5,
                                                      rel=1e-5)
