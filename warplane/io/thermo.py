"""thermo.csv of a run directory: the writer (full-precision rows), the reader, and the checks and
truncation a resume makes (rows up to the checkpoint's step are kept)."""

from __future__ import annotations

import csv
import os
from pathlib import Path

class ThermoCSV:
    """thermo.csv: one row per ``thermo_every`` steps, floats written with full precision (repr)."""

    def __init__(self, path: Path, mode: str):
        self.path = path
        self._fh = path.open(mode, newline="", encoding="utf-8")
        self._writer = csv.writer(self._fh)
        self._header: list[str] | None = None
        if mode == "a":
            with path.open(newline="", encoding="utf-8") as fh:
                first = next(csv.reader(fh), None)
            self._header = first

    def write(self, row: dict) -> None:
        if self._header is None:
            self._header = list(row)
            self._writer.writerow(self._header)
        self._writer.writerow([format_value(row[k]) for k in self._header])

    def sync(self) -> None:
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def close(self) -> None:
        if not self._fh.closed:
            self._fh.flush()
            self._fh.close()


def format_value(value) -> str:
    """A thermo.csv field: integers as such, every other number as the repr of a float (full precision)."""
    import numpy as np

    if isinstance(value, (int, np.integer)) and not isinstance(value, bool):
        return str(int(value))
    return repr(float(value))


def read_thermo(path: str | os.PathLike) -> dict:
    """Read a thermo.csv file (or any header-plus-rows CSV of numbers) into columns.

    Parameters
    ----------
    path : str or os.PathLike
        The CSV file: a header row of column names, then one row per sample.

    Returns
    -------
    dict
        ``{column: numpy.ndarray}``, ``step`` as int64 and every other column as float64; empty
        when the file is empty.
    """
    import numpy as np

    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    if not rows:
        return {}
    header, body = rows[0], rows[1:]
    cols = list(zip(*body)) if body else [() for _ in header]
    return {h: np.array(c, dtype=np.int64 if h == "step" else np.float64) for h, c in zip(header, cols)}


def thermo_rows(path: Path, last_step: int) -> tuple[list, list, int]:
    """(header, rows up to last_step, rows in the file), reading only."""
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
    except UnicodeDecodeError:
        raise ValueError(f"{path}: not a warplane thermo file (not UTF-8 text)") from None
    if not rows:
        return [], [], 0
    header, body = rows[0], [r for r in rows[1:] if r]
    if "step" not in header:
        raise ValueError(f"{path}: not a warplane thermo file (no 'step' column)")
    i = header.index("step")
    keep, previous = [], -1
    for r in body:  # rows up to the checkpoint are complete (fsynced before it); stop at the first odd one
        try:
            step = int(r[i])
        except (ValueError, IndexError):
            break
        if len(r) != len(header) or step > last_step or step <= previous:
            break
        keep.append(r)
        previous = step
    return header, keep, len(body)


def truncate_thermo(path: Path, last_step: int) -> int:
    """Drop rows with step > last_step (written after the checkpoint); returns rows kept."""
    from .atomic import atomic_write

    header, keep, n_body = thermo_rows(path, last_step)
    if not header:
        return 0
    if len(keep) != n_body:
        with atomic_write(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(header)
            w.writerows(keep)
    return len(keep)
