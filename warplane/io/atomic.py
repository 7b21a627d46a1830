"""Atomic file writes: a temporary file in the target's directory, fsync, then ``os.replace``.

A reader (or a crash at any moment) sees either the old file or the complete new one, never a
half-written file.  On any error the temporary file is removed and the old file is left as it was.
"""

from __future__ import annotations

import contextlib
import os
import re
import stat
import tempfile
import warnings
from pathlib import Path
from typing import IO, Iterator

__all__ = ["atomic_write", "atomic_write_bytes", "atomic_write_text", "file_mode", "fsync_path", "fsync_directory",
           "leftover_temporaries"]

# Temporary names of warplane's writers (tempfile.mkstemp: 8 characters of [a-z0-9_]):
#   atomic_write:               .<target>.<8>.tmp
#   render.MovieWriter:         .<target>.<8>.part.<mp4|gif>   (<target> ends in the same suffix)
#   io.truncate_trajectory:     .<target>.truncate.tmp
_ATOMIC_RE = re.compile(r"^\.(?P<target>.+)\.[a-z0-9_]{8}\.tmp$")
_MOVIE_RE = re.compile(r"^\.(?P<target>.+\.(?P<ext>mp4|gif))\.[a-z0-9_]{8}\.part\.(?P=ext)$")
_TRUNCATE_RE = re.compile(r"^\.(?P<target>.+)\.truncate\.tmp$")


def fsync_directory(directory: str | os.PathLike) -> None:
    """fsync a directory so that a rename inside it is durable (no-op where unsupported)."""
    try:
        fd = os.open(os.fspath(directory), os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def fsync_path(path: str | os.PathLike) -> None:
    """Flush a file's written data to disk (the file may be open elsewhere, e.g. by the GSD writer)."""
    fd = os.open(os.fspath(path), os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def file_mode(path: str | os.PathLike) -> int:
    """The permission bits a file written to ``path`` gets: those of the file already there (a
    rewrite keeps them, e.g. 0600 of a file made under umask 077), else the usual ``0666 & ~umask``."""
    try:
        return stat.S_IMODE(os.stat(path).st_mode)
    except OSError:
        return 0o666 & ~_umask()


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike, mode: str = "wb", encoding: str | None = None,
                 newline: str | None = None) -> Iterator[IO]:
    """Context manager yielding a file object; on a clean exit the data replaces ``path`` atomically.

    The data goes to a temporary ``.<name>.<random>.tmp`` in the same directory, is fsync'ed and
    renamed over ``path``; on an exception the temporary file is removed and ``path`` is untouched.
    The new file keeps the mode of the file it replaces (:func:`file_mode`).

    Parameters
    ----------
    path : str or os.PathLike
        The target file.
    mode : {"wb", "w"}, default "wb"
        Binary or text.
    encoding : str or None, default None
        Text encoding for ``mode="w"``; None: utf-8.  Ignored for "wb".
    newline : str or None, default None
        Newline translation for ``mode="w"``, as for :func:`open`.  Ignored for "wb".

    Yields
    ------
    file object
    """
    if mode not in ("wb", "w"):
        raise ValueError(f"atomic_write mode must be 'wb' or 'w', got {mode!r}")
    path = Path(path)
    directory = path.parent if str(path.parent) else Path(".")
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=directory)
    try:
        os.chmod(tmp, file_mode(path))  # mkstemp creates 0600: the old file's mode, or the usual one
        if mode == "w":
            fh = os.fdopen(fd, "w", encoding=encoding or "utf-8", newline=newline)
        else:
            fh = os.fdopen(fd, "wb")
        with fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    fsync_directory(directory)


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Replace ``path`` atomically with ``data`` (see :func:`atomic_write`).

    .. deprecated:: 0.1.0
        Nothing in warplane calls it; it issues a ``DeprecationWarning`` and will be removed.  Use
        ``with atomic_write(path, "wb") as fh: fh.write(data)``.

    Parameters
    ----------
    path : str or os.PathLike
        The target file.
    data : bytes
        The new content.
    """
    warnings.warn("warplane.io.atomic_write_bytes is deprecated (no caller in warplane): use "
                  "'with atomic_write(path, \"wb\") as fh: fh.write(data)'", DeprecationWarning, stacklevel=2)
    with atomic_write(path, "wb") as fh:
        fh.write(data)


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """Replace ``path`` atomically with ``text``, UTF-8 encoded (see :func:`atomic_write`).

    Parameters
    ----------
    path : str or os.PathLike
        The target file.
    text : str
        The new content.
    """
    with atomic_write(path, "w") as fh:
        fh.write(text)


def leftover_temporaries(directory: str | os.PathLike, targets=None, movies: bool = False) -> list[Path]:
    """Temporary files that warplane's own writers left in ``directory`` when they were killed
    (kill -9, a power cut): ``.<target>.<random>.tmp`` of :func:`atomic_write` and
    ``.<target>.truncate.tmp`` of :func:`warplane.io.truncate_trajectory` for a target named in
    ``targets`` (None: any target), and with ``movies`` the ``.<name>.mp4.<random>.part.mp4`` (or .gif)
    files of :class:`warplane.render.MovieWriter`.  Nothing else matches; nothing is removed here."""
    directory = Path(directory)
    if not directory.is_dir():
        return []
    wanted = None if targets is None else {str(t) for t in targets}
    found = []
    for entry in sorted(directory.iterdir()):
        if not entry.name.startswith(".") or not entry.is_file() or entry.is_symlink():
            continue
        m = _ATOMIC_RE.match(entry.name) or _TRUNCATE_RE.match(entry.name)
        if m is not None and (wanted is None or m.group("target") in wanted):
            found.append(entry)
        elif movies and _MOVIE_RE.match(entry.name):
            found.append(entry)
    return found
