"""Data in the recording schema: the simulation's results as recording tables, and external
datasets read from users' files (``data/external/<dataset>/``), checked against the contract.

Modules and their public names:

* records: qrf_trajectory_table, qrm_trajectory_table, qrm_event_table
* external: load_dataset, load_all, discover, run_table, Dataset, Run, ExternalDataError,
            targets
"""

# The modules (nothing is imported here, so the package stays light to import).
__all__ = ["records", "external"]
