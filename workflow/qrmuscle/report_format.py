"""Report formatting: the reproduction table as markdown (as the README quotes it), the
per-seed hardware table, and self-contained HTML tables for the Snakemake report.

Text only: the numbers and verdicts come from ``reproduction`` (the table's rows) and
``calibrate`` (the seeds' oscillation signatures).
"""

from __future__ import annotations

import numpy as np


def number_text(x) -> str:
    """A value as the tables print it: 4 significant digits, "n/a" when not finite."""
    return f"{x:.4g}" if np.isfinite(x) else "n/a"


def count_line(table) -> str:
    rep = table[table["kind"] == "reproduction"]
    return (f"**{int(rep['within'].sum())} of {len(rep)} reproductions within**; "
            f"{int((table['kind'] == 'identity').sum())} identities reported apart (never "
            "counted).")


def _seeds_cell(r) -> str:
    if r.n_seeds == 1 and r.n_seeds_untrusted == 0 and not r.source.startswith("hw/"):
        return "1"
    total = r.n_seeds + r.n_seeds_untrusted
    return f"{r.n_seeds} of {total} ({r.fraction_within * 100:.0f} % within)"


def markdown_body(table) -> str:
    """The tables as the README quotes them: reproductions (counted) and identities apart."""
    out = [count_line(table), ""]
    for kind, title in (("reproduction", "Reproductions (the pipeline could have produced "
                                         "another number)"),
                        ("identity", "Identities (hold by construction or by calibration; "
                                     "they check the implementation)")):
        sub = table[table["kind"] == kind]
        if sub.empty:
            continue
        out += [f"{title}:", "", "| quantity | paper | pipeline | tolerance | within | seeds |",
                "| --- | --- | --- | --- | --- | --- |"]
        for r in sub.itertuples():
            within = "yes" if r.within else "**outside**"
            if r.note:
                within += f" ({r.note})"
            out.append(f"| {r.quantity} | {r.paper_text} | {r.value_text} | {r.tolerance} | "
                       f"{within} | {_seeds_cell(r)} |")
        out.append("")
    return "\n".join(out)


def markdown(table, muscle, paper_muscle=True) -> str:
    lines = [f"# Reproduction table: {muscle}", ""]
    if not paper_muscle:
        lines += ["**Not the paper's muscle**: its constants differ from the paper's rat "
                  "gastrocnemius (data/paper_constants.yaml), so the paper column is a reference, "
                  "not a target; 'within' says only how this muscle compares.", ""]
    return "\n".join(lines) + "\n" + markdown_body(table)


def seed_table_markdown(seed_fits, oscillations) -> str:
    """Per report seed: the six hardware fit values (with trust) and Fig. 5's signatures
    (``oscillations``: {seed: calibrate.oscillation_metrics}, see
    ``reproduction.seed_oscillations``; docs/calibration.md quotes the table)."""
    cols = ["seed", "QR_F D [N s/m]", "QR_F R", "QR_F R^2", "QR_M D [N s/m]", "QR_M R",
            "QR_M R^2", "two maxima", "step"]
    out = ["| " + " | ".join(cols) + " |", "|" + " --- |" * len(cols)]
    for seed in sorted(seed_fits["seed"].unique()):
        cells = [str(int(seed))]
        for ds in ("hw_qrf", "hw_qrm"):
            r = seed_fits[(seed_fits["seed"] == seed) & (seed_fits["dataset"] == ds)].iloc[0]
            for c in ("D_PDE_max_N_s_m", "R_PDE", "r_squared"):
                cell = number_text(float(r[c]))
                cells.append(cell if r["trusted"] else f"{cell} (not trusted: {r['trust_reason']})")
        osc = oscillations[seed]
        cells += [f"{osc['fraction_two_maxima'] * 100:.0f} %",
                  "yes" if osc["second_maximum_takes_over"] else "no"]
        out.append("| " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"


def html_table(df, title: str, caption: str = "", float_format="{:.6g}") -> str:
    """A self-contained HTML table of an artefact's rows (for the Snakemake report).

    Floats are printed with ``float_format`` so the HTML is stable across platforms.
    """
    body = df.to_html(index=False, border=0, float_format=float_format.format, na_rep="",
                      escape=True)
    cap = f"<p>{caption}</p>\n" if caption else ""
    return (f"<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>{title}</title>"
            "<style>table{border-collapse:collapse;font-family:sans-serif;font-size:90%}"
            "td,th{padding:2px 8px;border-bottom:1px solid #ccc;text-align:right}</style>"
            f"</head><body>\n<h3>{title}</h3>\n{cap}{body}\n</body></html>")
