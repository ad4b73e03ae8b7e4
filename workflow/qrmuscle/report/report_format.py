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
    line = (f"**{int(rep['within'].sum())} of {len(rep)} reproductions within**; "
            f"{int((table['kind'] == 'identity').sum())} identities reported apart (never "
            "counted).")
    if "role" in rep:
        tgt, pred = rep[rep["role"] == "target"], rep[rep["role"] == "prediction"]
        line += (f" Hardware: {int(tgt['within'].sum())} of {len(tgt)} calibration targets "
                 f"and {int(pred['within'].sum())} of {len(pred)} predictions within.")
    return line


def _note(r) -> str:
    """The row's note without the standard text its role already says."""
    n = str(r.note)
    for head in ("calibration target: ", "prediction: "):
        if n.startswith(head):
            n = n.split("; ", 1)[1] if "; " in n else ""
    return n


ROLE_FOOTNOTE = ("Role: *target*: a number the rig's calibration aimed at, on its own seeds "
                 "(calibration.seeds), judged here on the report seeds (hw.seeds); "
                 "*prediction*: no term of the calibration's loss, the calibrated rig "
                 "makes it or not.")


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
                        ("identity", "Identities (hold by construction; they check the "
                                     "implementation)")):
        sub = table[table["kind"] == kind]
        if sub.empty:
            continue
        out += [f"{title}:", "",
                "| quantity | paper | pipeline | tolerance | within | seeds | role |",
                "| --- | --- | --- | --- | --- | --- | --- |"]
        for r in sub.itertuples():
            within = "yes" if r.within else "**outside**"
            if _note(r):
                within += f" ({_note(r)})"
            out.append(f"| {r.quantity} | {r.paper_text} | {r.value_text} | {r.tolerance} | "
                       f"{within} | {_seeds_cell(r)} | {getattr(r, 'role', '')} |")
        out.append("")
    out += [ROLE_FOOTNOTE, ""]
    return "\n".join(out)


def markdown(table, muscle, paper_muscle=True) -> str:
    lines = [f"# Reproduction table: {muscle}", ""]
    if not paper_muscle:
        lines += ["**Not the paper's muscle**: its constants differ from the paper's rat "
                  "gastrocnemius (data/paper_constants.yaml), so the paper column is a reference, "
                  "not a target; 'within' says only how this muscle compares.", ""]
    return "\n".join(lines) + "\n" + markdown_body(table)


def seed_table_markdown(seed_fits, oscillations, isometric_N=None) -> str:
    """Per report seed: the six hardware fit values (with trust), each fit's R^2 along the
    force axis (``fit.fit_hyperbola``'s ``r_squared_force_axis``: reported beside the judged
    one, since the paper does not say which it quotes), the isometric force before
    release (``isometric_N``: {seed: N}, optional) and Fig. 5's signatures (``oscillations``:
    {seed: calibrate.oscillation_metrics}, see ``reproduction.seed_oscillations``;
    docs/calibration.md quotes the table)."""
    cols = ["seed", "QR_F D [N s/m]", "QR_F R", "QR_F R^2", "QR_F R^2 along F",
            "QR_M D [N s/m]", "QR_M R", "QR_M R^2", "QR_M R^2 along F",
            *(["F_iso [N]"] if isometric_N else []), "two maxima", "step"]
    out = ["| " + " | ".join(cols) + " |", "|" + " --- |" * len(cols)]
    for seed in sorted(seed_fits["seed"].unique()):
        cells = [str(int(seed))]
        for ds in ("hw_qrf", "hw_qrm"):
            r = seed_fits[(seed_fits["seed"] == seed) & (seed_fits["dataset"] == ds)].iloc[0]
            for c in ("D_PDE_max_N_s_m", "R_PDE", "r_squared"):
                cell = number_text(float(r[c]))
                cells.append(cell if r["trusted"] else f"{cell} (not trusted: {r['trust_reason']})")
            cell = number_text(float(r["r_squared_force_axis"]))  # reported, never judged
            cells.append(cell if r["trusted"] else f"{cell} (not trusted)")
        if isometric_N:
            cells.append(f"{isometric_N[seed]:.3f}")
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


def _target_label(name) -> str:
    return {"hw_qrf_D_PDE_max_N_s_m": "QR_F D", "hw_qrf_R_PDE": "QR_F R",
            "hw_qrf_r_squared": "QR_F R²", "hw_qrm_D_PDE_max_N_s_m": "QR_M D",
            "hw_qrm_R_PDE": "QR_M R", "hw_qrm_r_squared": "QR_M R²",
            "hw_isometric_force_N": "F_iso"}[name]


def sensitivity_markdown(sens, targets, pinned_min=0.5) -> str:
    """docs/calibration.md's "what determines what": per rig value, each target's change in
    band half-widths when the value moves by +-``unit_step`` of its bound range, the loss at
    both ends and at the value, and the target it moves most (none below ``pinned_min``: the
    paper's numbers do not determine the value there)."""
    names = list(targets)
    cols = ["value"] + [_target_label(n) for n in names] + ["loss −", "loss", "loss +",
                                                            "moves most"]
    out = ["| " + " | ".join(cols) + " |", "|" + " --- |" * len(cols)]
    for r in sens.itertuples():
        d = np.array([getattr(r, f"d_{n}") for n in names])
        k = int(np.argmax(np.abs(d)))
        most = (f"{_target_label(names[k])} ({d[k]:+.2f})" if abs(d[k]) >= pinned_min
                else "nothing (not determined)")
        out.append("| " + " | ".join([f"`{r.value}`"] + [f"{x:+.2f}" for x in d] + [
            f"{r.loss_minus:.2f}", f"{r.loss_at:.2f}", f"{r.loss_plus:.2f}", most]) + " |")
    return "\n".join(out) + "\n"


def ablation_markdown(abl, targets, left_out=False) -> str:
    """docs/calibration.md's "what each mechanism does": the rig's targets and predictions
    as configured and with each second-pass mechanism off (calibrate.ablation); with
    ``left_out`` also the QR_F and QR_M points each variant's fits left out (the third pass's
    ablation, calibrate.ablation_third_pass)."""
    names = list(targets)
    cols = (["variant"] + [_target_label(n) for n in names] +
            ["bands met", "two maxima", "step", "convergence dev."]
            + (["left out (QR_F / QR_M)"] if left_out else []))
    out = ["| " + " | ".join(cols) + " |", "|" + " --- |" * len(cols)]
    for r in abl.to_dict("records"):
        err = r.get("error")
        if isinstance(err, str) and err:  # (a CSV reads an empty error as NaN)
            out.append(f"| {r['variant']} | failed: {err} |")
            continue
        cells = [r["variant"]] + [number_text(float(r[n])) for n in names]
        cells += [f"{int(r['bands_met'])} of {len(names)}",
                  f"{r['fraction_two_maxima'] * 100:.0f} %",
                  "yes" if r["second_maximum_takes_over"] else "no",
                  f"{r['convergence_deviation']:.3f}"]
        if left_out:
            cells.append(f"{int(r['hw_qrf_points_left_out'])} / "
                         f"{int(r['hw_qrm_points_left_out'])}")
        out.append("| " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"
