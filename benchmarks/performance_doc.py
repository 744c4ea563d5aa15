"""Rerun every measurement of docs/performance.md and write its tables (one command).

    python benchmarks/performance_doc.py

runs, in one process, on the thread's CPU time where the text says so:

1. ``vsc-force bench`` over every robot and chain (7 rounds), the JSON and the figure in
   ``docs/figures/performance/`` (``bench.json``, ``step_time.png``);
2. the compiled step's per-call breakdown on the UMS-2 and the Panda
   (:mod:`vsc_force.bench.breakdown`);
3. the Panda's latency tail over 10⁵ steps, GC as it is and frozen
   (:mod:`vsc_force.bench.latency`, ``latency.png``);

and replaces the text between each ``<!-- measured:NAME -->`` and
``<!-- /measured:NAME -->`` marker of docs/performance.md with the new tables. Takes
10-25 minutes on two shared cores. ``--quick`` runs fewer rounds (a check of the script,
not numbers for the docs).
"""

from __future__ import annotations

import argparse
import io
import json
import re
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "performance.md"
FIGURES = ROOT / "docs" / "figures" / "performance"


def replace_section(text: str, name: str, body: str) -> str:
    """``text`` with the part between the markers of ``name`` replaced by ``body``."""
    pattern = re.compile(rf"(<!-- measured:{name} -->\n).*?(<!-- /measured:{name} -->)",
                         re.DOTALL)
    if not pattern.search(text):
        raise SystemExit(f"docs/performance.md has no marker pair for {name!r}")
    return pattern.sub(lambda m: m.group(1) + body.rstrip() + "\n" + m.group(2), text)


def _commit() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, text=True,
                              capture_output=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="few rounds (not for the docs)")
    args = ap.parse_args()
    sys.path.insert(0, str(Path(__file__).parent))
    from plot import plot

    from vsc_force.bench import load_case, machine_info, run_bench
    from vsc_force.bench.breakdown import format_breakdown, step_breakdown
    from vsc_force.bench.latency import format_latency, measure_latency, plot_latency

    FIGURES.mkdir(parents=True, exist_ok=True)
    repeats, steps = (2, 5000) if args.quick else (7, 100_000)
    table = io.StringIO()
    result = run_bench(json_path=FIGURES / "bench.json", repeats=repeats, out=table)
    print(table.getvalue(), flush=True)
    plot(json.loads((FIGURES / "bench.json").read_text()), FIGURES / "step_time.png")
    with tempfile.TemporaryDirectory() as tmp:
        breakdown = [step_breakdown(load_case(robot, tmp), rounds=5 if args.quick else 21)
                     for robot in ("ums2", "panda")]
    print(format_breakdown(breakdown), flush=True)
    latency = measure_latency("panda", steps=steps, repeats=1 if args.quick else 3)
    plot_latency(latency, FIGURES / "latency.png")
    print(format_latency(latency), flush=True)
    m = machine_info()
    machine = (f"Machine: {m['cpu']} ({m['cpus']} CPUs, shared with other jobs), "
               f"{m['system']}, Python {m['python']}, Pinocchio {m['pinocchio']}, numpy "
               f"{m['numpy']}, numba {m['numba']}; commit {_commit()}"
               f"{' (quick run)' if args.quick else ''}.")
    text = DOC.read_text()
    lines = table.getvalue().rstrip().splitlines()
    text = replace_section(text, "bench", "\n".join(
        [machine, "", "```", *[ln for ln in lines if not ln.startswith(("machine:", "wrote"))],
         "```"]))
    text = replace_section(text, "breakdown", format_breakdown(breakdown))
    text = replace_section(text, "latency", "```\n" + format_latency(latency) + "\n```")
    DOC.write_text(text)
    (FIGURES / "latency.json").write_text(json.dumps(
        {k: v for k, v in latency.items() if k != "samples"}, indent=2) + "\n")
    (FIGURES / "breakdown.json").write_text(json.dumps(breakdown, indent=2) + "\n")
    print(f"wrote {DOC.relative_to(ROOT)} ({len(result.rows)} robots)")


if __name__ == "__main__":
    main()
