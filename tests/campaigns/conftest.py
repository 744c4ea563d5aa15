"""A Dask cluster on localhost for the campaign tests: a scheduler and two workers, each
its own process, on the loopback interface only."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _child_env() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(
        os.pathsep)
    return env


@pytest.fixture(scope="session")
def child_env() -> dict:
    """The environment of a child process: this worktree's vsc_force first."""
    return _child_env()


@pytest.fixture(scope="session")
def dask_cluster(tmp_path_factory):
    """The address of a scheduler with two single-threaded workers (separate processes)."""
    distributed = pytest.importorskip("distributed")
    folder = tmp_path_factory.mktemp("dask")
    info = folder / "scheduler.json"
    dask = str(Path(sys.executable).with_name("dask"))
    env = _child_env()
    logs = [open(folder / f"{name}.log", "w")  # noqa: SIM115 - closed in the finally
            for name in ("scheduler", "w1", "w2")]
    procs = [subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", "0",
                               "--no-dashboard", "--scheduler-file", str(info)],
                              env=env, stdout=logs[0], stderr=subprocess.STDOUT)]
    try:
        deadline, address = time.monotonic() + 120, None
        while address is None and time.monotonic() < deadline:
            time.sleep(0.2)
            try:  # the file appears before its content
                address = json.loads(info.read_text())["address"]
            except (OSError, ValueError, KeyError):
                continue
        assert address, "the Dask scheduler did not start"
        for log in logs[1:]:
            procs.append(subprocess.Popen(
                [dask, "worker", address, "--host", "127.0.0.1", "--nthreads", "1",
                 "--nworkers", "1", "--no-dashboard", "--memory-limit", "0"],
                env=env, stdout=log, stderr=subprocess.STDOUT, cwd=folder))
        with distributed.Client(address, timeout=60) as client:
            client.wait_for_workers(2, timeout=300)
        yield address
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()
        for log in logs:
            log.close()
