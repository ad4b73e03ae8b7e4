# Snakemake 9 workflow profile for a SLURM cluster (docs/performance.md). Every job but the
# `localrules` (benchmark.smk: all, derive_parameters, extract_qrf, fit_hyperbolas,
# reproduction, report_tables, manifest, sweep_gather) is submitted with sbatch:
#
#   snakemake --workflow-profile profiles/slurm
#   snakemake --workflow-profile profiles/slurm --configfile config/sweep_1e5.yaml -- <target>
#
# Needs snakemake-executor-plugin-slurm (pinned in environment.txt) where snakemake runs and
# a file system shared with the compute nodes. Account and partition are site-specific: set
# them below (a --default-resources on the command line would replace this whole mapping).
executor: slurm
jobs: 100                 # jobs queued or running at once
latency-wait: 60          # seconds to wait for outputs to appear on the shared file system
retries: 1                # resubmit a failed job once (node trouble), then stop
rerun-incomplete: true
slurm-status-command: squeue
slurm-init-seconds-before-status-checks: 2
default-resources:
  # slurm_account: "abc"
  # slurm_partition: "short"
  cpus_per_task: 1        # every rule is single-threaded numpy
  mem_mb: 1000            # largest job of the default run: simulate_qrm, ~0.5 GB peak RSS
  runtime: 15             # minutes; the default run's jobs take seconds
set-resources:
  sweep_chunk:            # 5000 masses: ~170 MiB peak RSS, a few seconds (docs/performance.md)
    mem_mb: 1000
    runtime: 30
  benchmark:              # timings want a node of its own
    mem_mb: 2000
    runtime: 30
    slurm_extra: "'--exclusive'"
  beyond_identifiability:
    mem_mb: 1000
    runtime: 60
  calibrate_rig:          # the rig calibration (not in all): two worker processes, ~20 min
    cpus_per_task: 2
    mem_mb: 2000
    runtime: 60
