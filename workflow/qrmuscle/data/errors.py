"""The error of a user's dataset that cannot be analysed, and the one way to raise it (every
message names dataset, file, and the column or key and row where they apply)."""

from __future__ import annotations


class ExternalDataError(ValueError):
    """A dataset that cannot be analysed; names dataset, file, column (or key) and row."""

    def __init__(self, message, dataset=None, file=None, column=None, row=None):
        super().__init__(message)
        self.dataset, self.file, self.column, self.row = dataset, file, column, row


def fail(dataset, file, what, column=None, row=None, line=None, key=None):
    where = [f"dataset '{dataset}'", f"file '{file}'"]
    if key is not None:
        where.append(f"key {key}")
    if column is not None:
        where.append(f"column {column}")
    if row is not None:
        where.append(f"row {row}" + (f" (line {line})" if line is not None else ""))
    raise ExternalDataError(", ".join(where) + ": " + what, dataset, file, column or key, row)
