rule derive_parameters:
    output:
        parameters="results/{muscle}/parameters.parquet",
    log:
        "results/logs/{muscle}/derive_parameters.log",
    benchmark:
        "results/benchmarks/rules/derive_parameters/{muscle}.tsv"
    priority: 2  # the critical path (derive -> emulate -> extract -> beyond -> manifest)
    conda:
        ENV
    params:
        muscle=muscle_cfg,
    script:
        "../scripts/derive_parameters.py"
