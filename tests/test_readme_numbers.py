"""Numbers in prose come from artefacts (issue 10): the README's reproduction table and the
per-seed table of docs/calibration.md are the default run's rendered artefacts, pasted between
markers; the README's beyond-the-paper and structure numbers are rendered from the artefacts
(qrmuscle.report.readme_numbers); the search numbers of docs/calibration.md are the shipped CSVs'.

The artefacts are made by one run of the real workflow in a temporary directory (only the jobs
those numbers need: about 40 s on two idle cores), conftest.readme_run, shared with
test_structure."""

import re

import numpy as np
import pandas as pd
import pytest

from qrmuscle.io.artefacts import read_parquet
from qrmuscle.report.report_format import markdown_body

from pipeline_helpers import REPO, default_config

M = "rat_gastrocnemius"


def _block(text, name):
    m = re.search(rf"<!-- {name}:begin[^>]*-->\n(.*?)<!-- {name}:end -->", text, re.S)
    assert m, f"markers {name}:begin/end missing"
    return m.group(1)


@pytest.fixture(scope="module")
def default_run(readme_run):
    return readme_run / M


def _strip_provenance(text):
    """The artefact's text without its provenance: the hidden JSON comment and the visible
    one-line summary (it names the commit, so no document could quote it and stay true)."""
    text = re.sub(r"<!-- provenance: .*? -->\n?", "", text, flags=re.S)
    return re.sub(r"^\*Provenance: .*\*\n?", "", text, flags=re.M)


def test_readme_reproduction_table_is_the_artefact(default_run):
    table = read_parquet(default_run / "reproduction.parquet")
    readme = (REPO / "README.md").read_text()
    assert _block(readme, "reproduction-table").strip() == markdown_body(table).strip()
    # and the rendered markdown artefact is the same text
    md = _strip_provenance((default_run / "reproduction.md").read_text())
    assert markdown_body(table).strip() in md


def test_calibration_doc_seed_table_is_the_artefact(default_run):
    doc = (REPO / "docs" / "calibration.md").read_text()
    art = _strip_provenance((default_run / "hw" / "seed_table.md").read_text())
    assert _block(doc, "seed-table").strip() == art.strip()


def test_calibration_doc_search_numbers_are_the_csvs():
    doc = (REPO / "docs" / "calibration.md").read_text()
    s1 = pd.read_csv(REPO / "docs" / "calibration" / "search_stage1.csv")
    s2 = pd.read_csv(REPO / "docs" / "calibration" / "search_stage2.csv")
    row = _block(doc, "search-stages")
    assert f"| {len(s1)} | {s1['loss'].min():.2f} |" in row
    assert f"| {len(s2)} | {s2['loss'].min():.2f} |" in row
    assert f"No point of the {len(s1) + len(s2)} evaluations met both D bands" in doc
    from qrmuscle.rig.calibrate import TARGETS

    both = pd.concat([s1, s2])
    in_d = [both[f"{ds}_D_PDE_max_N_s_m"].between(*TARGETS[f"{ds}_D_PDE_max_N_s_m"][1:])
            for ds in ("hw_qrf", "hw_qrm")]
    assert not (in_d[0] & in_d[1]).any()
    # stage 2 starts at stage 1's best point, rerun with the full repeats
    first = s2.iloc[0]
    assert f"scored {first['loss']:.2f}" in doc
    from qrmuscle.rig.calibrate import rank

    best = min(s2.to_dict("records"), key=rank)
    n_in = -rank(best)[0]
    assert f"evaluation {int(best['evaluation'])} ({n_in} of 6 bands, loss {best['loss']:.2f})" \
        in doc


def test_calibration_doc_qrm_reading_counts_are_the_search_logs():
    """docs/calibration.md's counts of the rigs that met the QR_M bands under each reading,
    rendered from the search logs it ships; its claim that every third-pass rig meeting
    QR_M R is a hypercube point, checked on the same logs."""
    from qrmuscle.report.readme_numbers import qrm_reading_counts
    from qrmuscle.rig.calibrate import TARGETS

    cal = REPO / "docs" / "calibration"
    assert_marked_exactly((REPO / "docs" / "calibration.md").read_text(),
                          {"qrm_reading": qrm_reading_counts(cal)}, "docs/calibration.md")
    third = pd.concat([pd.read_csv(cal / f"search_stage{s}.csv") for s in (5, 6)])
    meets_r = third["hw_qrm_R_PDE"].between(*TARGETS["hw_qrm_R_PDE"][1:])
    assert meets_r.any() and set(third.loc[meets_r, "stage"]) == {"latin hypercube"}


def test_calibration_doc_second_pass_tables_are_the_shipped_logs():
    """The second and third passes' search, sensitivity and ablation tables of
    docs/calibration.md are rendered from the CSVs shipped beside it (copies of the calibrate
    target's artefacts)."""
    from qrmuscle.report.readme_numbers import calibration_blocks

    doc = (REPO / "docs" / "calibration.md").read_text()
    blocks = calibration_blocks(REPO / "docs" / "calibration")
    assert set(blocks) == {"search-second-pass", "sensitivity-stage3", "sensitivity-stage4",
                           "ablation", "search-third-pass", "sensitivity-stage5",
                           "sensitivity-stage6", "ablation-third-pass"}
    for name, text in blocks.items():
        assert _block(doc, name).strip() == text.strip(), name


def test_an_independent_refit_of_the_hardware_artefacts_agrees(default_run):
    """The per-seed hardware fits (hw/seed_fits.parquet, lmfit) against a refit written here
    from Eq. 7 with scipy's least_squares, on the points the artefacts' own flags keep (no
    negative tension, no QR_F read-out flag): D within 1e-5 relative, R and R^2 within 1e-5,
    and the same point counts; and the R^2 of the artefact's curve along the force axis, from
    Eq. 7 solved for F here, within 1e-9."""
    from scipy.optimize import least_squares

    par = read_parquet(default_run / "parameters.parquet").iloc[0]
    Fm = float(par["F_max_N"])

    def v_eq7(F, D, R):  # Eq. 7 with kappa_v = 0, F_AE,max fixed
        return -(Fm - F) / (D * (F / Fm * (1.0 - R) + R))

    fits = read_parquet(default_run / "hw" / "seed_fits.parquet").set_index(["dataset", "seed"])
    for ds, fc, vc in (("hw_qrf", "force_N", "velocity_m_s"),
                       ("hw_qrm", "force_at_vmax_N", "v_max_m_s")):
        p = read_parquet(default_run / "hw" / f"{ds[3:]}_points.parquet")
        keep = p[fc].to_numpy() >= 0.0
        if "read_out_flagged" in p:
            keep &= ~p["read_out_flagged"].to_numpy(bool)
        if ds == "hw_qrf":  # the read-out flags exist and flag something (the 0.2 N load)
            assert p["read_out_flagged"].any()
        for seed, g in p[keep].groupby("seed"):
            F, v = g[fc].to_numpy(), g[vc].to_numpy()
            r = least_squares(lambda x: v_eq7(F, x[0], x[1]) - v, [386.0, 0.17],
                              bounds=([1.0, 1e-3], [1e5, 0.999]), xtol=1e-15, ftol=1e-15)
            r2 = 1.0 - np.sum(r.fun ** 2) / np.sum((v - v.mean()) ** 2)
            f = fits.loc[(ds, seed)]
            assert int(f["n_points"]) == len(g)
            assert r.x[0] == pytest.approx(f["D_PDE_max_N_s_m"], rel=1e-5)
            assert r.x[1] == pytest.approx(f["R_PDE"], abs=1e-5)
            assert r2 == pytest.approx(f["r_squared"], abs=1e-5)
            D, R = f["D_PDE_max_N_s_m"], f["R_PDE"]
            F_eq7 = (Fm + v * D * R) / (1.0 - v * D * (1.0 - R) / Fm)  # Eq. 7 for F
            r2_F = 1.0 - np.sum((F - F_eq7) ** 2) / np.sum((F - F.mean()) ** 2)
            assert r2_F == pytest.approx(f["r_squared_force_axis"], abs=1e-9)


def test_calibration_doc_calibrated_values_are_the_config():
    doc = (REPO / "docs" / "calibration.md").read_text()
    rig = default_config()["hw"]["rig"]
    rows = re.findall(r"^\| `(\w+)` \| ([^|]+) \|", _block(doc, "calibrated-values"), re.M)
    assert len(rows) >= 10
    for name, printed in rows:
        num = re.match(r"\s*([-+0-9.e ]+)", printed).group(1).replace(" ", "")
        digits = len(re.sub(r"e.*|[-+.]", "", num).lstrip("0"))
        value = float(rig[name]["value"])
        scale = 100.0 if "%" in printed else (1e3 if re.search(r"\bms\b", printed) else 1.0)
        assert float(num) == pytest.approx(value * scale, rel=0.51 * 10 ** (1 - digits)), name


@pytest.fixture(scope="module")
def beyond_run(readme_run):
    return readme_run / M


NUMBER = re.compile(r"<!-- num:(\w+) -->(.*?)<!-- /num:\1 -->", re.S)


def marked_numbers(text) -> dict[str, list[str]]:
    """{name: [text of each span marked <!-- num:name -->...<!-- /num:name -->]}, whitespace
    collapsed (the line wrapping of prose is layout, not content)."""
    out = {}
    for m in NUMBER.finditer(text):
        out.setdefault(m.group(1), []).append(" ".join(m.group(2).split()))
    return out


def assert_marked_exactly(text, rendered, where):
    """Every rendered number stands in ``text`` in a marked span that is exactly it (not a
    substring: a shrinking list or an empty value fails), and no marked span is unknown."""
    marked = marked_numbers(text)
    for name, value in rendered.items():
        value = " ".join(value.split())
        assert value, f"{name}: rendered empty"
        assert name in marked, f"{where}: no <!-- num:{name} --> span (rendered {value!r})"
        for span in marked[name]:
            assert span == value, f"{where}, {name}: says {span!r}, the artefact {value!r}"
    return marked


def test_marked_spans_compare_exactly():
    """The mechanism itself: a value inside a longer span, an empty span, a missing one fail."""
    ok = "a <!-- num:x -->hw_qrm, sim_qrm<!-- /num:x --> b"
    assert_marked_exactly(ok, {"x": "hw_qrm, sim_qrm"}, "t")
    for text, value in ((ok, "sim_qrm"), ("<!-- num:x --><!-- /num:x -->", "sim_qrm"),
                        ("sim_qrm", "sim_qrm")):
        with pytest.raises(AssertionError):
            assert_marked_exactly(text, {"x": value}, "t")


def test_readme_beyond_numbers_are_the_artefacts(beyond_run):
    """Every number of docs/beyond.md's results section (the README's beyond section until
    issue 22), rendered from a fresh run's artefacts at its printed precision, is exactly the
    marked span of that name there (a stale, typed or shrunk number fails)."""
    from qrmuscle.report.readme_numbers import beyond_numbers

    assert_marked_exactly((REPO / "docs" / "beyond.md").read_text(),
                          beyond_numbers(beyond_run), "docs/beyond.md")


@pytest.fixture(scope="module")
def structure_run(readme_run):
    return readme_run / "external"


def test_structure_numbers_in_readme_and_docs_are_the_artefacts(structure_run):
    from qrmuscle.report.readme_numbers import structure_numbers

    nums = structure_numbers(structure_run)
    usage = (REPO / "docs" / "usage.md").read_text()
    assert_marked_exactly(usage, {k: nums[k] for k in ("known_summary", "rig_verdict")},
                          "docs/usage.md")
    doc = (REPO / "docs" / "external_data.md").read_text()
    assert_marked_exactly(doc, {"known_row": nums["known_row"]}, "docs/external_data.md")


def test_readme_figure_is_the_default_runs_fig7(default_run):
    """docs/fig7_kappa.png, the README's figure, is a fresh default run's Fig. 7, pixel for pixel
    (it went stale once: drawn before the second-pass rig)."""
    from PIL import Image

    shipped = np.asarray(Image.open(REPO / "docs" / "fig7_kappa.png").convert("RGBA"))
    fresh = np.asarray(Image.open(default_run / "figures" / "fig7_kappa.png").convert("RGBA"))
    assert shipped.shape == fresh.shape
    n = int(np.any(shipped != fresh, axis=-1).sum())
    assert n == 0, f"{n} pixels differ: copy results/{M}/figures/fig7_kappa.png to docs/"


def test_docs_run_numbers_are_the_artefacts(default_run):
    """docs/muscle_zoo.md's rig counts, docs/calibration.md's frictionless-rig sentence and
    its line on the axis of R^2, rendered from the fresh run's artefacts."""
    from qrmuscle.report.readme_numbers import (frictionless_rig_numbers,
                                                r_squared_axis_numbers, rig_saturation_numbers)

    zoo = " ".join((REPO / "docs" / "muscle_zoo.md").read_text().split())
    for name, text in rig_saturation_numbers(default_run).items():
        assert " ".join(text.split()) in zoo, f"{name}: docs/muscle_zoo.md lacks {text!r}"
    cal = " ".join((REPO / "docs" / "calibration.md").read_text().split())
    text = frictionless_rig_numbers(default_run)
    assert text in cal, f"docs/calibration.md lacks {text!r}"
    assert_marked_exactly((REPO / "docs" / "calibration.md").read_text(),
                          {"axis_r2": r_squared_axis_numbers(default_run)},
                          "docs/calibration.md")


def test_no_marked_number_is_unchecked():
    """Every <!-- num:NAME --> span in README and docs is one the tests above render."""
    names = {"manifold_kappa", "manifold_residual", "sim_qrf", "sim_both", "hw_qrf",
             "untrusted", "fit_convergence", "design_friction", "design_encoder",
             "design_untrusted",
             "known_summary", "rig_verdict", "known_row", "axis_r2", "qrm_reading"}
    for path in [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]:
        unknown = set(marked_numbers(path.read_text())) - names
        assert not unknown, f"{path.name}: marked numbers nobody checks: {unknown}"
