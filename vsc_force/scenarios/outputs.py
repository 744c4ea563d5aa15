"""Output paths: checked before any work is done, written atomically.

``vsc-force run --out``, ``check --json``, ``bench --json``, ``demo --out`` and
``view --html`` check their destination first (:func:`output_dir`, :func:`output_file`), so
that a long simulation is never thrown away for a bad path, and write each file through
:func:`write_atomic` (a temporary file in the same folder, then ``os.replace``), so that a
reader never sees a half-written result.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from ..exceptions import OutputError


def _blocking_file(path: Path) -> Path | None:
    """The first existing non-folder on the way to ``path`` (itself excluded), if any."""
    for parent in reversed(path.parents):
        if parent.exists() and not parent.is_dir():
            return parent
    return None


def _probe(folder: Path, what: str, path: Path) -> None:
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".vsc-force-probe-"):
            pass
    except OSError as err:
        reason = err.strerror or type(err).__name__
        raise OutputError(f"{what} {str(path)!r}: cannot write into {str(folder)!r} "
                          f"({reason})") from None


def output_dir(path: str | os.PathLike, what: str = "--out") -> Path:
    """Check (and create) an output folder before the work that fills it.

    Args:
        path: The folder; created with its parents when missing.
        what: The option or argument, as the message names it.

    Raises:
        OutputError: It is an existing file, lies under a file, or is not writable.
    """
    path = Path(path).expanduser()
    if path.exists() and not path.is_dir():
        raise OutputError(f"{what} {str(path)!r}: is an existing file, not a folder; give a "
                          "folder (it is created when missing)")
    blocker = _blocking_file(path)
    if blocker is not None:
        raise OutputError(f"{what} {str(path)!r}: {str(blocker)!r} is a file, so no folder "
                          "can be made under it")
    _probe(path, what, path)
    return path


def output_file(path: str | os.PathLike, what: str = "--json") -> Path:
    """Check an output file's destination (creating missing parent folders).

    An existing file is overwritten (atomically, by :func:`write_atomic`).

    Raises:
        OutputError: It is an existing folder, lies under a file, or its folder is not
            writable.
    """
    path = Path(path).expanduser()
    if path.is_dir():
        raise OutputError(f"{what} {str(path)!r}: is a folder; give a file name")
    blocker = _blocking_file(path)
    if blocker is not None:
        raise OutputError(f"{what} {str(path)!r}: {str(blocker)!r} is a file, so no file "
                          "can be made under it")
    _probe(path.parent, what, path)
    return path


def write_atomic(path: str | os.PathLike, data: str | bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file in its folder and ``os.replace``."""
    path = Path(path)
    mode = "wb" if isinstance(data, bytes) else "w"
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, mode, **({} if mode == "wb" else {"encoding": "utf-8"})) as fh:
            fh.write(data)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path
