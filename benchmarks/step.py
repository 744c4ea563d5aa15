"""Controller step against the Pinocchio floor, per robot (python benchmarks/step.py).

Times, interleaved round by round in one process after a warm-up round: the Pinocchio floor
(the six Pinocchio calls of one step), the three calls the compiled step makes, the full
compiled step and the numpy step of the same controller. Prints medians, ratios and the
spread (half the interquartile range). Targets: step <= 2x floor on the Panda (stretch
1.5x), <= 3x on every robot.
"""

from __future__ import annotations

import argparse

from vsc_force.bench import DEFAULT_ROBOTS, run_bench


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", nargs="+", default=list(DEFAULT_ROBOTS))
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--json", help="write the rows as JSON")
    args = parser.parse_args()
    result = run_bench(args.robots, json_path=args.json, repeats=args.repeats, rtf_repeats=0,
                       timers=("floor", "floor_min", "step", "step_numpy"))
    worst = max((r for r in result.rows if r["ratio"] is not None), key=lambda r: r["ratio"])
    print(f"worst step/floor ratio: {worst['ratio']:.2f} ({worst['robot']}); target <= 3")
    for r in result.rows:
        if r["robot"] == "panda" and r["ratio"] is not None:
            print(f"panda step/floor ratio: {r['ratio']:.2f}; target <= 2 (stretch 1.5)")


if __name__ == "__main__":
    main()
