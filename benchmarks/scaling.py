"""Step and plant cost against nv over the generated chains (python benchmarks/scaling.py).

The chains have nv = 2, 4, 8, 16, 32 revolute joints (``vsc_force.model.chains.chain_urdf``).
Prints the table and the least-squares exponent p of cost ∝ nv^p for the floor, the
compiled step, the numpy step and the plant sample. Target: the step grows no faster than
about nv².
"""

from __future__ import annotations

import argparse

from vsc_force.bench import CHAIN_SIZES, run_bench


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", nargs="+", type=int, default=list(CHAIN_SIZES))
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--json", help="write the rows as JSON")
    args = parser.parse_args()
    result = run_bench([f"chain{n}" for n in args.sizes], json_path=args.json,
                       repeats=args.repeats, rtf_repeats=0)
    p = result.fit.get("step_us_exponent")
    if p is not None:
        print(f"step cost exponent p = {p:.2f} (target: about 2 or less)")


if __name__ == "__main__":
    main()
