"""Campaign throughput: runs per second on 1 and 2 pool workers and a 2-worker Dask cluster.

``python benchmarks/campaign_throughput.py [--samples N] [--scenario NAME] [--out DIR]``

The same N Sobol' worlds (seed 0) on each executor, the workers' start-up included, in
the order pool 1, pool 2, Dask LocalCluster 2, pool 2 again (the repeat shows the drift).
Targets: two workers at least 1.7 times one; the Dask cluster within 15 % of
the two-process pool. Run it on an otherwise idle machine (``uptime`` is printed).
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time
from pathlib import Path

from vsc_force.campaigns import sweep


def _load() -> str:
    return f"{os.getloadavg()[0]:.2f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=32)
    parser.add_argument("--scenario", default="ums2_paper")
    parser.add_argument("--out", help="keep the campaign folders here (default: a temp dir)")
    args = parser.parse_args()
    root = Path(args.out or tempfile.mkdtemp(prefix="vsc-throughput-"))
    rows = []

    def timed(label: str, **executor) -> None:
        out = root / label
        shutil.rmtree(out, ignore_errors=True)
        t = time.perf_counter()
        sweep(args.scenario, args.samples, out=out, progress=False, figures=False,
              **executor)
        wall = time.perf_counter() - t
        rows.append((label, wall, args.samples / wall, _load()))
        print(f"{label:>12}: {wall:7.1f} s  {args.samples / wall:6.3f} runs/s  "
              f"load {rows[-1][3]}", flush=True)

    print(f"{args.samples} worlds of {args.scenario}, seed 0; load {_load()}")
    timed("pool1", workers=1)
    timed("pool2", workers=2)
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None,
                      processes=True) as cluster, Client(cluster) as client:
        timed("dask2", scheduler=client)
    timed("pool2_again", workers=2)
    rate = {label: r for label, _, r, _ in rows}
    pool2 = (rate["pool2"] + rate["pool2_again"]) / 2
    print(f"two workers / one: {pool2 / rate['pool1']:.2f} (target >= 1.7)")
    print(f"Dask 2 / pool 2: {rate['dask2'] / pool2:.2f} (target >= 0.85)")


if __name__ == "__main__":
    main()
