"""Fingerprints of the built-in scenarios' runs, to show a refactoring changed no result.

    python tools/loop_fingerprint.py record before.json            # on the old tree
    python tools/loop_fingerprint.py compare before.json           # on the new tree

Each run (every built-in scenario on its own plant, and the MuJoCo engine on a few) is
simulated for ``--duration`` seconds (default each scenario's full duration) and reduced to
the SHA-256 of every recorded array's bytes, of the events and of the summary without its
wall time. ``compare`` exits 1 and names every run and key that differs: a result is
bit-identical or it is not. Run it with ``PYTHONPATH=<tree>`` to fingerprint another tree.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path

import numpy as np

MUJOCO_RUNS = ("ums2_paper", "kinova_plane", "ums2_approach")
"""Scenarios also run with ``plant.engine = "mujoco"``."""


def _digest(value) -> str:
    import vsc_force

    if isinstance(value, np.ndarray):
        data = np.ascontiguousarray(value).tobytes() + str((value.dtype, value.shape)).encode()
    else:  # the tree's own path (a URDF of robots/) is not part of a result
        tree = str(Path(vsc_force.__file__).resolve().parents[1])
        data = json.dumps(value, sort_keys=True, default=str).replace(tree, "<tree>").encode()
    return hashlib.sha256(data).hexdigest()[:16]


def fingerprint(name: str, overrides: tuple[str, ...], duration: float | None) -> dict:
    """{key: digest} of one run: its arrays, events and summary (no wall time)."""
    from vsc_force.scenarios.experiment import build_experiment
    from vsc_force.scenarios.schema import Scenario
    from vsc_force.scenarios.simulation import simulate

    experiment = build_experiment(Scenario.load(name, overrides))
    result = simulate(experiment, duration=duration, analyse=True)
    out = {f"array.{k}": _digest(v) for k, v in sorted(result.arrays.items())}
    out["events"] = _digest(result.events)
    summary = {k: v for k, v in result.summary().items() if k != "wall_time"}
    out["summary"] = _digest(summary)
    out["info"] = _digest({k: v for k, v in result.info.items() if k != "wall_time"})
    return out


def runs(names: list[str] | None) -> list[tuple[str, tuple[str, ...]]]:
    """(scenario, overrides) of every run."""
    from vsc_force.scenarios.schema import builtin_names

    names = names or builtin_names()
    out = [(name, ()) for name in names]
    out += [(name, ("plant.engine=mujoco",)) for name in MUJOCO_RUNS if name in names]
    return out


def main(argv: list[str] | None = None) -> int:
    """Record or compare; returns the exit status (1: a run differs)."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("mode", choices=("record", "compare"))
    parser.add_argument("file")
    parser.add_argument("--duration", type=float, default=None, help="[s] per run")
    parser.add_argument("--scenarios", nargs="*", default=None)
    args = parser.parse_args(argv)
    found = {}
    for name, overrides in runs(args.scenarios):
        key = " ".join((name, *overrides))
        try:
            found[key] = fingerprint(name, overrides, args.duration)
        except Exception as err:  # a run that fails is part of its fingerprint
            found[key] = {"error": f"{type(err).__name__}: {err}"}
        print(key, "error" if "error" in found[key] else "ok", flush=True)
    if args.mode == "record":
        with open(args.file, "w") as fh:
            json.dump({"duration": args.duration, "runs": found}, fh, indent=1)
        return 0
    with open(args.file) as fh:
        before = json.load(fh)
    if before["duration"] != args.duration:
        print(f"recorded with --duration {before['duration']}, compared with {args.duration}")
        return 2
    differ = [f"{run}: {k}" for run, keys in before["runs"].items() if run in found
              for k in sorted(set(keys) | set(found[run])) if keys.get(k) != found[run].get(k)]
    print("\n".join(differ) if differ else f"all {len(found)} runs bit-identical")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
