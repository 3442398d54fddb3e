"""Output paths of the command lines, checked before any work: a run must not compute for an hour and
then fail to write its file. Shared by ``python -m solver`` and the ``analysis`` commands."""

from __future__ import annotations

import os
from pathlib import Path


def output_problem(path: str | os.PathLike, folder: bool = False, example: str = "out.nc") -> str | None:
    """What stops ``path`` from being written at the end, or None. A file is wanted (``folder`` False)
    where an existing folder stands, a folder where a file stands, or the folder that would hold it
    cannot be made or written. The folder is made here, as the writers would make it."""
    p = Path(path)
    if folder and p.exists() and not p.is_dir():
        return f"{path} is a file, not a folder: give a folder for the output files"
    if not folder and p.is_dir():
        return f"{path} is a folder: give the file to write, e.g. {p / example}"
    where = p if folder else p.parent
    try:
        where.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        return f"{path}: cannot make the folder {where}: {exc.strerror}"
    if not os.access(where, os.W_OK):
        return f"{path}: the folder {where} is not writable; choose another place"
    return None
