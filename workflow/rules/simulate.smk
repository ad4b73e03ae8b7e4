rule simulate_qrf:
    input:
        parameters="results/{muscle}/parameters.parquet",
    output:
        trajectories="results/{muscle}/sim/qrf_trajectories.parquet",
    log:
        "results/logs/{muscle}/simulate_qrf.log",
    benchmark:
        "results/benchmarks/rules/simulate_qrf/{muscle}.tsv"
    priority: 1  # the simulated chain beside the example datasets, not a tail of small jobs
    conda:
        ENV
    params:
        t_release_s=config["t_release_s"],
        qrf=lambda w: muscle_qrf(
            config, w.muscle, "force_min_N", "steps", "t_eval_s", "load_bandwidth_Hz"
        ),
        solver=config["solver"],
        model=config["model"],
        output=config["output"],
    script:
        "../scripts/simulate_qrf.py"


rule simulate_qrm:
    input:
        parameters="results/{muscle}/parameters.parquet",
    output:
        trajectories="results/{muscle}/sim/qrm_trajectories.parquet",
        events="results/{muscle}/sim/qrm_events.parquet",
    log:
        "results/logs/{muscle}/simulate_qrm.log",
    benchmark:
        "results/benchmarks/rules/simulate_qrm/{muscle}.tsv"
    priority: 1  # the simulated chain beside the example datasets, not a tail of small jobs
    conda:
        ENV
    params:
        t_release_s=config["t_release_s"],
        masses_kg=masses,
        qrm=subset("qrm", "kappa_targets", "convergence_tolerance", "t_max_s"),
        solver=config["solver"],
        model=config["model"],
        output=config["output"],
    script:
        "../scripts/simulate_qrm.py"
