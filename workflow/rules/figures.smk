rule fig3_qrf:
    input:
        parameters="results/{muscle}/parameters.parquet",
        sim_qrf="results/{muscle}/sim/qrf_points.parquet",
        hw_qrf="results/{muscle}/hw/qrf_points.parquet",
        fits="results/{muscle}/fits.parquet",
    output:
        png=report(
            "results/{muscle}/figures/fig3_qrf.png",
            caption="../report/fig3_qrf.rst",
            category="Figures",
            subcategory="{muscle}",
            labels={"muscle": "{muscle}", "figure": "Fig. 3: QR_F"},
        ),
    log:
        "results/logs/{muscle}/fig3_qrf.log",
    benchmark:
        "results/benchmarks/rules/fig3_qrf/{muscle}.tsv"
    conda:
        ENV
    params:
        figure="fig3_qrf",
    script:
        "../scripts/plot_figure.py"


rule fig4_qrm:
    input:
        parameters="results/{muscle}/parameters.parquet",
        sim_qrm="results/{muscle}/sim/qrm_points.parquet",
        hw_qrm="results/{muscle}/hw/qrm_points.parquet",
        fits="results/{muscle}/fits.parquet",
    output:
        png=report(
            "results/{muscle}/figures/fig4_qrm.png",
            caption="../report/fig4_qrm.rst",
            category="Figures",
            subcategory="{muscle}",
            labels={"muscle": "{muscle}", "figure": "Fig. 4: QR_M"},
        ),
    log:
        "results/logs/{muscle}/fig4_qrm.log",
    benchmark:
        "results/benchmarks/rules/fig4_qrm/{muscle}.tsv"
    conda:
        ENV
    params:
        figure="fig4_qrm",
    script:
        "../scripts/plot_figure.py"


rule fig5_hw_trajectories:
    input:
        parameters="results/{muscle}/parameters.parquet",
        recordings="results/{muscle}/hw/qrm_recordings.parquet",
        hw_qrm="results/{muscle}/hw/qrm_points.parquet",
        fits="results/{muscle}/fits.parquet",
    output:
        png=report(
            "results/{muscle}/figures/fig5_hw_trajectories.png",
            caption="../report/fig5_hw_trajectories.rst",
            category="Figures",
            subcategory="{muscle}",
            labels={
                "muscle": "{muscle}",
                "figure": "Fig. 5: hardware QR_M trajectories",
            },
        ),
    log:
        "results/logs/{muscle}/fig5_hw_trajectories.log",
    benchmark:
        "results/benchmarks/rules/fig5_hw_trajectories/{muscle}.tsv"
    conda:
        ENV
    params:
        figure="fig5_hw_trajectories",
        extract=config["extract"],
    script:
        "../scripts/plot_figure.py"


rule fig6_sim_trajectories:
    input:
        parameters="results/{muscle}/parameters.parquet",
        trajectories="results/{muscle}/sim/qrm_trajectories.parquet",
        sim_qrm="results/{muscle}/sim/qrm_points.parquet",
    output:
        png=report(
            "results/{muscle}/figures/fig6_sim_trajectories.png",
            caption="../report/fig6_sim_trajectories.rst",
            category="Figures",
            subcategory="{muscle}",
            labels={
                "muscle": "{muscle}",
                "figure": "Fig. 6: simulated QR_M trajectories",
            },
        ),
    log:
        "results/logs/{muscle}/fig6_sim_trajectories.log",
    benchmark:
        "results/benchmarks/rules/fig6_sim_trajectories/{muscle}.tsv"
    conda:
        ENV
    params:
        figure="fig6_sim_trajectories",
    script:
        "../scripts/plot_figure.py"


rule fig7_kappa:
    input:
        parameters="results/{muscle}/parameters.parquet",
        trajectories="results/{muscle}/sim/qrm_trajectories.parquet",
        kappa_points="results/{muscle}/sim/kappa_points.parquet",
        hw_kappa_points="results/{muscle}/hw/kappa_points.parquet",
    output:
        png=report(
            "results/{muscle}/figures/fig7_kappa.png",
            caption="../report/fig7_kappa.rst",
            category="Figures",
            subcategory="{muscle}",
            labels={"muscle": "{muscle}", "figure": "Fig. 7: kappa_v iso-points"},
        ),
    log:
        "results/logs/{muscle}/fig7_kappa.log",
    benchmark:
        "results/benchmarks/rules/fig7_kappa/{muscle}.tsv"
    conda:
        ENV
    params:
        figure="fig7_kappa",
    script:
        "../scripts/plot_figure.py"
