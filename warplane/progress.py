"""Progress output of the command line and the sweeps: a tqdm bar on a terminal, plain lines elsewhere.

On a terminal :func:`progress_bar` is a :class:`tqdm.tqdm` bar, redrawn in place.  Where the output
is not a terminal (a log file, a pipe, a batch job's output) a redrawn bar writes one update per
refresh -- hundreds for a long sweep -- so there :class:`LineProgress` writes one line each time the
count crosses another ``every`` fraction of the total (default 5 %) and one at the end.
"""

from __future__ import annotations

import sys
import time
from typing import IO, Any, Iterable

__all__ = ["LineProgress", "progress_bar"]


def _is_terminal(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError, OSError):
        return False


class LineProgress:
    """A progress counter that writes plain lines: ``desc: 35% (2240/6400 step), 12 s, 187 step/s, ~22 s left``.

    Parameters
    ----------
    iterable : iterable or None, default None
        Items to yield while counting them (as ``tqdm(iterable)``); None: count with :meth:`update`.
    total : int or None, default None
        The count at the end; None: ``len(iterable)`` where it has one, else lines at the end only.
    desc : str, default ""
        Written at the start of each line.
    unit : str, default "it"
        The unit of the count.
    initial : int, default 0
        The count already done (a resumed run): lines start from there.
    file : file object or None, default None
        Where the lines go; None: ``sys.stderr``.
    every : float, default 0.05
        A line each time the count crosses another multiple of ``every`` of the total.
    """

    def __init__(self, iterable: Iterable | None = None, total: int | None = None, desc: str = "",
                 unit: str = "it", initial: int = 0, file: IO | None = None, every: float = 0.05):
        if total is None and iterable is not None and hasattr(iterable, "__len__"):
            total = len(iterable)
        self.iterable, self.total, self.desc, self.unit = iterable, total, desc or "", unit
        self.n = int(initial)
        self.file = file if file is not None else sys.stderr
        self.every = float(every)
        self.postfix = ""
        self._start_n = self.n
        self._t0 = time.monotonic()
        self._shown = self._bucket(self.n)
        self._written = self.n        # the count of the last line written (none yet: the start)
        self._closed = False

    def _bucket(self, n: int) -> int:
        if not self.total:
            return 0
        return int(min(n, self.total) / self.total / self.every + 1e-9)

    def _line(self) -> str:
        elapsed = time.monotonic() - self._t0
        done = f"{self.n}/{self.total}" if self.total else f"{self.n}"
        pct = f"{100.0 * min(self.n, self.total) / self.total:.0f}% " if self.total else ""
        text = f"{self.desc + ': ' if self.desc else ''}{pct}({done} {self.unit}), {elapsed:.0f} s"
        rate = (self.n - self._start_n) / elapsed if elapsed > 0 else 0.0
        if rate > 0:
            text += f", {rate:.3g} {self.unit}/s"
        if self.total and rate > 0 and self.n < self.total:
            text += f", ~{(self.total - self.n) / rate:.0f} s left"
        return text + (f", {self.postfix}" if self.postfix else "")

    def _write(self) -> None:
        self._written = self.n
        try:
            print(self._line(), file=self.file, flush=True)
        except (OSError, ValueError):    # a closed or broken output: progress is not worth failing for
            pass

    def update(self, n: int = 1) -> None:
        """Add ``n`` to the count; a line when it crossed another ``every`` of the total."""
        self.n += int(n)
        bucket = self._bucket(self.n)
        if bucket > self._shown:
            self._shown = bucket
            self._write()

    def set_postfix_str(self, text: str = "", refresh: bool = True) -> None:
        """Text added at the end of the following lines (as tqdm's)."""
        self.postfix = str(text)

    def close(self) -> None:
        """A last line with the final count, unless the last line written has it (idempotent)."""
        if not self._closed:
            self._closed = True
            if self.n != self._written:
                self._write()

    def __iter__(self):
        try:
            for item in self.iterable:
                yield item
                self.update(1)
        finally:
            self.close()

    def __enter__(self) -> "LineProgress":
        return self

    def __exit__(self, *exc) -> bool:
        self.close()
        return False


def progress_bar(iterable: Iterable | None = None, *, total: int | None = None, desc: str = "", unit: str = "it",
                 initial: int = 0, disable: bool = False, file: IO | None = None, **tqdm_options: Any):
    """A progress counter for ``total`` units: a :class:`tqdm.tqdm` bar when ``file`` (default
    ``sys.stderr``) is a terminal or ``disable`` is true (then it shows nothing), else a
    :class:`LineProgress` writing a line every 5 % of the total.  ``tqdm_options`` go to tqdm only.

    Returns
    -------
    tqdm.tqdm or LineProgress
        Either has ``update(n)``, ``set_postfix_str(text)``, ``close()`` and iterates over ``iterable``.
    """
    stream = file if file is not None else sys.stderr
    if disable or _is_terminal(stream):
        from tqdm import tqdm

        return tqdm(iterable, total=total, desc=desc, unit=unit, initial=initial, disable=disable, file=stream,
                    **tqdm_options)
    return LineProgress(iterable, total=total, desc=desc, unit=unit, initial=initial, file=stream)
