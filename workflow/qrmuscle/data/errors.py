"""The error of a user's dataset that cannot be analysed, the one way to raise it (every
message names dataset, file, and the column or key and row where they apply), and the checks
of dataset.yaml every kind shares (its keys, its column mapping)."""

from __future__ import annotations

import numpy as np


class ExternalDataError(ValueError):
    """A dataset that cannot be analysed; names dataset, file, column (or key) and row."""

    def __init__(self, message, dataset=None, file=None, column=None, row=None):
        super().__init__(message)
        self.dataset, self.file, self.column, self.row = dataset, file, column, row


def location(file=None, key=None, column=None, row=None, line=None) -> list:
    """The parts of an error's place, in order: file, key (as given, quoted by the caller),
    column, row (with its file line) or the line alone."""
    where = []
    if file is not None:
        where.append(f"file '{file}'")
    if key is not None:
        where.append(f"key {key}")
    if column is not None:
        where.append(f"column {column}")
    if row is not None:
        where.append(f"row {row}" + (f" (line {line})" if line is not None else ""))
    elif line is not None:
        where.append(f"line {line}")
    return where


def fail(dataset, file, what, column=None, row=None, line=None, key=None):
    where = [f"dataset '{dataset}'", *location(file, key, column, row, line)]
    raise ExternalDataError(", ".join(where) + ": " + what, dataset, file, column or key, row)


def check_keys(name, meta, required, optional, kind=None) -> None:
    """dataset.yaml is a mapping of known keys with every required one; texts non-empty."""
    Y = "dataset.yaml"
    if not isinstance(meta, dict):
        fail(name, Y, f"must be a mapping of keys, got {type(meta).__name__}")
    unknown = sorted(set(meta) - set(required) - set(optional))
    if unknown:
        valid = ", ".join(tuple(required) + tuple(optional))
        of = f" for kind {kind}" if kind else ""
        fail(name, Y, f"unknown key(s) {', '.join(map(repr, unknown))}{of} (valid: {valid})",
             key=f"'{unknown[0]}'")
    for k in required:
        if k not in meta:
            fail(name, Y, f"required key '{k}' is missing", key=f"'{k}'")
    for k in ("description", "source"):
        if k in meta and (not isinstance(meta[k], str) or not meta[k].strip()):
            fail(name, Y, f"{k} must be a non-empty text, got {meta[k]!r}", key=f"'{k}'")


def check_columns(name, kind, cols, required, optional=()) -> None:
    """``columns`` maps the kind's contract names (every required one) to distinct columns."""
    Y = "dataset.yaml"
    if not isinstance(cols, dict):
        fail(name, Y, "columns must map contract names to the files' column names",
             key="'columns'")
    for k in cols:
        if k not in tuple(required) + tuple(optional):
            fail(name, Y, f"unknown contract column {k!r} for kind {kind} (valid: "
                 f"{', '.join(tuple(required) + tuple(optional))})", key=f"'columns.{k}'")
    for k in required:
        if k not in cols:
            fail(name, Y, f"required contract column '{k}' of kind {kind} is not mapped",
                 key=f"'columns.{k}'")
    for k, v in cols.items():
        if not isinstance(v, str) or not v.strip():
            fail(name, Y, f"must name a column of the files, got {v!r}", key=f"'columns.{k}'")
    if len(set(cols.values())) != len(cols):
        fail(name, Y, f"two contract names map to the same file column: {cols}",
             key="'columns'")


def run_entries(name, runs, valid_keys, example):
    """The entries of dataset.yaml's ``runs``, each a mapping with a file and only
    ``valid_keys``, no file listed twice; yields (index, its key label, the entry)."""
    Y = "dataset.yaml"
    seen = set()
    for i, r in enumerate(runs):
        key = f"'runs[{i}]'"
        if not isinstance(r, dict) or not isinstance(r.get("file"), str) or not r["file"]:
            fail(name, Y, f"each run needs a file: {example}, got {r!r}", key=key)
        extra = sorted(set(r) - set(valid_keys))
        if extra:
            fail(name, Y, f"unknown run key(s) {extra} (valid: {', '.join(valid_keys)})",
                 key=key)
        if r["file"] in seen:
            fail(name, Y, f"file '{r['file']}' is listed twice", key=key)
        seen.add(r["file"])
        yield i, key, r


SAMPLING_TOLERANCE = 0.01  # uniform sampling: each interval within 1 % of the median


def check_time_axis(name, file, t, label, uniform=None, line_of=None) -> None:
    """A run's time strictly increasing and, where ``uniform`` = (what, why) is given, each
    interval within SAMPLING_TOLERANCE of the median; ``line_of(row)`` gives the file line."""
    line = line_of or (lambda r: None)
    dt = np.diff(t)
    bad = np.nonzero(dt <= 0)[0]
    if bad.size:
        r = int(bad[0]) + 2  # the second sample of the offending pair, 1-based
        fail(name, file, f"time must be strictly increasing: {t[r - 1]!r} s follows "
             f"{t[r - 2]!r} s", column=label, row=r, line=line(r))
    if uniform is None:
        return
    med = float(np.median(dt))
    off = np.nonzero(np.abs(dt - med) > SAMPLING_TOLERANCE * med)[0]
    if off.size:
        r = int(off[0]) + 2
        fail(name, file, f"{uniform[0]} must be sampled uniformly ({uniform[1]}): interval "
             f"{dt[off[0]]:.6g} s differs from the median {med:.6g} s by more than "
             f"{SAMPLING_TOLERANCE:.0%}", column=label, row=r, line=line(r))
