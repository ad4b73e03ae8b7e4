# Snakemake 9 workflow profile for a SLURM cluster (docs/performance.md). Every job but the
# `localrules` (benchmark.smk: all, derive_parameters, extract_qrf, fit_hyperbolas,
# reproduction, report_tables, manifest, sweep_gather) is submitted with sbatch:
#
#   snakemake --workflow-profile profiles/slurm
#   snakemake --workflow-profile profiles/slurm --configfile config/sweep_1e5.yaml -- <target>
#
# Needs snakemake-executor-plugin-slurm and -jobstep (pinned in environment.txt) where
# snakemake runs, and a file system shared with the compute nodes (the jobs run the same
# python, `sys.executable -m snakemake`, with the submitting shell's environment:
# sbatch --export=ALL). Tested against a real single-node SLURM 22.05 by `pytest -m slurm`
# (tests/slurm/run_slurm_check.py): every artefact byte-identical to a local -j2 run.
#
# For a real site, set (here or on the command line):
#   - slurm_account / slurm_partition in default-resources below (left unset, the plugin
#     tries to guess the account and takes the default partition; where there is no
#     accounting it logs a harmless sacct error and submits without -A);
#   - runtime (minutes) and mem_mb within your partition's limits (sinfo -o "%P %l %m");
#     a job over its runtime is killed by SLURM (TIMEOUT) and retried once;
#   - a command-line --default-resources replaces this whole mapping: repeat the account.
executor: slurm
jobs: 100                 # jobs queued or running at once
latency-wait: 60          # seconds to wait for outputs to appear on the shared file system
retries: 1                # resubmit a failed job once (node trouble), then stop
rerun-incomplete: true

# Job status by `squeue`, which works with or without accounting (slurmdbd). The plugin's own
# default is `sacct` whenever the sacct binary exists, and without slurmdbd every sacct poll
# fails ("accounting storage is disabled"): Snakemake then waits for good. squeue sees a
# finished job for MinJobAge seconds (300 by default; `scontrol show config | grep MinJobAge`);
# the plugin falls back to sacct by itself where MinJobAge < 3 x the interval below. Sites
# with accounting can opt into sacct (exact failure reasons, e.g. OUT_OF_MEMORY):
#   snakemake --workflow-profile profiles/slurm --slurm-status-command sacct
slurm-status-command: squeue
# Seconds before the first status check, and again after every check that saw a job finish
# (the plugin adds 10 s after each check that saw none, up to 180 s; Snakemake's own
# seconds-between-status-checks is then never used). The plugin's default, 40 s, is longer than
# most of this workflow's jobs (seconds each): 202 s for the default target against 96 s with
# 2 s in issue 15's trial; 1 s measured the same as 2 s here (docs/performance.md).
slurm-init-seconds-before-status-checks: 2
# No `groups:` / `group-components:`: grouping the small per-muscle rules halved the number of
# SLURM jobs but made the default target slower (docs/performance.md, "On a SLURM cluster").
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
