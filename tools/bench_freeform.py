"""The compiled step's cost with a heightfield estimate against the Pinocchio floor.

    python tools/bench_freeform.py

Times the controller step of ``panda_freeform`` (a 16 x 16 scanned heightfield as the
estimate) and of ``panda_tilted_plane`` (a plane), interleaved, with the timers of
``vsc-force bench`` (``vsc_force.bench``): step / floor is the ratio the bench reports.
"""

from vsc_force import bench

bench.ARM_SCENARIOS["panda_freeform"] = "panda_freeform"
cases = [bench.load_case(name, ".") for name in ("panda", "panda_freeform")]
rows = bench.measure(cases, repeats=7, rtf_repeats=0, timers=("floor", "step"))
for row in rows:
    print(f"{row['robot']:16s} floor {row['floor_us']:.2f} us, step {row['step_us']:.2f} us, "
          f"step/floor {row['ratio']:.2f} ({row['path']})")
