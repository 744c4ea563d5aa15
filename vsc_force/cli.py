"""The ``vsc-force`` command line.

Commands: ``list``, ``check``, ``run``, ``demo``, ``view`` (and ``bench``). Every error the
library raises on purpose is printed as one line ``vsc-force: error: ...`` and the command
exits with status 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from .exceptions import VscForceError


def _progress_printer(label: str):
    state = {"last": -1}
    tty = sys.stderr.isatty()

    def report(t: float, duration: float) -> None:
        pct = int(100 * t / duration) if duration > 0 else 100
        if pct == state["last"]:
            return
        state["last"] = pct
        if tty:
            end = "\n" if pct >= 100 else ""
            print(f"\r{label}: t = {t:6.3f} / {duration:g} s ({pct:3d} %)", end=end,
                  file=sys.stderr, flush=True)
        elif pct % 25 == 0:
            print(f"{label}: {pct} %", file=sys.stderr, flush=True)

    return report


def _fmt(value, unit: str = "", scale: float = 1.0, digits: int = 4) -> str:
    if value is None:
        return "n/a"
    return f"{value * scale:.{digits}g}{unit}"


def print_summary(summary: dict, out=None) -> None:
    """Print the short summary of a run."""
    out = sys.stdout if out is None else out
    s = summary
    lines = [
        f"scenario {s['scenario']}: {s['duration']:g} s at {1e3 * s['sample_time']:g} ms "
        f"({s.get('controller_kind', 'vsc')}), wall time {s['wall_time']:.2f} s",
        f"  position error  max {_fmt(s['max_abs_position_error'], ' mm', 1e3)}, after "
        f"reaching {_fmt(s['max_abs_position_error_after_reaching'], ' mm', 1e3)}, rms "
        f"{_fmt(s['rms_position_error'], ' mm', 1e3)}",
        f"  force error     max {_fmt(s['max_abs_force_error'], ' N')}, rms "
        f"{_fmt(s['rms_force_error'], ' N')}; min force {_fmt(s['min_force'], ' N')}",
        f"  contact lost {s['contact_lost']}, events {len(s['events'])}, max |Phi| "
        f"{_fmt(s['max_constraint_residual'], ' m', 1, 3)}",
        f"  reaching time {_fmt(s['reaching_time'], ' s')} (bound Eq. 26: "
        f"{_fmt(s['reaching_time_bound'], ' s')})",
    ]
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
    for w in d["warnings"]:
        rows.append(f"warning: {w}")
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
    return scenario, build_experiment(scenario)


def _cmd_check(args) -> int:
    scenario, experiment = _load(args)
    report = experiment.check()
    print_check(report, scenario.name)
    if args.json:
        from .scenarios.results import _json_safe

        Path(args.json).write_text(json.dumps(_json_safe(report.as_dict()), indent=2) + "\n")
        print(f"wrote {args.json}")
    return 0


def _cmd_run(args) -> int:
    from .scenarios.simulation import simulate

    scenario, experiment = _load(args)
    progress = None if args.quiet else _progress_printer(scenario.name)
    result = simulate(experiment, progress=progress)
    out = Path(args.out) if args.out else Path("results") / scenario.name
    result.save(out)
    print_summary(result.summary())
    print(f"wrote {out}/summary.json and {out}/result.npz")
    return 0


def _cmd_demo(args) -> int:
    from .scenarios.demo import run_demo

    run_demo(Path(args.out), quiet=args.quiet)
    return 0


def _cmd_view(args) -> int:
    from .viewing.view import view_target

    view_target(args.target, overrides=args.set or [], html=args.html,
                open_browser=args.open, speed=args.speed)
    return 0


def _cmd_bench(args) -> int:
    from .bench import run_bench

    run_bench(robots=args.robots, json_path=args.json, repeats=args.repeats)
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``vsc-force``."""
    parser = argparse.ArgumentParser(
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

    p = sub.add_parser("run", help="simulate a scenario and write summary.json, result.npz")
    scenario_args(p)
    p.add_argument("--out", metavar="DIR", help="output folder (default results/NAME)")
    p.add_argument("--quiet", action="store_true", help="no progress display")
    p.set_defaults(func=_cmd_run)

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
    p.add_argument("--robots", nargs="+", metavar="NAME", help="robots to benchmark")
    p.add_argument("--json", metavar="FILE", help="also write the results as JSON")
    p.add_argument("--repeats", type=int, default=7, help="repeated runs per robot")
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
        message = " ".join(str(err).split())
        print(f"vsc-force: error: {message}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("vsc-force: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into e.g. `head`
        sys.stderr.close()
        return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
