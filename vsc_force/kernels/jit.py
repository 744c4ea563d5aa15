"""Whether the compiled paths may be used: numba installed and not switched off.

``numba`` is the optional extra ``fast`` (``pip install "vsc-force[fast]"``). Without it,
or with the environment variable ``VSC_FORCE_NO_JIT=1``, every controller uses the numpy
path of :meth:`vsc_force.controller.VscController.step` and every plant the numpy path
of :class:`vsc_force.plant.Plant`. numba is imported only when a controller or a plant
asks, so that ``import vsc_force`` stays quick (:class:`LazyKernels`), and its on-disk
cache is keyed by a hash of the shared kernel sources (:func:`kernel_cache_dir`).
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
from collections.abc import Sequence
from contextlib import contextmanager
from pathlib import Path

NO_JIT_VARIABLE = "VSC_FORCE_NO_JIT"
"""Environment variable that, set to anything but ``""``, ``"0"``, ``"false"`` or
``"no"``, turns the compiled controller step and plant off (read whenever one is built)."""


def jit_disabled_by_environment() -> bool:
    """Whether ``VSC_FORCE_NO_JIT`` asks for the numpy path."""
    value = os.environ.get(NO_JIT_VARIABLE, "").strip().lower()
    return value not in ("", "0", "false", "no")


def jit_available() -> tuple[bool, str]:
    """(True, "") when the compiled paths can be used, else (False, the reason)."""
    if jit_disabled_by_environment():
        return False, f"{NO_JIT_VARIABLE} is set"
    try:
        found = importlib.util.find_spec("numba") is not None
    except (ImportError, ValueError):
        found = False
    if not found:
        return False, 'numba is not installed (pip install "vsc-force[fast]")'
    return True, ""


# ---------------------------------------------------------------- compilation and cache
_HASHED = ("primitives.py", "layout.py", "plant_layout.py", "plant_solve.py", "rk4.py",
           "trajectory_kernels.py", "step_kernels.py")
"""The kernel modules whose functions or constants are compiled into kernels of other
files (numba notices a change of a kernel's own file by itself)."""


def kernel_sources_hash(sources: Sequence[bytes] | None = None) -> str:
    """SHA-256 prefix of the shared kernel sources (the files of ``_HASHED``).

    numba's ``cache=True`` checks only the source of the file that defines a function,
    not of the functions it calls from other files: this hash is put in the cache
    directory of every kernel (:func:`kernel_cache_dir`), so that a change of the shared
    sources can never load a stale compiled kernel.

    Args:
        sources: The files' bytes (for tests); default the installed files.
    """
    if sources is None:
        sources = [(Path(__file__).parent / name).read_bytes() for name in _HASHED]
    digest = hashlib.sha256()
    for data in sources:
        digest.update(len(data).to_bytes(8, "little"))
        digest.update(data)
    return digest.hexdigest()[:16]


def _writable(path: Path) -> bool:
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = path / f".probe-{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError:
        return False
    return True


def kernel_cache_dir(digest: str | None = None) -> Path:
    """The numba cache directory of the kernels: one per :func:`kernel_sources_hash`.

    Under ``NUMBA_CACHE_DIR`` when set, else next to the kernels (``__pycache__``), else
    in the user's cache folder.
    """
    digest = digest or kernel_sources_hash()
    bases = [Path(os.environ["NUMBA_CACHE_DIR"])] if os.environ.get("NUMBA_CACHE_DIR") else []
    bases += [Path(__file__).parent / "__pycache__",
              Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "vsc-force"]
    for base in bases:
        path = base / f"numba-{digest}"
        if _writable(path):
            return path
    return Path(bases[-1]) / f"numba-{digest}"


@contextmanager
def _cache_dir(numba_config, path: Path):
    """The numba CACHE_DIR set to ``path`` while dispatchers are created (then restored)."""
    old = numba_config.CACHE_DIR
    numba_config.CACHE_DIR = str(path)
    try:
        yield
    finally:
        numba_config.CACHE_DIR = old


class LazyKernels:
    """The functions of one kernel module, compiled by numba only when asked.

    Decorate module-level functions with the instance (``@kernels`` or
    ``@kernels(inline="always")``); until :meth:`compile` they stay plain Python, so that
    importing the module does not import numba. :meth:`compile` replaces each in the
    module's namespace by a numba dispatcher (``cache=True``) whose cache lives in
    :func:`kernel_cache_dir`.

    Args:
        namespace: The module's ``globals()``.
    """

    def __init__(self, namespace: dict):
        self._namespace = namespace
        self._marked: dict[str, dict] = {}
        self.compiled = False

    def __call__(self, fn=None, **options):
        """Mark ``fn`` for compilation with numba.njit ``options``."""
        if fn is None:
            return lambda f: self(f, **options)
        self._marked[fn.__name__] = options
        return fn

    def compile(self, signatures: dict[str, str] | None = None) -> None:
        """Replace every marked function by its numba dispatcher (once).

        Args:
            signatures: Entry points compiled now for these numba signatures only and
                locked (other argument types then raise TypeError).
        """
        if self.compiled:
            return
        import numba

        ns = self._namespace
        with _cache_dir(numba.config, kernel_cache_dir()):
            for name, options in self._marked.items():
                fn = getattr(ns[name], "py_func", ns[name])
                ns[name] = numba.njit(cache=True, error_model="numpy", nogil=True,
                                      **options)(fn)
        for name, signature in (signatures or {}).items():
            ns[name].compile(signature)
            ns[name].disable_compile()
        self.compiled = True
