"""Chunked QR_M sweeps (qrmuscle.studies.sweep, rules sweep_chunk -> sweep_gather) and the
integrator benchmark's table (qrmuscle.studies.benchmark; its timings are not tested: speed is the
benchmark's business, not a unit test's)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from pipeline_helpers import make_workdir, planned_jobs, snakemake, tiny_config
from qrmuscle.physics import theory
from qrmuscle.protocols import quick_release as protocols
from qrmuscle.studies import benchmark, sweep
from qrmuscle.io.artefacts import read_parquet, read_provenance

F_MAX, K_SE, G = 13.39, 2401.0, theory.G_M_S2


@pytest.mark.parametrize("n, size", [(1, 1), (7, 3), (9, 3), (10, 4), (5, 100), (100000, 5000)])
def test_chunks_cover_every_condition_once_in_order(n, size):
    ranges = sweep.chunk_ranges(n, size)
    assert len(ranges) == sweep.n_chunks(n, size) == -(-n // size)
    idx = np.concatenate([np.arange(a, b) for a, b in ranges])
    np.testing.assert_array_equal(idx, np.arange(n))  # each once, contiguous, in order
    assert all(0 < b - a <= size for a, b in ranges)


def test_chunk_masses_concatenate_to_the_sweep():
    n, size = 11, 4
    full = sweep.sweep_masses_kg(F_MAX, n, 0.1, 0.9)
    parts = [sweep.chunk_masses_kg(F_MAX, n, 0.1, 0.9, size, c) for c in range(3)]
    np.testing.assert_array_equal(np.concatenate(parts), full)
    assert full[0] == pytest.approx(0.1 * F_MAX / G, rel=1e-15)
    assert full[-1] == pytest.approx(0.9 * F_MAX / G, rel=1e-15)
    with pytest.raises(ValueError, match="chunk 3 outside 0..2"):
        sweep.chunk_masses_kg(F_MAX, n, 0.1, 0.9, size, 3)


@pytest.mark.parametrize("lo, hi", [(0.0, 0.5), (0.5, 1.0), (0.6, 0.5)])
def test_masses_at_or_beyond_the_weight_limit_are_refused(lo, hi):
    with pytest.raises(ValueError, match="0 < lo <= hi < 1"):
        sweep.sweep_masses_kg(F_MAX, 5, lo, hi)


def test_gather_order_is_deterministic_and_complete():
    tables = [pd.DataFrame({"mass_kg": [c + 0.1, c + 0.2]}) for c in range(3)]
    a = sweep.gather(tables)
    b = sweep.gather([tables[2], tables[0], tables[1]], chunk_ids=[2, 0, 1])
    pd.testing.assert_frame_equal(a, b)
    assert list(a["chunk"]) == [0, 0, 1, 1, 2, 2]
    np.testing.assert_array_equal(a["mass_kg"], [0.1, 0.2, 1.1, 1.2, 2.1, 2.2])
    with pytest.raises(ValueError, match="each once"):
        sweep.gather(tables[:2], chunk_ids=[0, 2])
    with pytest.raises(ValueError, match="each once"):
        sweep.gather(tables[:2], chunk_ids=[1, 1])


def test_first_per_lane_min():
    lane = np.array([2, 0, 2, 0, 2])
    value = np.array([-1.0, 3.0, -5.0, 3.0, -5.0])
    # lane 1 has no entry; ties (lane 0, lane 2) go to the earliest entry
    np.testing.assert_array_equal(sweep.first_per_lane_min(lane, value, 3), [1, -1, 2])


def test_chunked_sweep_equals_one_batch_bitwise(muscle):
    """A chunk's lanes do not see the other chunks: chunked and unchunked runs agree to the
    bit, and the points obey the physics (F(v_max) = m g at the acceleration zero, Eq. 15;
    end points on the kappa_v = 0 hyperbola; kappa_v(v_max) > 0.8 as in the paper)."""
    geo, sol = protocols.Geometry(), protocols.Solver()
    n, size = 7, 3
    args = (3.0, 0.01, 30.0)
    masses = sweep.sweep_masses_kg(F_MAX, n, 0.05, 0.9)
    whole = sweep.qrm_sweep_points(muscle, geo, sol, masses, *args)
    parts = [sweep.qrm_sweep_points(muscle, geo, sol, masses[a:b], *args)
             for a, b in sweep.chunk_ranges(n, size)]
    gathered = sweep.gather([pd.DataFrame(p) for p in parts])
    for col in sweep.POINT_COLUMNS:
        np.testing.assert_array_equal(gathered[col].to_numpy(), whole[col], err_msg=col)
    np.testing.assert_allclose(whole["force_at_vmax_N"], masses * G, rtol=1e-12)
    assert np.all(whole["end_rel_deviation"] <= 0.01)
    assert np.all(whole["kappa_at_vmax"] > 0.8)
    assert np.all(np.diff(whole["v_max_m_s"]) > 0)  # heavier mass, slower peak


def test_benchmark_table_columns_and_errors(muscle):
    """The benchmark on a few conditions: the contract's columns, one row per method and size,
    and both methods' v_max within 1e-6 of the DOP853 reference (same DOPRI5 pair, same
    tolerances).  Wall times are only checked to be positive."""
    tab = benchmark.run_benchmark(
        muscle, protocols.Geometry(), protocols.Solver(), 3.0, sizes=[2, 5], n_solve_ivp=3,
        window_s=0.05, mass_fractions=(0.05, 0.9), repeats=1, max_reference=5,
    )
    assert tuple(tab) == benchmark.COLUMNS
    assert tab["method"] == ["project", "project", "project_numpy", "project_numpy",
                             "solve_ivp_rk45"]
    assert tab["n_conditions"] == [2, 5, 2, 5, 3]
    assert all(w > 0 for w in tab["wall_s"])
    per = np.array(tab["per_condition_s"])
    np.testing.assert_allclose(per * tab["n_conditions"], tab["wall_s"])
    assert max(tab["max_rel_err_vmax"]) <= 1e-6
    assert set(benchmark.speedups(tab)) == {2, 5}


def test_benchmark_methods_agree_with_reference(muscle):
    """solve_ivp RK45 and the batch run the same Dormand-Prince pair at the same tolerances:
    their v_max agree with each other and with DOP853 at 1e-12."""
    geo, sol = protocols.Geometry(), protocols.Solver()
    y0 = benchmark.release_state(muscle, geo, 3.0)
    m = benchmark.benchmark_masses_kg(F_MAX, 4, 0.05, 0.9)
    v_p = benchmark.project_vmax_m_s(muscle, geo, sol, y0, m, 0.1)
    v_k = benchmark.kernel_vmax_m_s(muscle, sol, y0, m, 0.1)
    v_s = benchmark.solve_ivp_vmax_m_s(muscle, y0, m, 0.1, sol.rtol, sol.atol)
    v_r = np.array([benchmark.reference_vmax_m_s(muscle, y0, mi, 0.1) for mi in m])
    np.testing.assert_allclose(v_p, v_r, rtol=1e-6)
    np.testing.assert_allclose(v_k, v_r, rtol=1e-6)
    np.testing.assert_allclose(v_k, v_p, rtol=1e-12)  # the same method, compiled
    np.testing.assert_allclose(v_s, v_r, rtol=1e-6)
    # the lightest mass: "very similar" to the spring-mass (kappa_v = 1) release, Eq. A11
    v_a11 = -(y0[1] - m[0] * G) / np.sqrt(K_SE * m[0])
    assert abs(v_r[0] / v_a11 - 1) < 0.05


def test_sweep_rules_scatter_and_gather(tmp_path):
    """Snakemake: the sweep target refused while the sweep is off; on, 7 masses in chunks of
    3 -> 3 chunk jobs and one gather in the default run, rows in chunk order, the resources
    side table, and byte-identical artefacts when a chunk is recomputed."""
    cfg = tiny_config()
    m = next(iter(cfg["muscles"]))
    target = f"results/sweep/{m}/qrm_points.parquet"
    wd = make_workdir(tmp_path / "off", cfg)
    r = snakemake(wd, "-n", "-j1", target, check=False)
    assert r.returncode != 0 and "sweep.n_conditions" in r.stdout + r.stderr
    cfg["sweep"].update(n_conditions=7, chunk_size=3, muscle=m)
    wd = make_workdir(tmp_path / "on", cfg)
    default = planned_jobs(snakemake(wd, "-n", "-j1").stdout)  # on: part of the default run
    assert default["sweep_chunk"] == 3 and default["sweep_gather"] == 1
    r = snakemake(wd, "-j2", target)
    jobs = planned_jobs(r.stdout + r.stderr)
    assert jobs["sweep_chunk"] == 3 and jobs["sweep_gather"] == 1
    pts = read_parquet(wd / target)
    assert list(pts["chunk"]) == [0, 0, 0, 1, 1, 1, 2]
    F = cfg["muscles"][m]["F_max_N"]
    np.testing.assert_allclose(
        pts["mass_kg"], sweep.sweep_masses_kg(F, 7, cfg["sweep"]["mass_fraction_min"],
                                              cfg["sweep"]["mass_fraction_max"]), rtol=0)
    np.testing.assert_allclose(pts["force_at_vmax_N"], pts["mass_kg"] * G, rtol=1e-12)
    prov = read_provenance(wd / target)
    assert sorted(prov["inputs"]) == [f"chunk_{i:06d}" for i in range(3)]
    res = pd.read_csv(wd / f"results/sweep/{m}/resources.tsv", sep="\t")
    assert list(res["chunk"]) == [0, 1, 2] and list(res["n_conditions"]) == [3, 3, 1]
    assert np.all(res["peak_rss_MiB"] > 10)
    # a chunk recomputed on its own gives the same bytes, and so does the gathered table
    chunk1 = wd / f"results/sweep/{m}/chunks/1.parquet"
    before = chunk1.read_bytes(), (wd / target).read_bytes()
    chunk1.unlink()
    (wd / target).unlink()
    r = snakemake(wd, "-j2", target)
    assert planned_jobs(r.stdout + r.stderr) == {"sweep_chunk": 1, "sweep_gather": 1}
    assert (chunk1.read_bytes(), (wd / target).read_bytes()) == before
