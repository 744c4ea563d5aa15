"""A campaign's verdict: pass rate against ``[acceptance]``, its interval, the worst runs.

A run passes when it finished (status ``ok``), reached the sliding surface, kept
max |e_p| after reaching within ``max_position_error``, the rms force error within
``max_rms_force_error_ratio`` of the mean desired force, and (``contact_kept``) never lost
contact. Its *badness* is the larger of the two error ratios (≥ 1 fails them; infinite for
a run that did not finish or never reached). The pass rate carries its exact 95 %
Clopper-Pearson interval.
"""

from __future__ import annotations

import math
import shlex
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from scipy.stats import beta

from .sampling import Parameter


@dataclass(frozen=True)
class Acceptance:
    """The thresholds of the scenario's ``[acceptance]`` section.

    Attributes:
        max_position_error: Largest max |e_p| after reaching [m].
        max_rms_force_error_ratio: Largest rms e_f / mean |f_d| [-].
        contact_kept: Whether losing contact fails a run.
        force_settle_time: The force criterion counts from this time on [s] (0: from
            reaching), so that a contact's loading transient can be left out.
    """

    max_position_error: float = 2e-3
    max_rms_force_error_ratio: float = 0.05
    contact_kept: bool = True
    force_settle_time: float = 0.0

    @classmethod
    def of(cls, data: Mapping) -> Acceptance:
        """The thresholds of a scenario document (defaults filled by the schema)."""
        spec = data.get("acceptance", {})
        return cls(float(spec.get("max_position_error", 2e-3)),
                   float(spec.get("max_rms_force_error_ratio", 0.05)),
                   bool(spec.get("contact_kept", True)),
                   float(spec.get("force_settle_time", 0.0)))


def force_error_ratio(row: Mapping) -> float | None:
    """The run's rms e_f / mean |f_d| [-].

    Of the robot's true force where the row has it (from ``[acceptance]
    force_settle_time`` on where the run was given one), else of the reading.
    """
    true, mean_fd = row.get("rms_true_force_error"), row.get("mean_desired_force")
    settled = row.get("rms_true_force_error_settled")
    if settled is not None and math.isfinite(settled):
        true = settled
    if true is not None and mean_fd is not None and math.isfinite(true) and \
            math.isfinite(mean_fd) and mean_fd > 0:
        return true / mean_fd
    return row.get("rms_force_error_ratio")


def badness(row: Mapping, acceptance: Acceptance) -> float:
    """max(max |e_p| / threshold, rms ratio / threshold) [-]; inf when not finished.

    The force ratio is of the true force where the run recorded it (:func:`force_error_ratio`).
    """
    ep, ratio = row.get("max_position_error"), force_error_ratio(row)
    if row.get("status") != "ok" or ep is None or ratio is None or \
            not (math.isfinite(ep) and math.isfinite(ratio)):
        return math.inf
    return max(ep / acceptance.max_position_error,
               ratio / acceptance.max_rms_force_error_ratio)


def passes(row: Mapping, acceptance: Acceptance) -> bool:
    """Whether a run meets every threshold of ``[acceptance]``."""
    if acceptance.contact_kept and row.get("contact_lost"):
        return False
    return badness(row, acceptance) <= 1.0


def clopper_pearson(k: int, n: int, level: float = 0.95) -> tuple[float, float]:
    """The exact (Clopper-Pearson) interval of a binomial proportion k/n.

    lo = B⁻¹(α/2; k, n-k+1), hi = B⁻¹(1-α/2; k+1, n-k) with α = 1 - level, and lo = 0 at
    k = 0, hi = 1 at k = n (B⁻¹ the inverse beta distribution function).
    """
    if n <= 0:
        return (0.0, 1.0)
    alpha = 1.0 - level
    lo = 0.0 if k == 0 else float(beta.ppf(alpha / 2, k, n - k + 1))
    hi = 1.0 if k == n else float(beta.ppf(1 - alpha / 2, k + 1, n - k))
    return (lo, hi)


def replay_command(spec: str, overrides: Sequence[str]) -> str:
    """The ``vsc-force run`` command that replays a run."""
    parts = ["vsc-force", "run", spec]
    for item in overrides:
        parts += ["--set", item]
    return shlex.join(parts)


def _clean(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def describe_run(row: Mapping, params: Sequence[Parameter], spec: str,
                 base_overrides: Sequence[str], acceptance: Acceptance) -> dict:
    """One run for ``summary.json``: its world, metrics, verdict and replay command."""
    from .runner import METRICS

    return {
        "tag": row["tag"], "index": row["index"], "status": row["status"],
        "message": row.get("message", ""),
        "world": {p.path: float(x) for p, x in zip(params, row["values"], strict=True)},
        **{k: _clean(row.get(k)) for k in METRICS},
        "badness": _clean(badness(row, acceptance)),
        "passes": passes(row, acceptance),
        "replay": replay_command(spec, [*base_overrides, *row["overrides"]]),
    }


def summarize(rows: Sequence[Mapping], params: Sequence[Parameter], spec: str,
              base_overrides: Sequence[str], acceptance: Acceptance,
              worst: int = 5) -> dict:
    """The ``summary.json`` document of the sampled runs."""
    n = len(rows)
    k = sum(passes(r, acceptance) for r in rows)
    lo, hi = clopper_pearson(k, n)
    statuses = {s: sum(r["status"] == s for r in rows) for s in
                ("ok", "diverged", "timeout", "error")}
    order = sorted(rows, key=lambda r: (-badness(r, acceptance), r["index"]))
    finite = [r for r in rows if r["status"] == "ok"]

    def extreme(key, fn):
        vals = [r[key] for r in finite if r.get(key) is not None and math.isfinite(r[key])]
        return fn(vals) if vals else None

    return {
        "runs": n, "passed": int(k), "pass_rate": (k / n if n else None),
        "pass_rate_interval_95": [lo, hi], "statuses": statuses,
        "contact_lost": int(sum(bool(r.get("contact_lost")) for r in rows)),
        "acceptance": {"max_position_error": acceptance.max_position_error,
                       "max_rms_force_error_ratio": acceptance.max_rms_force_error_ratio,
                       "contact_kept": acceptance.contact_kept,
                       "force_settle_time": acceptance.force_settle_time},
        "max_position_error_max": extreme("max_position_error", max),
        "rms_force_error_ratio_max": extreme("rms_force_error_ratio", max),
        "min_force_min": extreme("min_force", min),
        "worst": [describe_run(r, params, spec, base_overrides, acceptance)
                  for r in order[:worst]],
    }
