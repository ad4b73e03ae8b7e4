"""Input and output at the bottom floor: artefacts written atomically with their provenance
(Parquet, PNG, text), the code-aware rerun digest, and the glue between a rule script and
Snakemake (or the stand-alone mock).  Imports nothing of the library but its version.

Modules and their public names:

* artefacts: write_parquet, read_parquet, write_png, write_text_artefact, read_provenance,
             provenance, manifest_rows
* sources: script_source_sha256, source_sha256, module_closure, all_modules, checkout_mismatch
* smk: snakemake_or_mock, setup, prov, params_dict, inputs_dict
* mock: mock_snakemake (debugging only, never a results dependency)
* warm: hand_over, hand_over_early, start_server, stop_server, read_jobs, job_cpu_s (the warm
        start of script jobs, hand_over_early from the jobs' start-up hook in
        workflow/warm_site; its server imports the library's modules by name to have them
        loaded before it forks, all but the figure modules that set matplotlib's style at
        import, the one reach above this floor, and calls none; never a results dependency)
"""

# The modules (nothing is imported here, so the package stays light to import).
__all__ = ["artefacts", "sources", "smk", "mock", "warm"]
