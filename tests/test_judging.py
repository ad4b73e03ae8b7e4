"""The judging code (issue 10): every band of the reproduction table, ``within``, the medians
over report seeds with untrusted seeds excluded, the identity/reproduction split, the
calibration loss and its ranking.  Written so that a swapped bound, an off-by-one band or a
wrong column fails."""

import numpy as np
import pandas as pd
import pytest

from qrmuscle.report import report_format, reproduction as rp
from qrmuscle.rig import calibrate
from qrmuscle.rig.calibrate import TARGETS

FIT_COLS = ("D_PDE_max_N_s_m", "R_PDE", "r_squared")
FIT_TARGETS = [n for n in TARGETS if n.startswith(("hw_qrf_", "hw_qrm_"))]


def _seed_fits(values_by_ds, trusted=None, reasons=None):
    """Per-seed fit rows: values_by_ds {ds: {col: [per seed]}}."""
    rows = []
    for ds, cols in values_by_ds.items():
        n = len(next(iter(cols.values())))
        for i in range(n):
            ok = True if trusted is None else trusted[ds][i]
            rows.append({"dataset": ds, "seed": 100 + i, **{c: cols[c][i] for c in FIT_COLS},
                         "trusted": ok,
                         "trust_reason": "" if ok else (reasons or {}).get(ds, "R^2 = 0.1 <= 0.5")})
    return pd.DataFrame(rows)


def _targets_fits(offsets=None, n=5):
    """Per-seed fits at every target (plus an offset per name): all distinct per column."""
    offsets = offsets or {}
    out = {}
    for ds in ("hw_qrf", "hw_qrm"):
        out[ds] = {c: [TARGETS[f"{ds}_{c}"][0] + offsets.get(f"{ds}_{c}", 0.0)] * n
                   for c in FIT_COLS}
    return out


def _sim_inputs():
    sim_qrm = pd.DataFrame({"mass_kg": [0.1, 0.5], "kappa_at_vmax": [0.85, 0.83],
                            "force_at_vmax_N": [0.981, 4.905], "v_max_m_s": [-0.3, -0.2]})
    conv = pd.DataFrame({"mass_kg": [0.1, 0.5], "time_s": [5.0, 5.0],
                         "rel_deviation": [1e-5, 2e-5]})
    check = pd.DataFrame({"force_N": [1.0, 5.0], "velocity_m_s": [-0.1, -0.05],
                          "v_hyperbola_m_s": [-0.1, -0.05], "transient_m_s": [0.0, 0.0],
                          "solver_m_s": [1e-6, 1e-6]})
    hw_qrm = pd.DataFrame({"seed": [1, 1, 2, 2], "mass_kg": [0.1, 0.5, 0.1, 0.5],
                           "n_maxima": [2, 1, 2, 1], "vmax_rank": [1, 2, 1, 2]})
    par = {"F_max_N": 13.39, "D_PDE_max_N_s_m": 386.33, "R_PDE": 0.1668, "hill_A_N": 2.68,
           "hill_B_m_s": 0.0416, "kappa_v": 0.0, "k_SE_N_m": 2401.0}
    return par, check, sim_qrm, conv, hw_qrm


def _table(seed_fits, **kw):
    par, check, sim_qrm, conv, hw_qrm = _sim_inputs()
    args = dict(par=par, sim_qrf_check=check, sim_qrm=sim_qrm, convergence=conv,
                seed_fits=seed_fits, hw_qrm=hw_qrm)
    args.update(kw)
    return rp.reproduction_table(**args).set_index("quantity")


def _hw_row(table, ds, col):
    label = {"hw_qrf": "hardware QR_F fit", "hw_qrm": "hardware QR_M fit"}[ds]
    name = {"D_PDE_max_N_s_m": "D [N s/m]", "R_PDE": "R", "r_squared": "R^2"}[col]
    return table.loc[f"{label} of Eq. 7 (kappa_v = 0): {name}"]


# --- bands -----------------------------------------------------------------------------------

def test_in_band_edges_open_and_nan():
    assert rp.in_band(1.0, 1.0, 2.0) and rp.in_band(2.0, 1.0, 2.0)
    assert not rp.in_band(1.0, 1.0, 2.0, lower_open=True)
    assert not rp.in_band(np.nextafter(1.0, 0), 1.0, 2.0)
    assert not rp.in_band(np.nextafter(2.0, 3), 1.0, 2.0)
    assert not rp.in_band(np.nan, -np.inf, np.inf)
    assert not rp.in_band(1.5, 2.0, 1.0)  # a swapped band holds nothing


def test_the_targets_are_the_six_fit_bands_and_the_isometric_force():
    assert len(FIT_TARGETS) == 6 and set(TARGETS) == {*FIT_TARGETS, "hw_isometric_force_N"}


@pytest.mark.parametrize("name", list(TARGETS))
def test_every_hardware_band_as_the_paper_states(name):
    """Each band contains its paper value and has the width the docs state (D: +-10 % QR_F,
    +-25 % QR_M; R, R^2 as listed); a swapped or shifted band fails here."""
    target, lo, hi = TARGETS[name]
    expected = {
        "hw_qrf_D_PDE_max_N_s_m": (474.0, 426.6, 521.4),
        "hw_qrf_R_PDE": (0.15, 0.12, 0.18),
        "hw_qrf_r_squared": (0.96, 0.90, 0.99),
        "hw_qrm_D_PDE_max_N_s_m": (162.0, 121.5, 202.5),
        "hw_qrm_R_PDE": (0.14, 0.09, 0.19),
        "hw_qrm_r_squared": (0.80, 0.60, 0.95),
        "hw_isometric_force_N": (13.39, 13.1222, 13.6578),  # Fig. 5's F_AE,max, +-2 %
    }[name]
    np.testing.assert_allclose((target, lo, hi), expected, rtol=1e-12)


@pytest.mark.parametrize("name", FIT_TARGETS)
@pytest.mark.parametrize("where, inside", [("lo", True), ("hi", True), ("below", False),
                                           ("above", False)])
def test_hardware_row_judges_its_own_band_and_column(name, where, inside):
    target, lo, hi = TARGETS[name]
    eps = 1e-9 * max(abs(lo), abs(hi))
    value = {"lo": lo, "hi": hi, "below": lo - eps, "above": hi + eps}[where]
    fits = _targets_fits({name: value - target})
    ds, col = name[:6], name[7:]
    row = _hw_row(_table(_seed_fits(fits)), ds, col)
    assert row["reproduced_value"] == pytest.approx(value, rel=1e-12)  # its own column
    assert row["within"] is inside or bool(row["within"]) == inside
    assert row["fraction_within"] == (1.0 if inside else 0.0)
    assert row["kind"] == "reproduction" and row["n_seeds"] == 5
    # every other hardware row sits at its target: within
    for other in FIT_TARGETS:
        if other != name:
            assert _hw_row(_table(_seed_fits(fits)), other[:6], other[7:])["within"]


def test_hardware_row_is_the_median_over_trusted_seeds_untrusted_excluded_and_counted():
    name = "hw_qrf_R_PDE"
    fits = _targets_fits()
    fits["hw_qrf"]["R_PDE"] = [0.13, 0.14, 0.17, 0.30, 0.999]  # last: at the bound, untrusted
    trusted = {"hw_qrf": [True, True, True, True, False], "hw_qrm": [True] * 5}
    sf = _seed_fits(fits, trusted, {"hw_qrf": "at bound: R_PDE"})
    row = _hw_row(_table(sf), "hw_qrf", "R_PDE")
    assert row["reproduced_value"] == pytest.approx(np.median([0.13, 0.14, 0.17, 0.30]))
    assert row["n_seeds"] == 4 and row["n_seeds_untrusted"] == 1
    assert row["fraction_within"] == pytest.approx(3 / 5)  # the untrusted seed is not within
    assert row["within"]  # median 0.155 in [0.12, 0.18]
    assert "seed 104: at bound: R_PDE" in row["note"]
    assert TARGETS[name][1] <= row["reproduced_value"] <= TARGETS[name][2]


def test_no_trusted_seed_says_not_trusted_instead_of_a_number():
    fits = _targets_fits()
    trusted = {"hw_qrf": [True] * 5, "hw_qrm": [False] * 5}
    t = _table(_seed_fits(fits, trusted, {"hw_qrm": "R^2 = -2.3 <= 0.5"}))
    for col in FIT_COLS:
        row = _hw_row(t, "hw_qrm", col)
        assert not row["within"] and np.isnan(row["reproduced_value"])
        assert row["value_text"] == "not trusted: R^2 = -2.3 <= 0.5"
        assert row["n_seeds"] == 0 and row["fraction_within"] == 0.0
    assert "not trusted: R^2 = -2.3 <= 0.5" in report_format.markdown_body(t.reset_index())


@pytest.mark.parametrize("kappa, within", [(0.8056, False), (0.81, False), (0.8101, True),
                                           (0.95, True)])
def test_kappa_row_is_the_papers_strict_bound(kappa, within):
    par, check, sim_qrm, conv, hw_qrm = _sim_inputs()
    sim_qrm = sim_qrm.assign(kappa_at_vmax=[kappa, 0.99])
    t = _table(_seed_fits(_targets_fits()), sim_qrm=sim_qrm)
    row = t.loc["kappa_v at the QR_M peak velocity (smallest over masses)"]
    assert bool(row["within"]) is within and row["reproduced_value"] == kappa
    if not within:
        assert "below 0.81" in row["note"]
    if kappa == 0.8056:
        assert "rounds to 0.81" in row["note"]


def test_kappa_row_says_when_rounding_does_not_save_it():
    par, check, sim_qrm, conv, hw_qrm = _sim_inputs()
    t = _table(_seed_fits(_targets_fits()), sim_qrm=sim_qrm.assign(kappa_at_vmax=[0.80, 0.9]))
    assert "below it even after rounding" in t.loc[
        "kappa_v at the QR_M peak velocity (smallest over masses)", "note"]


def test_qrf_row_ratio_to_its_bound_per_force():
    par, check, *_ = _sim_inputs()
    ok = rp.qrf_row(check.assign(velocity_m_s=check["v_hyperbola_m_s"] + [0.99e-6, -0.5e-6]))
    assert ok["reproduced_value"] == pytest.approx(0.99) and ok["within"]
    bad = rp.qrf_row(check.assign(velocity_m_s=check["v_hyperbola_m_s"] + [1.01e-6, 0.0]))
    assert bad["reproduced_value"] == pytest.approx(1.01) and not bad["within"]


def test_convergence_row_uses_the_configured_tolerance():
    par, check, sim_qrm, conv, hw_qrm = _sim_inputs()
    conv = conv.assign(rel_deviation=[0.004, 0.006])
    sf = _seed_fits(_targets_fits())
    q = "QR_M state 5 s after release (no stop rule) vs kappa_v = 0 hyperbola: max relative " \
        "deviation"
    assert _table(sf, convergence=conv, convergence_tolerance=0.01).loc[q, "within"]
    assert not _table(sf, convergence=conv, convergence_tolerance=0.005).loc[q, "within"]


def test_kinds_and_counts_identities_never_counted():
    t = _table(_seed_fits(_targets_fits())).reset_index()
    assert set(t["kind"]) == {"reproduction", "identity"}
    ident = t[t["kind"] == "identity"]["quantity"].tolist()
    assert any("F_CE at v_max vs m g" in q for q in ident)
    # Fig. 5's signatures are no calibration-loss terms (issue 14): predictions, counted
    fig5 = t[t["quantity"].str.contains("two velocity maxima|step")]
    assert len(fig5) == 2 and (fig5["kind"] == "reproduction").all()
    assert (fig5["role"] == "prediction").all() and not fig5["calibration_target"].any()
    hw_fit = t[t["quantity"].str.contains("of Eq. 7")]
    assert len(hw_fit) == 6 and hw_fit["calibration_target"].all()
    assert (hw_fit["role"] == "target").all()
    rep = t[t["kind"] == "reproduction"]
    line = report_format.count_line(t)
    assert line.startswith(f"**{int(rep['within'].sum())} of {len(rep)} reproductions within**")
    assert "6 of 6 calibration targets and 2 of 2 predictions within" in line
    # an identity that fails does not change the count of reproductions
    t2 = t.copy()
    t2.loc[t2["kind"] == "identity", "within"] = False
    assert report_format.count_line(t2).split(";")[0] == line.split(";")[0]
    non_hw = t[~t["source"].str.startswith("hw/")]
    assert (non_hw["n_seeds"] == 1).all()


def _hw_points(iso_qrf, iso_qrm):
    """Hardware points of two seeds with the given isometric forces per run."""
    qrf = pd.DataFrame({"seed": [1, 1, 2, 2], "force_isometric_N": iso_qrf})
    qrm = pd.DataFrame({"seed": [1, 1, 2, 2], "mass_kg": [0.1, 0.5, 0.1, 0.5],
                        "n_maxima": [2, 1, 2, 1], "vmax_rank": [1, 2, 1, 2],
                        "force_isometric_N": iso_qrm,
                        "v_end_m_s": [-0.1, -0.02, -0.1, -0.02],
                        "force_end_N": [0.981, 4.905, 0.981, 4.905]})
    return qrf, qrm


ISO_ROW = "hardware isometric force before release (median over runs) [N]"


def test_isometric_row_median_per_seed_then_over_seeds_and_its_band():
    # seed 1: runs 13.0, 13.2, 13.3, 13.4 -> 13.25; seed 2: 13.5, 13.6, 13.7, 13.8 -> 13.65
    qrf, qrm = _hw_points([13.0, 13.2, 13.5, 13.6], [13.3, 13.4, 13.7, 13.8])
    row = _table(_seed_fits(_targets_fits()), hw_qrf=qrf, hw_qrm=qrm).loc[ISO_ROW]
    assert row["reproduced_value"] == pytest.approx(np.median([13.25, 13.65]))
    assert row["within"] and row["fraction_within"] == 1.0 and row["n_seeds"] == 2
    assert row["calibration_target"] and row["kind"] == "reproduction"
    # the old rig's 10.7 N is far outside; 13.39 * 0.98 = 13.1222 is the lower edge
    qrf, qrm = _hw_points([10.7] * 4, [10.8] * 4)
    assert not _table(_seed_fits(_targets_fits()), hw_qrf=qrf, hw_qrm=qrm).loc[ISO_ROW, "within"]
    qrf, qrm = _hw_points([13.12] * 4, [13.12] * 4)
    assert not _table(_seed_fits(_targets_fits()), hw_qrf=qrf, hw_qrm=qrm).loc[ISO_ROW, "within"]


def test_convergence_prediction_row_against_each_seeds_qrf_fit():
    from qrmuscle.physics.theory import hyperbola_velocity_m_s

    sf = _seed_fits(_targets_fits(n=2))
    sf["seed"] = sf["seed"] - 99  # seeds 1, 2 as in the points
    D, R = TARGETS["hw_qrf_D_PDE_max_N_s_m"][0], TARGETS["hw_qrf_R_PDE"][0]
    qrf, qrm = _hw_points([13.39] * 4, [13.39] * 4)
    v = hyperbola_velocity_m_s(qrm["force_end_N"].to_numpy(), 13.39, D, R, 0.0)
    q = ("hardware QR_M convergence points vs the hardware QR_F fit (Eq. 7): median relative "
         "velocity deviation")
    for factor, dev, inside in ((1.05, 0.05, True), (1.2, 0.2, False)):
        pts = qrm.assign(v_end_m_s=v * factor)
        row = _table(sf, hw_qrf=qrf, hw_qrm=pts).loc[q]
        assert row["reproduced_value"] == pytest.approx(dev, rel=1e-9)
        assert bool(row["within"]) is inside and row["note"].startswith("prediction")


def test_row_kind_and_role_must_be_known():
    with pytest.raises(ValueError, match="kind"):
        rp._row("x", 0, 0, 0, 1, "", "", kind="reproductions")
    with pytest.raises(ValueError, match="role"):
        rp._row("x", 0, 0, 0, 1, "", "", role="predicted")


# --- calibration loss, within, rank ------------------------------------------------------------

def _metrics(**over):
    m = {n: t for n, (t, _, _) in TARGETS.items()}
    m.update(fraction_two_maxima=0.5, second_maximum_takes_over=True)
    m.update(over)
    return m


def test_loss_zero_at_targets_and_each_term_in_half_band_units():
    assert calibrate.loss(_metrics()) == 0.0
    for name, (target, lo, hi) in TARGETS.items():
        half = (hi - lo) / 2
        assert calibrate.loss(_metrics(**{name: hi})) == pytest.approx(((hi - target) / half) ** 2)
        assert calibrate.loss(_metrics(**{name: lo})) == pytest.approx(((target - lo) / half) ** 2)
        assert calibrate.loss(_metrics(**{name: np.nan})) == calibrate.NAN_RESIDUAL ** 2
    # Fig. 5's signatures are predictions: they do not enter the loss
    assert calibrate.loss(_metrics(fraction_two_maxima=0.0,
                                   second_maximum_takes_over=False)) == 0.0


def test_calibration_within_inclusive_edges_per_name():
    for name, (target, lo, hi) in TARGETS.items():
        for v, ok in ((lo, True), (hi, True), (np.nextafter(lo, -np.inf), False),
                      (np.nextafter(hi, np.inf), False)):
            w = calibrate.within(_metrics(**{name: v}))
            assert w[name] is ok
            assert all(w[o] for o in TARGETS if o != name)


def test_rank_prefers_more_bands_then_lower_loss():
    inside = _metrics()
    one_out = _metrics(hw_qrf_D_PDE_max_N_s_m=600.0)
    rows = [
        {**one_out, "loss": 0.5},  # lower loss, but a band missed
        {**inside, "loss": 2.0},
        {**inside, "loss": 1.0},
        {**inside, "loss": np.inf},  # a failed evaluation
    ]
    order = sorted(range(len(rows)), key=lambda i: calibrate.rank(rows[i]))
    assert order == [2, 1, 0, 3]
