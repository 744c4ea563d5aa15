"""A disk cache of the bounds computed from a scenario's uncertainty box (Remark 1).

The bounds of a box cost most of a ``check`` or a short ``run`` on a 7-joint arm; they
depend only on the scenario, the robot's URDF and the code. The key is the SHA-256 of
the scenario document as loaded (every key, after ``--set``), the URDF's hash, the
package version and a hash of the package's sources, so an edit of any of them computes
them again. Files live in ``$VSC_FORCE_CACHE`` (``off`` disables the cache), else in
``$XDG_CACHE_HOME/vsc-force/bounds`` (default ``~/.cache``); an unreadable or foreign
file is ignored and recomputed.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import pickle
from pathlib import Path

from ..control.bounds import BoundsReport

ENV = "VSC_FORCE_CACHE"
"""Environment variable: the cache folder, or ``off``."""


@functools.lru_cache(maxsize=1)
def _sources_hash() -> str:
    root = Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        h.update(path.relative_to(root).as_posix().encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def cache_dir() -> Path | None:
    """The cache folder, or None when ``VSC_FORCE_CACHE=off``."""
    value = os.environ.get(ENV)
    if value == "off":
        return None
    if value:
        return Path(value)
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "vsc-force" / \
        "bounds"


def cache_key(data: dict, urdf: dict | None, extra: bytes = b"") -> str:
    """The SHA-256 key of a scenario document, its URDF and the code (module docstring).

    ``extra``: more bytes the bounds depend on (the sampled desired trajectory, which a
    table trajectory reads from a file).
    """
    from importlib.metadata import PackageNotFoundError, version

    try:
        __version__ = version("vsc-force")
    except PackageNotFoundError:  # a source tree that is not installed
        __version__ = "source"

    doc = json.dumps({"scenario": data, "urdf": urdf, "version": __version__,
                      "sources": _sources_hash(), "extra": hashlib.sha256(extra).hexdigest()},
                     sort_keys=True, default=repr)
    return hashlib.sha256(doc.encode()).hexdigest()


def load(key: str) -> BoundsReport | None:
    """The cached report of a key, or None."""
    folder = cache_dir()
    if folder is None:
        return None
    path = folder / f"{key}.pkl"
    try:
        with path.open("rb") as fh:
            report = pickle.load(fh)
    except (OSError, pickle.UnpicklingError, EOFError, AttributeError, ImportError,
            ValueError, TypeError):
        return None
    return report if isinstance(report, BoundsReport) else None


def store(key: str, report: BoundsReport) -> Path | None:
    """Write a report under its key (atomically); None when the cache is off or unwritable."""
    folder = cache_dir()
    if folder is None:
        return None
    try:
        folder.mkdir(parents=True, exist_ok=True)
        tmp = folder / f".{key}.{os.getpid()}.tmp"
        tmp.write_bytes(pickle.dumps(report))
        os.replace(tmp, folder / f"{key}.pkl")
    except OSError:
        return None
    return folder / f"{key}.pkl"
