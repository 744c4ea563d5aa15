"""Real-time factor of each robot's scenario, without the viewer (python benchmarks/rtf.py).

Simulated seconds per wall second of ``vsc_force.simulate`` (controller and plant,
without the a-priori analysis), over the first ``--duration`` seconds of each scenario
(default: the whole scenario; the arms' built-in scenarios, for the chains a plane under
the tip), median of ``--repeats`` runs interleaved across the robots.
"""

from __future__ import annotations

import argparse

from vsc_force.bench import DEFAULT_ROBOTS, run_bench


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", nargs="+", default=list(DEFAULT_ROBOTS))
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--duration", type=float, default=None,
                        help="simulated seconds per run (default and cap: the scenario's)")
    parser.add_argument("--json", help="write the rows as JSON")
    args = parser.parse_args()
    run_bench(args.robots, json_path=args.json, repeats=1, timers=(),
              rtf_duration=args.duration, rtf_repeats=args.repeats)


if __name__ == "__main__":
    main()
