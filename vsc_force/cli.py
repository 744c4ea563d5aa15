"""The ``vsc-force`` command line.

Commands: ``list``, ``show``, ``check``, ``run``, ``pose``, ``demo``, ``view`` (and
``bench``). Every
error the library raises on purpose is printed as one line ``vsc-force: error: ...`` and the
command exits with status 2; ``check`` exits with status 3 (:data:`CHECK_FAILED`) when an
assumption of the paper fails (Eq. 20, Theorem 1's bounds, a pull on a unilateral contact),
with its warnings and failures on stderr; ``run`` exits with status 4
(:data:`APPROACH_FAILED`) when an ``[approach]`` found no contact.
"""

from __future__ import annotations

import argparse
import json
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .exceptions import VscForceError

CHECK_FAILED = 3
"""Exit status of ``vsc-force check`` when an assumption fails."""
APPROACH_FAILED = 4
"""Exit status of ``vsc-force run`` when an ``[approach]`` run found no contact."""


def _progress_printer(label: str, after: float = 3.0):
    """A progress callback: a tqdm bar on stderr (at once on a TTY, else after ``after`` s)."""
    state: dict = {"bar": None, "start": time.perf_counter()}

    def report(t: float, duration: float) -> None:
        bar = state["bar"]
        if bar is None:
            if not (sys.stderr.isatty() or time.perf_counter() - state["start"] > after):
                return
            from tqdm import tqdm

            fmt = "{desc}: {percentage:3.0f}% |{bar}| t = {n:.3f} / {total:g} s [{elapsed}]"
            bar = state["bar"] = tqdm(total=duration, desc=label, file=sys.stderr,
                                      bar_format=fmt)
        bar.n = min(float(t), duration)
        bar.refresh()
        if t >= duration:
            bar.close()

    return report


def _fmt(value, unit: str = "", scale: float = 1.0, digits: int = 4) -> str:
    if value is None:
        return "n/a"
    return f"{value * scale:.{digits}g}{unit}"


def print_summary(summary: dict, out=None) -> None:
    """Print the short summary of a run: the true force first, then the reading's.

    The reaching time (Eq. 26) and Theorem 2 lines belong to the VSC law only.
    """
    out = sys.stdout if out is None else out
    s = summary
    kind = s.get("controller_kind", "vsc")
    fractions = [x for x in (s.get("torque_saturation"), s.get("torque_saturated_fraction"))
                 if isinstance(x, int | float)]
    sat = max(fractions) if fractions else None
    lines = [
        f"scenario {s['scenario']}: {s['duration']:g} s at {1e3 * s['sample_time']:g} ms "
        f"({kind}), wall time {s['wall_time']:.2f} s"
        + (f" (+ bounds {s['bounds_time']:.2f} s"
           f"{', from the cache' if s.get('bounds_cached') else ''})"
           if s.get("bounds_time") is not None else ""),
    ]
    if "rms_true_force_error" in s or "max_true_force_error" in s:
        lines.append(f"  true force error  rms {_fmt(s.get('rms_true_force_error'), ' N')}, "
                     f"max {_fmt(s.get('max_true_force_error'), ' N')}; min true force "
                     f"{_fmt(s.get('min_true_force'), ' N')}")
    lines += [
        f"  position error  max {_fmt(s['max_abs_position_error'], ' mm', 1e3)}, after "
        f"reaching {_fmt(s['max_abs_position_error_after_reaching'], ' mm', 1e3)}, rms "
        f"{_fmt(s['rms_position_error'], ' mm', 1e3)}",
        f"  reading error   max {_fmt(s['max_abs_force_error'], ' N')}, rms "
        f"{_fmt(s['rms_force_error'], ' N')}; min reading {_fmt(s['min_force'], ' N')}",
        f"  contact lost {s['contact_lost']}, events {len(s['events'])}, max |Phi| "
        f"{_fmt(s['max_constraint_residual'], ' m', 1, 3)}"
        + (f", torque saturated {100 * sat:.3g} % of samples" if sat is not None else ""),
    ]
    if kind == "vsc":
        lines.append(f"  reaching time {_fmt(s['reaching_time'], ' s')} (bound Eq. 26: "
                     f"{_fmt(s['reaching_time_bound'], ' s')})")
        cert = s.get("contact_certificate")
        if cert:
            lines.append(f"  Theorem 2: {'holds' if cert['holds'] else 'not certified'} "
                         f"(c6 = {cert['c6']:.4g}, c5_max = {_fmt(cert['c5_max'], ' N')})")
    print("\n".join(lines), file=out)


def print_check(report, name: str, out=None) -> None:
    """Print configured against computed bounds and the certificates."""
    out = sys.stdout if out is None else out
    d = report.as_dict()
    conf, comp = d["bounds_configured"], d["bounds_computed"]
    rows = []
    if d.get("coordinates"):
        rows.append(f"scenario {name}: r = [{', '.join(d['coordinates'])}]")
    rows += [f"scenario {name}: robust bounds (Eq. 14, 20)",
            f"  {'bound':<9}{'configured':>12}{'computed':>12}"]
    for key in comp:
        c = "-" if conf is None else f"{conf[key]:.4g}"
        rows.append(f"  {key:<9}{c:>12}{comp[key]:>12.4g}")
    a = d["analysis"]
    rows.append(f"  computed over {a['world_samples']} world samples x {a['time_samples']} "
                f"trajectory samples; k_r' = {a['k_r_min']:.4g}, k_r'' = {a['k_r_max']:.4g}")
    rows.append(f"Eq. (20): gamma = {d['bounds_used']['gamma']:.4g} < 1 and covers the "
                f"computed {comp['gamma']:.4g}: {'yes' if d['gamma_ok'] else 'NO'}")
    r = d["reaching"]
    rows.append(f"Eq. (26): reaching time t_r <= {r['t_r']:.4g} s (||s(0)|| = "
                f"{r['s0_norm']:.4g}, c3 = {r['c3']:.4g} 1/s, c4 = {r['c4']:.4g}, "
                f"V0 = {r['V0']:.4g})")
    c = d["contact_certificate"]
    rows.append(f"Theorem 2: {'HOLDS' if c['holds'] else 'not certified'}: c6 = "
                f"{c['c6']:.4g}, c5_max = {_fmt(c['c5_max'], ' N')}; {c['reason']}")
    rows.append(f"J_q: worst condition number {a['worst_condition']:.4g} at t = "
                f"{a['worst_condition_time']:.3g} s")
    st = d.get("start") or {}
    if st:
        rows.append(f"start: q0 = {np.round(st['q'], 4).tolist()}, contact point "
                    f"{np.round(st['point'], 4).tolist()} m, Psi(q0) = "
                    f"{np.round(st['psi'], 4).tolist()}")
    rows += [f"note: {n}" for n in d.get("notes", [])]
    for w in d["warnings"]:
        rows.append(f"warning: {w}")
    for f in d.get("failures", []):
        rows.append(f"FAILS: {f}")
    print("\n".join(rows), file=out)


def _cmd_list(args) -> int:
    from .scenarios.schema import Scenario, builtin_names

    for name in builtin_names():
        sc = Scenario.load(name)
        print(f"{name:<24} {sc.data.get('description', '')}")
    return 0


def _load(args):
    from .scenarios.experiment import build_experiment
    from .scenarios.schema import Scenario

    scenario = Scenario.load(args.scenario, args.set or [])
    if not getattr(args, "quiet", False):
        _announce_compile()
    return scenario, build_experiment(scenario)


def _kernels_cached() -> bool:
    """Whether numba's disk cache holds the kernels (a ``.nbi`` newer than each module).

    The cache is the folder of the current kernel sources' hash
    (:func:`~vsc_force.kernels.jit.kernel_cache_dir`): an edit of the shared kernel math
    moves it, and the kernels are compiled again.
    """
    from .kernels.jit import kernel_cache_dir

    folder = Path(__file__).parent / "kernels"
    cache = kernel_cache_dir()
    for module in ("step_kernels", "plant_stage"):
        source = folder / f"{module}.py"
        if not source.is_file():
            continue
        stamp = source.stat().st_mtime
        index = list(cache.rglob(f"{module}.*.nbi")) if cache.is_dir() else []
        if not any(p.stat().st_mtime >= stamp for p in index):
            return False
    return True


_NOTICE_DELAY = 1.0
"""[s] The compile notice is printed only if the command is still running after this long:
a refusal found before any compilation stays one line."""

_notices: list[threading.Timer] = []


def _announce_compile() -> None:
    """Say so on stderr when the numba kernels will be compiled rather than loaded."""
    from .kernels.jit import jit_available

    if jit_available()[0] and not _kernels_cached():
        timer = threading.Timer(_NOTICE_DELAY, print, ("vsc-force: compiling the numba "
                                "kernels once (about 25 s) ...",),
                                {"file": sys.stderr, "flush": True})
        timer.daemon = True
        _notices.append(timer)
        timer.start()


def _cancel_notices() -> None:
    """Stop a compile notice that has not been printed (the command ended first)."""
    while _notices:
        _notices.pop().cancel()


def _cmd_check(args) -> int:
    from .scenarios.outputs import output_file, write_atomic
    from .scenarios.results import json_safe

    json_path = output_file(args.json, "--json") if args.json else None
    scenario, experiment = _load(args)
    report = experiment.check()
    print_check(report, scenario.name)
    print(f"bounds {'read from the cache' if experiment.bounds_cached else 'computed'} in "
          f"{experiment.bounds_time:.3g} s")
    for w in report.warnings:
        print(f"vsc-force: warning: {' '.join(w.split())}", file=sys.stderr)
    for f in report.failures:
        print(f"vsc-force: assumption fails: {' '.join(f.split())}", file=sys.stderr)
    if json_path is not None:
        write_atomic(json_path, json.dumps(json_safe(report.as_dict()), indent=2) + "\n")
        print(f"wrote {json_path}")
    return CHECK_FAILED if report.failures else 0


def _cmd_run(args) -> int:
    from .scenarios.outputs import output_dir
    from .scenarios.simulation import simulate

    scenario, experiment = _load(args)
    out = output_dir(args.out if args.out else Path("results") / scenario.name, "--out")
    pull = experiment.pull_warning()
    if pull:
        print(f"vsc-force: warning: {pull}", file=sys.stderr)
    progress = None if args.quiet else _progress_printer(scenario.name)
    result = simulate(experiment, progress=progress)
    result.info["bounds_time"] = experiment.bounds_time  # apart from the loop's wall time
    result.info["bounds_cached"] = experiment.bounds_cached
    result.save(out)
    summary = result.summary()
    print_summary(summary)
    from .scenarios.run_warnings import run_warnings

    checked = experiment._check  # computed by simulate's analysis (cached): never again
    failed = [] if checked is None else [f for f in checked.failures if f != pull]
    for warning in [*failed, *result.info.get("run_warnings", []), *run_warnings(summary)]:
        print(f"vsc-force: warning: {warning}", file=sys.stderr)
    print(f"wrote {out}/summary.json and {out}/result.npz")
    if args.figures:
        from .scenarios.figures import run_figures

        files = run_figures(result, out)
        print(f"wrote {len(files)} figures to {out}/ ({', '.join(f.name for f in files)})")
    status = result.info.get("approach_status")
    if status not in (None, "touched"):  # [approach]
        print(f"vsc-force: approach failed: {status}", file=sys.stderr)
        return APPROACH_FAILED
    return 0


def _cmd_pose(args) -> int:
    from .model.robot import Robot
    from .scenarios.builders import key_context, load_base_robot
    from .scenarios.schema import Scenario

    scenario = Scenario.load(args.scenario, args.set or [])
    data = scenario.data
    robot: Robot = load_base_robot(data, scenario.base_dir)
    frame = data["robot"]["contact_frame"]
    with key_context("robot.contact_frame"):
        fid = robot.frame_id(frame)
    with key_context("initial.q"):
        q = robot.configuration(data["initial"].get("q") or {})
    print(format_pose(robot, fid, frame, q))
    return 0


def format_pose(robot, frame_id: int, frame: str, q: np.ndarray) -> str:
    """The contact frame's position [m] and orientation at q, as TOML-ready lines."""
    import pinocchio as pin

    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    M = data.oMf[frame_id]
    R = np.asarray(M.rotation)
    rpy = pin.rpy.matrixToRpy(R)
    rows = [f"frame {frame!r} at initial.q = {np.round(q, 6).tolist()}",
            f"  position = {np.round(M.translation, 6).tolist()}  # [m], world",
            f"  rpy = {np.round(rpy, 6).tolist()}  # [rad], roll-pitch-yaw (world)",
            f"  x axis = {np.round(R[:, 0], 6).tolist()}",
            f"  y axis = {np.round(R[:, 1], 6).tolist()}",
            f"  z axis = {np.round(R[:, 2], 6).tolist()}"]
    return "\n".join(rows)


def _cmd_show(args) -> int:
    from .scenarios.schema import ScenarioError, builtin_dir, builtin_names

    if args.scenario not in builtin_names():
        raise ScenarioError(f"unknown built-in scenario {args.scenario!r}; the built-in "
                            f"scenarios are {builtin_names()}")
    sys.stdout.write((builtin_dir() / f"{args.scenario}.toml").read_text(encoding="utf-8"))
    return 0


def _cmd_demo(args) -> int:
    from .scenarios.demo import run_demo
    from .scenarios.outputs import output_dir

    output_dir(args.out, "--out")
    run_demo(Path(args.out), quiet=args.quiet)
    return 0


def _cmd_view(args) -> int:
    from .scenarios.outputs import output_file
    from .viewing.view import view_target

    if args.html:
        output_file(args.html, "--html")
    view_target(args.target, overrides=args.set or [], html=args.html,
                open_browser=args.open, speed=args.speed)
    return 0


def _cmd_bench(args) -> int:
    from .bench import run_bench
    from .scenarios.outputs import output_file

    if args.json:
        output_file(args.json, "--json")
    if args.latency:
        from .bench.latency import run_latency

        if args.png:
            output_file(args.png, "--png")
        results = run_latency(robots=args.robots or ("panda",), steps=args.steps,
                              repeats=args.repeats or 3,
                              png=args.png)
        if args.json:
            doc = [{k: v for k, v in r.items() if k != "samples"} for r in results]
            Path(args.json).write_text(json.dumps(doc, indent=2) + "\n")
        return 0
    run_bench(robots=args.robots, json_path=args.json, repeats=args.repeats or 7)
    return 0


class _Parser(argparse.ArgumentParser):
    """argparse with a usage error on one line (``vsc-force CMD: error: ...``, exit 2)."""

    def error(self, message: str):
        text = " ".join(message.split())
        self.exit(2, f"{self.prog}: error: {text} (see '{self.prog} -h')\n")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``vsc-force``."""
    parser = _Parser(
        prog="vsc-force",
        description="Robust VSC motion and force control on uncertain constraint surfaces.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def scenario_args(p):
        p.add_argument("scenario", help="built-in scenario name or path to a .toml file")
        p.add_argument("--set", action="append", metavar="KEY=VALUE",
                       help="override a scenario key (dotted path, TOML value); repeatable")

    p = sub.add_parser("list", help="list the built-in scenarios")
    p.set_defaults(func=_cmd_list)

    p = sub.add_parser("check", help="robust bounds, Eq. 20, reaching time and Theorem 2, "
                                     "without simulating")
    scenario_args(p)
    p.add_argument("--json", metavar="FILE", help="also write the report as JSON")
    p.set_defaults(func=_cmd_check)

    p = sub.add_parser("show", help="print a built-in scenario's TOML (to start from)")
    p.add_argument("scenario", help="built-in scenario name (see 'vsc-force list')")
    p.set_defaults(func=_cmd_show)

    p = sub.add_parser("run", help="simulate a scenario and write summary.json, result.npz")
    scenario_args(p)
    p.add_argument("--out", metavar="DIR", help="output folder (default results/NAME)")
    p.add_argument("--quiet", action="store_true", help="no progress display")
    p.add_argument("--figures", action="store_true",
                   help="also write the run's figures (PNG, needs the plot extra) to --out")
    p.set_defaults(func=_cmd_run)

    p = sub.add_parser("pose", help="the contact frame's position and orientation at "
                                    "initial.q (to place a surface at the tool)")
    scenario_args(p)
    p.set_defaults(func=_cmd_pose)

    p = sub.add_parser("demo", help="reproduce the paper's Section 5 (figures and table)")
    p.add_argument("--out", metavar="DIR", default="vsc-force-demo",
                   help="output folder (default vsc-force-demo)")
    p.add_argument("--quiet", action="store_true", help="no progress display")
    p.set_defaults(func=_cmd_demo)

    p = sub.add_parser("view", help="show a run in meshcat (live or as a standalone HTML)")
    p.add_argument("target", help="built-in scenario, scenario file, or result directory")
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a scenario key (when running a scenario)")
    p.add_argument("--html", metavar="FILE", help="write a self-contained HTML animation")
    p.add_argument("--open", action="store_true", help="open the viewer in a web browser")
    p.add_argument("--speed", type=float, default=1.0, help="playback speed (default 1)")
    p.set_defaults(func=_cmd_view)

    p = sub.add_parser("bench", help="controller step time against the Pinocchio floor")
    p.add_argument("--robots", nargs="+", metavar="NAME",
                   help="robots to benchmark: ums2, ur5, panda, kinova, chainN, a built-in "
                        "scenario or a scenario file (.toml)")
    p.add_argument("--json", metavar="FILE", help="also write the results as JSON")
    p.add_argument("--repeats", type=int, default=None,
                   help="repeated runs per robot (default 7; with --latency 3)")
    p.add_argument("--latency", action="store_true",
                   help="the step's latency tail (p50, p99, p99.9, max; GC as is and "
                        "frozen) instead of the table (default robot: panda)")
    p.add_argument("--steps", type=int, default=100_000,
                   help="steps per latency run (default 100000)")
    p.add_argument("--png", metavar="FILE", help="the latency histogram (with --latency)")
    p.set_defaults(func=_cmd_bench)

    from .campaigns.cli import add_parser as add_sweep

    add_sweep(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``vsc-force`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except VscForceError as err:
        _cancel_notices()
        message = " ".join(str(err).split())
        print(f"vsc-force: error: {message}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("vsc-force: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into e.g. `head`
        sys.stderr.close()
        return 0
    finally:
        _cancel_notices()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
