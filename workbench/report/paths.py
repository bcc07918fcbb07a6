"""How a report names the files it was made from: never by a machine's absolute path."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

__all__ = ["shown_path"]


def shown_path(path: str | os.PathLike[str] | None) -> str:
    """A file as a report shows it: relative to the working directory when it lies under
    it (``designs/jiang2019/study.yaml`` for ``make demo``), else its file name; with the
    first 12 hex digits of its sha256 when it is a readable file, so the name still
    identifies the content. A label that is not a file (``"<dict>"``) is shown as it is.

    Parameters
    ----------
    path : str, path or None

    Returns
    -------
    str
        ``"-"`` for None.
    """
    if path is None:
        return "-"
    p = Path(path)
    try:
        data = p.read_bytes() if p.is_file() else None
    except OSError:
        data = None
    if data is None and not p.is_absolute():
        return str(path)
    try:
        shown = p.resolve().relative_to(Path.cwd().resolve()).as_posix()
    except ValueError:
        shown = p.name
    return shown if data is None else f"{shown} (sha256 {hashlib.sha256(data).hexdigest()[:12]})"
