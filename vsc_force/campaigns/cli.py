"""The ``vsc-force sweep`` subcommand: a robustness campaign from the command line."""

from __future__ import annotations

import argparse
import signal

from .campaign import DEFAULT_TIMEOUT, sweep
from .sampling import METHODS


def _print_report(campaign) -> None:
    s = campaign.summary
    lo, hi = s["pass_rate_interval_95"]
    rate = "n/a" if s["pass_rate"] is None else f"{s['pass_rate']:.1%}"
    cert = s["certificate"]
    lines = [
        f"campaign {s['scenario']}: {s['runs']} of {s['samples']} worlds "
        f"({s['method']}, seed {s['seed']}) on {s['executor']}, {s['wall_time']:.1f} s",
        f"  pass rate {rate} ({s['passed']}/{s['runs']}), 95 % interval "
        f"[{lo:.1%}, {hi:.1%}]; statuses {s['statuses']}; contact lost {s['contact_lost']}",
        f"  Theorem 2: {'holds' if cert['theorem2_holds'] else 'not certified'} "
        f"(c6 = {cert['c6']:.4g})",
    ]
    if s["worst"]:
        w = s["worst"][0]
        lines.append(f"  worst sample #{w['index']} ({w['status']}, badness "
                     f"{w['badness'] if w['badness'] is None else round(w['badness'], 4)}):")
        lines.append(f"    {w['replay']}")
    if "search" in s:
        w = s["search"]["worst"]
        lines.append(f"  search ({s['search']['evaluations']} runs): worst world "
                     f"{w['tag']} #{w['index']}, badness {w['badness']}:")
        lines.append(f"    {w['replay']}")
    lines.append(f"wrote {campaign.out}/summary.json and the runs table in {campaign.out}")
    print("\n".join(lines))


def _terminate(signum, frame):
    raise SystemExit(128 + signum)  # unwinds: the workers are stopped, the table written


def _cmd_sweep(args) -> int:
    previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        return _sweep(args)
    finally:
        signal.signal(signal.SIGTERM, previous)


def _sweep(args) -> int:
    campaign = sweep(args.scenario, args.samples, workers=args.workers,
                     scheduler=args.scheduler, seed=args.seed, out=args.out,
                     overrides=args.set or [], search=args.search, resume=args.resume,
                     method=args.method, timeout=args.timeout,
                     search_budget=args.search_budget, figures=not args.no_figures,
                     progress=not args.quiet)
    _print_report(campaign)
    return 0


def add_parser(sub) -> argparse.ArgumentParser:
    """Add ``sweep`` to the ``vsc-force`` subcommands."""
    p = sub.add_parser("sweep", help="robustness campaign over the [uncertainty] box "
                                     "(local process pool or a Dask cluster)")
    p.add_argument("scenario", help="built-in scenario name or path to a .toml file")
    p.add_argument("--samples", type=int, required=True, metavar="N", help="worlds to run")
    p.add_argument("--workers", type=int, metavar="W", help="local processes (default: cores)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="Dask scheduler, e.g. tcp://host:8786 (extra 'cluster')")
    p.add_argument("--seed", type=int, default=0, help="sampling seed (default 0)")
    p.add_argument("--out", metavar="DIR", help="campaign folder (default campaigns/NAME)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a scenario key for every run; repeatable")
    p.add_argument("--search", action="store_true",
                   help="then search the box for the worst world (differential evolution)")
    p.add_argument("--search-budget", type=int, metavar="RUNS", help="runs the search may make")
    p.add_argument("--resume", action="store_true", help="skip the runs already in --out")
    p.add_argument("--method", choices=METHODS, default="sobol", help="sampling design")
    p.add_argument("--timeout", type=float, default=DEFAULT_TIMEOUT, metavar="SECONDS",
                   help=f"wall-time limit per run (default {DEFAULT_TIMEOUT:g})")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_sweep)
    add_tune_parser(sub)
    add_frontier_parser(sub)
    return p


def _run_options(p: argparse.ArgumentParser, out: str, figure: str) -> None:
    """The options ``tune`` and ``frontier`` share: sampling, executor, folder, runs."""
    p.add_argument("--seed", type=int, default=0, help="sampling seed (default 0)")
    p.add_argument("--workers", type=int, metavar="W", help="local processes (default: cores)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="Dask scheduler, e.g. tcp://host:8786 (extra 'cluster')")
    p.add_argument("--out", metavar="DIR", help=f"output folder (default {out})")
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a scenario key for every run; repeatable")
    p.add_argument("--resume", action="store_true", help="skip the runs already in --out")
    p.add_argument("--timeout", type=float, default=600.0, metavar="SECONDS",
                   help="wall-time limit per run (default 600)")
    p.add_argument("--no-figures", action="store_true", help=f"skip {figure}")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def _cmd_frontier(args) -> int:
    from .frontier import FRONTIER_LEVEL, frontier, min_certifying_samples

    previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        result = frontier(args.scenario, args.kinds, args.scales, samples=args.samples,
                          seed=args.seed, workers=args.workers, scheduler=args.scheduler,
                          out=args.out, resume=args.resume, overrides=args.set or [],
                          gain_sets=args.gains, bisect=args.bisect,
                          all_scales=args.all_scales, timeout=args.timeout,
                          figures=not args.no_figures, progress=not args.quiet)
    finally:
        signal.signal(signal.SIGTERM, previous)
    doc = result.document
    print(f"frontier {doc['name']}: {doc['samples']} worlds per scale and kind "
          f"({doc['executor']}, {doc['wall_time']:.0f} s)")
    gam = ", ".join(f"s = {x['scale']:g}: gamma " + (
        f"{x['gamma']:.3g}" if x["gamma"] is not None else "none (Eq. 20 fails)")
        for x in doc["scales"])
    print(f"  VSC bounds recomputed per scale: {gam}")
    if doc["gamma_limit_scale"] is not None:
        print(f"  warning: gamma < 1 (Eq. 20) stops holding at s = "
              f"{doc['gamma_limit_scale']:g}; the VSC's guarantees do not cover the scales "
              "from there on")
    if doc["samples"] < min_certifying_samples():
        print(f"  warning: {doc['samples']} worlds per scale cannot give s* (a 95 % interval's "
              f"lower end reaches {FRONTIER_LEVEL:.0%} only from {min_certifying_samples()} "
              "worlds, all passing): the table shows the pass rates")
    if doc["not_tuned"]:
        print(f"  warning: no tuned gains for {doc['not_tuned']} (vsc-force tune found no "
              "scale meeting the constraints, or was not run): their tuned rows are left out")
    for key, entry in doc["table"].items():
        rates = "  ".join(
            f"{p['scale']:g}: {p['passed']}/{p['runs']} [{p['interval_95'][0]:.0%}, "
            f"{p['interval_95'][1]:.0%}]" for p in entry["scales"])
        star = "none" if entry["frontier"] is None else f"{entry['frontier']:g}"
        print(f"  {key:22s} s* = {star:5s} {rates}")
    print(f"wrote {result.out}/frontier.json, frontier.parquet and frontier.png")
    return 0


def add_frontier_parser(sub) -> argparse.ArgumentParser:
    """Add ``frontier`` to the ``vsc-force`` subcommands."""
    from .frontier import DEFAULT_SCALES, GAIN_SETS

    p = sub.add_parser("frontier", help="pass rate of each controller against the width of "
                                        "the uncertainty box (docs/frontier.md)")
    p.add_argument("scenario", help="built-in scenario name or path to a .toml file")
    p.add_argument("--kinds", nargs="+", default=["vsc", "osc_force", "impedance", "nominal"],
                   metavar="KIND", help="controller kinds (default all four)")
    p.add_argument("--scales", nargs="+", type=float, default=list(DEFAULT_SCALES),
                   metavar="S", help="box scales (default 1 1.5 2 3 4)")
    p.add_argument("--samples", type=int, default=64, metavar="N",
                   help="Sobol worlds per scale and kind (default 64)")
    p.add_argument("--gains", nargs="+", choices=GAIN_SETS, default=list(GAIN_SETS),
                   help="gain sets per kind (default: tuned own)")
    p.add_argument("--bisect", type=int, default=0, metavar="STEPS",
                   help="bisection steps between each kind's s* and the next scale")
    p.add_argument("--all-scales", action="store_true",
                   help="run every kind at every scale (default: not above the first scale "
                        "a kind does not survive)")
    _run_options(p, "frontier/NAME", "frontier.png")
    p.set_defaults(func=_cmd_frontier)
    return p


def _cmd_tune(args) -> int:
    from .tuning import tune

    previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        result = tune(args.scenario, args.kind, worlds=args.worlds, seed=args.seed,
                      workers=args.workers, scheduler=args.scheduler, out=args.out,
                      resume=args.resume, overrides=args.set or [],
                      candidates=args.candidates, timeout=args.timeout,
                      figures=not args.no_figures, progress=not args.quiet)
    finally:
        signal.signal(signal.SIGTERM, previous)
    doc = result.document
    print(f"tuned {doc['name']} on {len(doc['worlds'])} worlds ({doc['executor']}, "
          f"{doc['wall_time']:.0f} s); cost = {doc['cost']}")
    for kind, k in doc["kinds"].items():
        t, ref = k["tuned"], k["reference"]
        ref_cost = "fails a constraint" if not ref or ref["worst_cost"] is None \
            else f"{ref['worst_cost']:.3g}"
        if t is None:
            print(f"  {kind:9s} no gains meet the constraints with a 6 dB margin "
                  f"(c = 1: {ref_cost})")
            continue
        best = next(c for c in k["candidates"] if c["scale"] == t["scale"])
        line = (f"  {kind:9s} c = {t['scale']:.3g} (omega = {t['bandwidth']:.4g} 1/s): worst "
                f"cost {t['worst_cost']:.3g} (c = 1: {ref_cost}); max|e_p| "
                f"{1e3 * best['max_max_position_error']:.3g} mm, rms e_f,true "
                f"{best['max_rms_true_force_error']:.3g} N")
        cert = k.get("certificates")
        if cert:
            line += (f"; gamma = {cert['gamma']:.3g} ({'< 1' if cert['gamma_ok'] else '>= 1'})"
                     f", reaching time bound (Eq. 26) {cert['reaching_time_bound']}")
        print(line)
    print(f"wrote {result.out}/tuned.toml, tuning.json, tuning.png and runs.parquet")
    print(f"  run it: vsc-force run {result.out}/tuned.toml")
    return 0


def add_tune_parser(sub) -> argparse.ArgumentParser:
    """Add ``tune`` to the ``vsc-force`` subcommands."""
    from ..scenarios.gains import TUNABLE_KINDS

    p = sub.add_parser("tune", help="tune a controller's gains on the worlds of the "
                                    "uncertainty box (docs/tuning.md)")
    p.add_argument("scenario", help="built-in scenario name or path to a .toml file")
    p.add_argument("--kind", nargs="+", default=["vsc"], metavar="KIND",
                   help=f"kinds to tune: {', '.join(TUNABLE_KINDS)} or all (default vsc)")
    p.add_argument("--worlds", type=int, default=16, metavar="N",
                   help="seeded Sobol worlds besides the box's vertices (default 16)")
    p.add_argument("--candidates", type=int, default=3, metavar="K",
                   help="admissible scales run on every world per round (default 3)")
    _run_options(p, "tuning/NAME", "tuning.png")
    p.set_defaults(func=_cmd_tune)
    return p
