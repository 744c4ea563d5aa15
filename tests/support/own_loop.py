"""The README's own-loop snippet, run as written or with a spiky reading."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

README = Path(__file__).resolve().parents[2] / "README.md"
STEP = "    tau = controller.step(k * dt, q, v, f)"
READ = "    f = controller.force_reading(q, F)"


def snippet() -> str:
    """The README's second Python block."""
    return re.findall(r"```python\n(.*?)```", README.read_text(encoding="utf-8"), re.S)[1]


def spikes(n: int, dt: float, rate: float = 2.0, size: float = 500.0,
           seed: int = 0) -> np.ndarray:
    """Additive spikes of ``size`` [N] at Poisson times of ``rate`` per second (n samples)."""
    rng = np.random.default_rng(seed)
    out = np.zeros(n + 1)
    out[rng.random(n + 1) < rate * dt] = size
    return out


def run_snippet(spike: np.ndarray | None = None, edit: dict | None = None) -> dict:
    """Run the snippet, recording max |e_p| [m] over every sample; returns its namespace.

    ``spike[k]`` is added to the reading of sample k + 1; ``edit`` replaces text first.
    """
    code = snippet()
    for old, new in (edit or {}).items():
        assert old in code, old
        code = code.replace(old, new)
    assert STEP in code and READ in code
    track = "\n    _track.append(float(np.max(np.abs(controller.log.e_p))))"
    code = code.replace(STEP, STEP + track)
    if spike is not None:
        code = code.replace(READ, READ + " + _spike[k]")
    code = code.replace("print(", "_print(")
    env = {"_track": [], "_spike": spike, "_print": lambda *a, **k: None}
    exec(compile(code, str(README), "exec"), env)
    env["max_e_p"] = max(env["_track"])
    return env
