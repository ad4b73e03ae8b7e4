rule extract_qrf:
    input:
        trajectories="results/{muscle}/sim/qrf_trajectories.parquet",
    output:
        points="results/{muscle}/sim/qrf_points.parquet",
    log:
        "results/logs/{muscle}/extract_qrf.log",
    benchmark:
        "results/benchmarks/rules/extract_qrf/{muscle}.tsv"
    priority: 1  # the simulated chain beside the example datasets, not a tail of small jobs
    conda:
        ENV
    params:
        t_eval_s=config["qrf"]["t_eval_s"],
    script:
        "../scripts/extract_qrf.py"


rule extract_qrm:
    input:
        parameters="results/{muscle}/parameters.parquet",
        trajectories="results/{muscle}/sim/qrm_trajectories.parquet",
        events="results/{muscle}/sim/qrm_events.parquet",
    output:
        points="results/{muscle}/sim/qrm_points.parquet",
        kappa_points="results/{muscle}/sim/kappa_points.parquet",
    log:
        "results/logs/{muscle}/extract_qrm.log",
    benchmark:
        "results/benchmarks/rules/extract_qrm/{muscle}.tsv"
    priority: 1  # the simulated chain beside the example datasets, not a tail of small jobs
    conda:
        ENV
    params:
        convergence_tolerance=config["qrm"]["convergence_tolerance"],
        kappa_min_speed_m_s=config["qrm"]["kappa_min_speed_m_s"],
    script:
        "../scripts/extract_qrm.py"
