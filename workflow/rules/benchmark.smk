# Performance: the integrator benchmark (target `benchmark`, not in `all`), the chunked
# QR_M sweep (scatter `sweep_chunk` -> gather `sweep_gather`) and the rules that stay on the
# submitting host under a cluster executor (docs/performance.md).

from qrmuscle.studies.sweep import (  # noqa: E402
    SWEEP_KEYS,
    sweep_chunk_files,
    sweep_settings,
    sweep_targets,
)

# the benchmark runs on the first listed muscle; its settings are the rule's, not config keys
BENCH_MUSCLE = next(iter(config["muscles"]))
BENCHMARK = {
    "sizes": [10, 100, 1000, 10000],
    "n_solve_ivp": 100,
    "window_s": 0.2,
    "mass_fractions": [0.02, 0.9],
    "repeats": 5,
    "max_reference": 100,
}
SWEEP = sweep_settings(config)


localrules:
    all,
    derive_parameters,
    extract_qrf,
    fit_hyperbolas,
    reproduction,
    report_tables,
    manifest,
    sweep_gather,


wildcard_constraints:
    chunk="0|[1-9][0-9]*",


EXTRA_TARGETS.append(lambda: sweep_targets(config))


rule benchmark:
    input:
        parameters=f"results/{BENCH_MUSCLE}/parameters.parquet",
    output:
        table="results/benchmarks/integrator.parquet",
    log:
        "results/logs/benchmark/integrator.log",
    benchmark:
        "results/benchmarks/rules/benchmark/benchmark.tsv"
    conda:
        ENV
    params:
        muscle=BENCH_MUSCLE,
        t_release_s=config["t_release_s"],
        solver=config["solver"],
        model=config["model"],
        benchmark=BENCHMARK,
    script:
        "../scripts/benchmark_integrator.py"


rule sweep_chunk:
    input:
        parameters="results/{muscle}/parameters.parquet",
    output:
        points="results/sweep/{muscle}/chunks/{chunk}.parquet",
        resources="results/sweep/{muscle}/chunks/{chunk}.resources.tsv",
    log:
        "results/logs/{muscle}/sweep_chunk_{chunk}.log",
    benchmark:
        "results/benchmarks/rules/sweep_chunk/{muscle}_{chunk}.tsv"
    conda:
        ENV
    resources:
        mem_mb=lambda wc: 500 + SWEEP.get("chunk_size", 5000) // 10,
        runtime=30,
    params:
        sweep={k: SWEEP.get(k) for k in SWEEP_KEYS},
        t_release_s=config["t_release_s"],
        qrm=subset("qrm", "convergence_tolerance", "t_max_s"),
        solver=config["solver"],
        model=config["model"],
    script:
        "../scripts/sweep_chunk.py"


rule sweep_gather:
    input:
        chunks=lambda wc: sweep_chunk_files(config, wc.muscle, "parquet"),
        resources=lambda wc: sweep_chunk_files(config, wc.muscle, "resources.tsv"),
    output:
        points="results/sweep/{muscle}/qrm_points.parquet",
        resources="results/sweep/{muscle}/resources.tsv",
    log:
        "results/logs/{muscle}/sweep_gather.log",
    benchmark:
        "results/benchmarks/rules/sweep_gather/{muscle}.tsv"
    conda:
        ENV
    params:
        n_conditions=SWEEP.get("n_conditions", 0),
    script:
        "../scripts/sweep_gather.py"
