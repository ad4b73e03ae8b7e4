"""Numbers in prose come from artefacts (issue 10): the README's reproduction table and the
per-seed table of docs/calibration.md are the default run's rendered artefacts, pasted between
markers; the search numbers of docs/calibration.md are the shipped search CSVs'.

The default-config artefacts are made by the real workflow in a temporary directory (only the
jobs the two tables need: about half a minute on two idle cores)."""

import re

import numpy as np
import pandas as pd
import pytest

from qrmuscle.artefacts import read_parquet
from qrmuscle.report_format import markdown_body

from pipeline_helpers import REPO, default_config, make_workdir, snakemake

M = "rat_gastrocnemius"


def _block(text, name):
    m = re.search(rf"<!-- {name}:begin[^>]*-->\n(.*?)<!-- {name}:end -->", text, re.S)
    assert m, f"markers {name}:begin/end missing"
    return m.group(1)


@pytest.fixture(scope="module")
def default_run(tmp_path_factory):
    wd = make_workdir(tmp_path_factory.mktemp("default"), default_config())
    snakemake(wd, "-j2", f"results/{M}/reproduction.parquet", f"results/{M}/hw/seed_table.md")
    return wd / "results" / M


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
    from qrmuscle.calibrate import TARGETS

    both = pd.concat([s1, s2])
    in_d = [both[f"{ds}_D_PDE_max_N_s_m"].between(*TARGETS[f"{ds}_D_PDE_max_N_s_m"][1:])
            for ds in ("hw_qrf", "hw_qrm")]
    assert not (in_d[0] & in_d[1]).any()
    # stage 2 starts at stage 1's best point, rerun with the full repeats
    first = s2.iloc[0]
    assert f"scored {first['loss']:.2f}" in doc
    from qrmuscle.calibrate import rank

    best = min(s2.to_dict("records"), key=rank)
    n_in = -rank(best)[0]
    assert f"evaluation {int(best['evaluation'])} ({n_in} of 6 bands, loss {best['loss']:.2f})" \
        in doc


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
