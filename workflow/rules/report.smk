# The report's tables and the manifest: the last rules of `all`.


rule report_tables:
    input:
        parameters="results/{muscle}/parameters.parquet",
        fits="results/{muscle}/fits.parquet",
        reproduction="results/{muscle}/reproduction.parquet",
    output:
        parameters=report(
            "results/{muscle}/tables/parameters.html",
            caption="../report/parameters.rst",
            category="Tables",
            subcategory="{muscle}",
            labels={"muscle": "{muscle}", "table": "parameters"},
        ),
        fits=report(
            "results/{muscle}/tables/fits.html",
            caption="../report/fits.rst",
            category="Tables",
            subcategory="{muscle}",
            labels={"muscle": "{muscle}", "table": "fits"},
        ),
        reproduction=report(
            "results/{muscle}/tables/reproduction.html",
            caption="../report/reproduction.rst",
            category="Tables",
            subcategory="{muscle}",
            labels={"muscle": "{muscle}", "table": "reproduction"},
        ),
    log:
        "results/logs/{muscle}/report_tables.log",
    benchmark:
        "results/benchmarks/rules/report_tables/{muscle}.tsv"
    priority: 1  # once its inputs exist, beside the figure jobs: not a serial tail before the manifest
    conda:
        ENV
    script:
        "../scripts/report_tables.py"


EXTRA_TARGETS.append(
    lambda: expand(
        "results/{muscle}/tables/{table}.html",
        muscle=MUSCLES,
        table=["parameters", "fits", "reproduction"],
    )
)


rule manifest:
    input:
        lambda wildcards: all_outputs(),
    output:
        manifest="results/manifest.parquet",
    log:
        "results/logs/manifest.log",
    benchmark:
        "results/benchmarks/rules/manifest.tsv"
    conda:
        ENV
    script:
        "../scripts/manifest.py"
