"""Benchmark of the lever analysis (issues 19, 20): CPU seconds of predicting every run a
dataset never fitted (GMe1's 54 stretch-shortening cycles) from one parameter set, and the
lever_analysis jobs' CPU from the last run's benchmark files (results/benchmarks).

    python tools/bench_lever.py [data/external/reuvers2025_GMe1 [more dataset folders]]

(the first folder's unseen runs are predicted first, where it has unseen runs and a reference
parameter set; every folder's analysis follows, the kernel loaded before any is timed)

Prints its figures; the targets (issue 20: all 54 SSC trials in under 20 s of CPU, the peer's
Radau about 5 s a trial; issue 19: a GMs1-sized dataset's jobs under the peer's ~20 s, the real
rat's at most 60 s) are judged by reading them, never by a timed test.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

# as in a job: Snakemake runs every script job with these at its threads (1), so numpy's
# OpenBLAS does not start (and spin) a thread per core; set before numpy is imported
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "GOTO_NUM_THREADS",
             "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import pandas as pd  # noqa: E402

from qrmuscle.analysis import lever as lf  # noqa: E402
from qrmuscle.data.external import load_dataset  # noqa: E402


def analysis_cpu(folder) -> tuple:
    """CPU seconds of loading a dataset and of its whole lever analysis (what the rule's job
    does besides starting Python and writing its files), in this process."""
    c0 = time.process_time()
    ds = load_dataset(folder)
    c1 = time.process_time()
    lf.analyse(ds)
    return ds.name, c1 - c0, time.process_time() - c1


def main(folder="data/external/reuvers2025_GMe1", *others) -> None:
    ds = load_dataset(folder)
    unseen = [r for r in ds.runs if not r.fit]
    ref = next((e for e in ds.reference if "parameters" in e), None)
    if ref is not None:  # compile or load the kernel once, so no analysis below pays it
        one = type(ds)(**{**ds.__dict__, "runs": tuple((unseen or list(ds.runs))[:1])})
        lf.predict(one, lf.peer_theta(ref["parameters"]), lf.PEER_MODEL, "warm-up")
    if not unseen or ref is None:
        print(f"{ds.name}: no run it never fits, or no reference parameter set: the "
              "prediction benchmark needs both (rats 1 and 2 have them); analyses only")
    else:
        predict_unseen(ds, unseen, ref)
    for f in (folder, *others):
        name, load_s, work_s = analysis_cpu(f)
        print(f"{name}: loading {load_s:.2f} s CPU, the lever analysis (classic, structure fit "
              f"with profiles, model variants, predictions) {work_s:.2f} s CPU")
    rows = []
    for p in sorted(Path("results/benchmarks/rules/lever_analysis").glob("*.tsv")):
        b = pd.read_csv(p, sep="\t")
        rows.append(f"  lever_analysis {p.stem}: {float(b['cpu_time'].iloc[0]):.1f} s CPU, "
                    f"{float(b['s'].iloc[0]):.1f} s wall "
                    f"(mean CPU load {float(b['mean_load'].iloc[0]):.0f} %)")
    print("last run's jobs:\n" + ("\n".join(rows) if rows else "  (no benchmark files yet)"))


def predict_unseen(ds, unseen, ref) -> None:
    """CPU of predicting every run the dataset never fits from the reference's parameters
    (the kernel already compiled or loaded)."""
    theta = lf.peer_theta(ref["parameters"])
    sub = type(ds)(**{**ds.__dict__, "runs": tuple(unseen)})
    c0, w0 = time.process_time(), time.perf_counter()
    pred, _, _ = lf.predict(sub, theta, lf.PEER_MODEL, ref["source"])
    cpu, wall = time.process_time() - c0, time.perf_counter() - w0
    n_samples = sum(r.window[1] for r in unseen)
    print(f"{ds.name}: {len(unseen)} runs never fitted ({n_samples} samples simulated), "
          f"predicted in {cpu:.3f} s CPU ({wall:.3f} s wall), {cpu / len(unseen) * 1e3:.1f} ms "
          f"a run; mean RMSE {pred['rmse_pct_Fmax'].mean():.2f} % of F_max")


if __name__ == "__main__":
    main(*sys.argv[1:])
