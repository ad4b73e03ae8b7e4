rule fit_hyperbolas:
    input:
        parameters="results/{muscle}/parameters.parquet",
        sim_qrf="results/{muscle}/sim/qrf_points.parquet",
        sim_qrm="results/{muscle}/sim/qrm_points.parquet",
        hw_qrf="results/{muscle}/hw/qrf_points.parquet",
        hw_qrm="results/{muscle}/hw/qrm_points.parquet",
    output:
        fits="results/{muscle}/fits.parquet",
        seed_fits="results/{muscle}/hw/seed_fits.parquet",
    log:
        "results/logs/{muscle}/fit_hyperbolas.log",
    benchmark:
        "results/benchmarks/rules/fit_hyperbolas/{muscle}.tsv"
    priority: 1  # the simulated chain beside the example datasets, not a tail of small jobs
    conda:
        ENV
    params:
        fit=config["fit"],
    script:
        "../scripts/fit_hyperbolas.py"


rule qrm_convergence:
    input:
        parameters="results/{muscle}/parameters.parquet",
    output:
        table="results/{muscle}/sim/qrm_convergence.parquet",
    log:
        "results/logs/{muscle}/qrm_convergence.log",
    benchmark:
        "results/benchmarks/rules/qrm_convergence/{muscle}.tsv"
    priority: 1  # the simulated chain beside the example datasets, not a tail of small jobs
    conda:
        ENV
    params:
        masses_kg=masses,
        horizon_time_scales=config["qrm"]["convergence_horizon_time_scales"],
        convergence_tolerance=config["qrm"]["convergence_tolerance"],
        t_release_s=config["t_release_s"],
        solver=config["solver"],
        model=config["model"],
    script:
        "../scripts/qrm_convergence.py"


rule reproduction:
    input:
        parameters="results/{muscle}/parameters.parquet",
        sim_qrf="results/{muscle}/sim/qrf_points.parquet",
        qrf_trajectories="results/{muscle}/sim/qrf_trajectories.parquet",
        sim_qrm="results/{muscle}/sim/qrm_points.parquet",
        kappa_points="results/{muscle}/sim/kappa_points.parquet",
        convergence="results/{muscle}/sim/qrm_convergence.parquet",
        trajectories="results/{muscle}/sim/qrm_trajectories.parquet",
        hw_qrm="results/{muscle}/hw/qrm_points.parquet",
        hw_qrf="results/{muscle}/hw/qrf_points.parquet",
        seed_fits="results/{muscle}/hw/seed_fits.parquet",
    output:
        table="results/{muscle}/reproduction.parquet",
        markdown="results/{muscle}/reproduction.md",
        seeds="results/{muscle}/hw/seed_table.md",
    log:
        "results/logs/{muscle}/reproduction.log",
    benchmark:
        "results/benchmarks/rules/reproduction/{muscle}.tsv"
    priority: 1  # once its inputs exist, beside the figure jobs: not a serial tail before the manifest
    conda:
        ENV
    params:
        solver=config["solver"],
        load_bandwidth_Hz=config["qrf"]["load_bandwidth_Hz"],
        t_eval_s=config["qrf"]["t_eval_s"],
        convergence_tolerance=config["qrm"]["convergence_tolerance"],
        q_AE=config["model"]["q_AE"],
    script:
        "../scripts/reproduction.py"


EXTRA_TARGETS.append(
    lambda: [
        f"results/{m}/{p}"
        for m in MUSCLES
        for p in (
            "hw/seed_fits.parquet",
            "hw/seed_table.md",
            "sim/qrm_convergence.parquet",
        )
    ]
)
