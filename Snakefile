# Quick-release muscle pipeline: reproduces Haeufle et al. (2012), J. Bionic Eng. 9:211-223.
# Default target: `snakemake -j2`.  Any artefact can be asked for by its path.


from snakemake.utils import min_version

min_version("9.0")


configfile: "config/config.yaml"


report: "workflow/report/workflow.rst"


include: "workflow/rules/common.smk"
include: "workflow/rules/parameters.smk"
include: "workflow/rules/simulate.smk"
include: "workflow/rules/extract.smk"
include: "workflow/rules/hardware.smk"
include: "workflow/rules/fit.smk"
include: "workflow/rules/figures.smk"
include: "workflow/rules/report.smk"
include: "workflow/rules/external.smk"
include: "workflow/rules/lever.smk"
include: "workflow/rules/beyond.smk"
include: "workflow/rules/benchmark.smk"


rule all:
    default_target: True
    input:
        "results/manifest.parquet",
        all_outputs(),


# Last, once every rule exists: each rule's params gain the digest of the library code it runs.
add_source_digests(workflow)
