"""Reading finished campaign folders: the manifest, the summary and the sample runs.

A ``vsc-force sweep`` folder (:mod:`.store`) holds ``campaign.json`` (the campaign's
identity), ``summary.json`` once it finished, and one ``parts/sample-<index>.json`` per
finished run. :func:`read_campaign` reads one, optionally restricted to its sample worlds
0 .. N-1 (the same Sobol' worlds in every campaign of a seed, so that campaigns of
different sizes compare on the same worlds); :func:`verdict` reduces the runs to the pass
rate, its interval and the worst errors. ``tools/campaign_report.py`` and
``docs/figures/comparison/campaigns.py`` read their campaigns through this module.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path

from ..exceptions import CampaignError
from ..scenarios.schema import Scenario
from .store import MANIFEST
from .summary import Acceptance, clopper_pearson, passes

STATUSES = ("ok", "diverged", "timeout", "error")
"""The statuses a run ends with."""


@dataclass(frozen=True)
class CampaignFolder:
    """One campaign read from its folder.

    Attributes:
        folder: The folder.
        manifest: ``campaign.json`` (scenario, overrides, seed, method, box).
        summary: ``summary.json``, or None while the campaign is not finished.
        rows: The finished sample runs, sorted by index (restricted by ``first``).
        acceptance: The acceptance the runs are judged by (the summary's, else the
            scenario's).
    """

    folder: Path
    manifest: dict
    summary: dict | None
    rows: list[dict]
    acceptance: Acceptance

    @property
    def name(self) -> str:
        """The folder's name."""
        return self.folder.name


def read_campaign(folder: str | os.PathLike, first: int | None = None) -> CampaignFolder:
    """The campaign in ``folder``; with ``first``, only its sample worlds 0 .. first-1.

    Raises:
        CampaignError: The folder holds no campaign (no ``campaign.json``).
    """
    folder = Path(folder)
    path = folder / MANIFEST
    if not path.is_file():
        raise CampaignError(f"{folder} holds no campaign ({MANIFEST} is missing)")
    manifest = json.loads(path.read_text())
    summary_path = folder / "summary.json"
    summary = json.loads(summary_path.read_text()) if summary_path.is_file() else None
    rows = []
    for part in sorted((folder / "parts").glob("sample-*.json")):
        try:
            row = json.loads(part.read_text())
        except (OSError, ValueError):  # pragma: no cover - a part is renamed whole
            continue
        if first is None or row["index"] < first:
            rows.append(row)
    rows.sort(key=lambda r: r["index"])
    if summary is not None and "acceptance" in summary:
        acceptance = Acceptance.of(summary)  # the thresholds the campaign was judged by
    else:
        acceptance = Acceptance.of(Scenario.load(manifest["scenario"]).data)
    return CampaignFolder(folder, manifest, summary, rows, acceptance)


def verdict(rows: list[dict], acceptance: Acceptance) -> dict:
    """Pass rate, its 95 % Clopper-Pearson interval and the worst errors of some runs.

    Returns:
        ``runs``, ``passed``, ``pass_rate`` (None without runs), ``pass_rate_interval_95``,
        ``statuses`` (runs per status), ``contact_lost``, ``max_position_error_max`` [m],
        ``rms_force_error_ratio_max``, ``min_force_min`` [N], ``torque_saturation_max``
        (None where no run has them) and ``indices`` (the first and last sample index).
    """
    n, k = len(rows), sum(passes(r, acceptance) for r in rows)
    ok = [r for r in rows if r["status"] == "ok"]

    def finite(key):
        return [r[key] for r in ok if r.get(key) is not None and math.isfinite(r[key])]

    return {"runs": n, "passed": k, "pass_rate": k / n if n else None,
            "pass_rate_interval_95": list(clopper_pearson(k, n)),
            "statuses": {s: sum(r["status"] == s for r in rows) for s in STATUSES},
            "contact_lost": sum(bool(r.get("contact_lost")) for r in rows),
            "max_position_error_max": max(finite("max_position_error"), default=None),
            "rms_force_error_ratio_max": max(finite("rms_force_error_ratio"), default=None),
            "min_force_min": min(finite("min_force"), default=None),
            "torque_saturation_max": max(finite("torque_saturation"), default=None),
            "indices": [rows[0]["index"], rows[-1]["index"]] if rows else None}
