"""Campaigns end to end: the process pool and a Dask cluster give the same table, a killed
worker or campaign loses no finished run, a replay reproduces a run, the search finds a
world at least as bad as every sample."""

from __future__ import annotations

import json
import math
import os
import shlex
import signal
import subprocess
import sys
import time

import numpy as np
import psutil
import pytest

from vsc_force.campaigns import sweep
from vsc_force.campaigns.executors import InProcess, ProcessPool
from vsc_force.campaigns.runner import RunTask, ScenarioSource, metrics_of, run_task
from vsc_force.campaigns.summary import Acceptance, badness
from vsc_force.cli import main

ACC = Acceptance()
SHORT = {"n": 4, "duration": "0.2"}
LONG = {"n": 16, "duration": "0.2"}
SIZES = [pytest.param(SHORT, id="4-worlds"),
         pytest.param(LONG, id="16-worlds", marks=pytest.mark.slow)]
_REFERENCE: dict = {}


def _table(rows) -> list[str]:
    """The rows without what depends on the machine (wall time, worker), comparable."""
    out = []
    for r in sorted(rows, key=lambda r: (r["tag"], r["index"])):
        r = {k: v for k, v in r.items() if k not in ("wall_time", "worker")}
        out.append(json.dumps(r, sort_keys=True))
    return out


@pytest.fixture(scope="module")
def pool():
    """Two worker processes shared by the tests of this module (started once)."""
    with ProcessPool(2) as executor:
        yield executor


def reference(size, tmp_path_factory, pool):
    """The pool campaign of a size (with a short search), run once per session."""
    key = size["n"]
    if key not in _REFERENCE:
        out = tmp_path_factory.mktemp(f"pool{key}")
        _REFERENCE[key] = sweep("ums2_paper", size["n"], executor=pool, seed=3, out=out,
                                overrides=[f"duration={size['duration']}"], search=True,
                                search_budget=8, progress=False, figures=(key == 4))
    return _REFERENCE[key]


@pytest.mark.parametrize("size", SIZES)
def test_pool_and_dask_cluster_give_identical_tables(size, dask_cluster, tmp_path,
                                                     tmp_path_factory, pool):
    pool = reference(size, tmp_path_factory, pool)
    dask = sweep("ums2_paper", size["n"], scheduler=dask_cluster, seed=3, out=tmp_path,
                 overrides=[f"duration={size['duration']}"], progress=False, figures=False)
    assert len(pool.rows) == len(dask.rows) == size["n"]
    assert _table(pool.rows) == _table(dask.rows)
    assert all(r["status"] == "ok" for r in dask.rows)
    workers = {r["worker"] for r in dask.rows}
    assert len(workers) == 2 or size["n"] < 8  # both workers took part in the long one
    assert dask.summary["executor"].startswith("Dask cluster")


@pytest.mark.parametrize("size", SIZES)
def test_replaying_the_worst_run_reproduces_its_metrics(size, tmp_path, tmp_path_factory,
                                                        pool):
    campaign = reference(size, tmp_path_factory, pool)
    worst = campaign.summary["worst"][0]
    row = next(r for r in campaign.rows if r["index"] == worst["index"])
    argv = shlex.split(worst["replay"])
    assert argv[:3] == ["vsc-force", "run", "ums2_paper"]
    assert main([*argv[1:], "--out", str(tmp_path), "--quiet"]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    with np.load(tmp_path / "result.npz") as npz:
        tau = npz["tau"]
    from vsc_force.model.robot import Robot

    robot = Robot.load("ums2", gravity=[0.0, -9.8, 0.0])
    replayed = metrics_of(summary, tau, robot)
    for key, value in replayed.items():
        assert value == row[key] or (math.isnan(value) and math.isnan(row[key])), key
    assert campaign.summary["pass_rate_interval_95"][0] <= campaign.summary["pass_rate"]


@pytest.mark.parametrize("size", SIZES)
def test_search_finds_a_world_at_least_as_bad_as_every_sample(size, tmp_path_factory, pool):
    campaign = reference(size, tmp_path_factory, pool)
    found = campaign.search.worst
    worst_sample = max(badness(r, ACC) for r in campaign.rows)
    assert badness(found, ACC) >= worst_sample
    # The world found is that bad when run again from scratch, here, in this process.
    task = RunTask(ScenarioSource.of("ums2_paper"),
                   tuple(campaign.summary["base_overrides"]), 0, "check",
                   tuple(found["values"]), tuple(found["overrides"]))
    again = run_task(task)
    assert badness(again, ACC) == badness(found, ACC)
    assert campaign.summary["search"]["certificate"]["theorem2_holds"] is False
    assert campaign.summary["search"]["worst"]["replay"].startswith("vsc-force run ums2_paper")


def _sweep_process(env, out, n, extra=()):
    argv = [sys.executable, "-m", "vsc_force.cli", "sweep", "ums2_paper", "--samples",
            str(n), "--workers", "2", "--seed", "3", "--out", str(out), "--set",
            "duration=0.2", "--quiet", "--no-figures", *extra]
    return subprocess.Popen(argv, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)


def _wait_for_parts(proc, parts, k, timeout=600):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if parts.is_dir() and len(list(parts.glob("sample-*.json"))) >= k:
            return
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.05)
    raise AssertionError("the campaign made no progress")


def _snapshot(parts):
    return {p.name: p.read_bytes() for p in parts.glob("sample-*.json")}


def _pool_workers():
    return [c for c in psutil.Process().children()
            if "spawn_main" in " ".join(c.cmdline())]


def test_a_killed_worker_loses_no_finished_run(tmp_path, tmp_path_factory, pool):
    ref = reference(SHORT, tmp_path_factory, pool)
    parts = tmp_path / "parts"
    killed = []

    def kill_when_a_run_is_saved():
        deadline = time.monotonic() + 600
        while time.monotonic() < deadline and not killed:
            if parts.is_dir() and list(parts.glob("sample-*.json")):
                killed.append({p.name: p.read_bytes() for p in parts.glob("sample-*.json")})
                os.kill(_pool_workers()[0].pid, signal.SIGKILL)
            time.sleep(0.01)

    import threading

    watcher = threading.Thread(target=kill_when_a_run_is_saved)
    watcher.start()
    campaign = sweep("ums2_paper", 6, executor=pool, seed=3, out=tmp_path,
                     overrides=["duration=0.2"], progress=False, figures=False)
    watcher.join()
    assert killed, "no worker was killed"
    after = _snapshot(parts)
    assert all(after[name] == data for name, data in killed[0].items())
    assert len(after) == 6 and campaign.summary["missing"] == 0
    assert _table(campaign.rows)[:4] == _table(ref.rows)  # sample i is the same world


class _Interrupt:
    """Runs tasks here and raises KeyboardInterrupt (Ctrl-C) before the k-th."""

    def __init__(self, k):
        self.k, self.calls = k, 0

    def __call__(self, task):
        self.calls += 1
        if self.calls == self.k:
            raise KeyboardInterrupt
        return run_task(task)


def test_an_interrupted_campaign_resumes_where_it_stopped(tmp_path, tmp_path_factory, pool):
    ref = reference(SHORT, tmp_path_factory, pool)
    args = {"seed": 3, "out": tmp_path, "overrides": ["duration=0.2"], "progress": False,
            "figures": False}
    with pytest.raises(KeyboardInterrupt):
        sweep("ums2_paper", 4, executor=InProcess(_Interrupt(3)), **args)
    before = _snapshot(tmp_path / "parts")
    assert len(before) == 2
    assert (tmp_path / "runs.parquet").is_file()  # compacted on the way out
    resumed = sweep("ums2_paper", 4, executor=InProcess(), resume=True, **args)
    assert resumed.summary["runs_this_session"] == 2
    after = _snapshot(tmp_path / "parts")
    assert all(after[k] == v for k, v in before.items())
    assert _table(resumed.rows) == _table(ref.rows)


@pytest.mark.slow
def test_a_killed_worker_of_the_cli_loses_no_finished_run(tmp_path, child_env):
    n = LONG["n"]
    proc = _sweep_process(child_env, tmp_path, n)
    try:
        _wait_for_parts(proc, tmp_path / "parts", 1)
        before = _snapshot(tmp_path / "parts")
        workers = [c for c in psutil.Process(proc.pid).children()
                   if "resource_tracker" not in " ".join(c.cmdline())]
        assert workers
        os.kill(workers[0].pid, signal.SIGKILL)
        _, err = proc.communicate(timeout=900)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 0, err
    after = _snapshot(tmp_path / "parts")
    assert all(after[name] == data for name, data in before.items())
    assert len(after) == n
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["runs"] == n and summary["missing"] == 0
    if n in _REFERENCE:
        assert _table(json.loads(after[k]) for k in after) == _table(_REFERENCE[n].rows)


@pytest.mark.slow
def test_a_killed_cli_campaign_resumes_where_it_stopped(tmp_path, child_env):
    n = LONG["n"]
    proc = _sweep_process(child_env, tmp_path, n)
    try:
        _wait_for_parts(proc, tmp_path / "parts", 2)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the campaign and its workers, at once
        proc.communicate()
    before = _snapshot(tmp_path / "parts")
    assert len(before) >= 2 and all(json.loads(v)["status"] for v in before.values())
    assert not list((tmp_path / "parts").glob("sample-*.tmp"))
    resumed = sweep("ums2_paper", n, workers=2, seed=3, out=tmp_path, resume=True,
                    overrides=["duration=0.2"], progress=False, figures=False)
    assert resumed.summary["runs_this_session"] == n - len(before)
    after = _snapshot(tmp_path / "parts")
    assert len(after) == n and all(after[k] == v for k, v in before.items())
    fresh = sweep("ums2_paper", n, workers=1, seed=3, out=tmp_path / "fresh",
                  overrides=["duration=0.2"], progress=False, figures=False)
    assert _table(resumed.rows) == _table(fresh.rows)


def test_a_failed_or_slow_run_is_a_row_not_an_exception():
    source = ScenarioSource.of("ums2_paper")
    bad = run_task(RunTask(source, ("duration=0.05",), 0, "sample", (0.0,),
                           ("plant.surfaces.0.normal=[0.0, 0.0, 0.0]",)))
    assert bad["status"] == "error" and "normal" in bad["message"]
    assert math.isnan(bad["max_position_error"])
    slow = run_task(RunTask(source, ("duration=0.05",), 1, "sample", (), (), timeout=1e-6))
    assert slow["status"] == "timeout" and "timeout" in slow["message"]
    assert badness(bad, ACC) == badness(slow, ACC) == math.inf


def test_force_settle_time_leaves_the_contacts_loading_out_of_the_force_criterion():
    from vsc_force import Scenario, build_experiment, simulate
    from vsc_force.campaigns.summary import force_error_ratio, passes

    # ums2_realistic: the compliant wall starts unloaded (f_true = 0 against f_d = 40 N).
    over = ["duration=0.3", "uncertainty={}"]
    plain = simulate(build_experiment(Scenario.load("ums2_realistic", over)),
                     analyse=False).summary()
    assert "rms_true_force_error_settled" not in plain
    settled = simulate(build_experiment(Scenario.load(
        "ums2_realistic", [*over, "acceptance.force_settle_time=0.05"])),
        analyse=False).summary()
    whole, late = settled["rms_true_force_error"], settled["rms_true_force_error_settled"]
    assert whole == pytest.approx(plain["rms_true_force_error"], rel=1e-12)
    assert late < 0.5 * whole  # the first 50 ms dominate the whole run's rms
    robot = build_experiment(Scenario.load("ums2_realistic", over)).robot
    row = {"status": "ok", **metrics_of(settled, np.zeros((2, 2)), robot)}
    assert force_error_ratio(row) == pytest.approx(late / row["mean_desired_force"])
    strict = Acceptance(max_rms_force_error_ratio=0.5 * (whole + late)
                        / row["mean_desired_force"])
    assert passes(row, strict)  # judged on the settled error
    row["rms_true_force_error_settled"] = math.nan  # a run given no settling time
    assert not passes(row, strict)


def test_force_settle_time_must_not_be_negative():
    from vsc_force import Scenario
    from vsc_force.exceptions import ScenarioError

    with pytest.raises(ScenarioError, match=r"acceptance\.force_settle_time must be non-negative"):
        Scenario.load("ums2_paper", ["acceptance.force_settle_time=-1"])
