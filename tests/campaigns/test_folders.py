"""Reading campaign folders: one reader for the report tool and the comparison figures."""

from __future__ import annotations

import json
import math
import runpy
import sys
from pathlib import Path

import pytest

from vsc_force.campaigns.folders import read_campaign, verdict
from vsc_force.campaigns.summary import Acceptance
from vsc_force.exceptions import CampaignError

ACCEPT = {"max_position_error": 2e-3, "max_rms_force_error_ratio": 0.05,
          "contact_kept": True}


def _campaign(tmp_path, rows, summary=True):
    folder = tmp_path / "ums2-vsc"
    (folder / "parts").mkdir(parents=True)
    (folder / "campaign.json").write_text(json.dumps({"scenario": "ums2_paper", "seed": 0,
                                                      "overrides": []}))
    if summary:
        (folder / "summary.json").write_text(json.dumps({"acceptance": ACCEPT,
                                                         "wall_time": 12.0}))
    for row in rows:
        row = {"tag": "sample", "status": "ok", "contact_lost": False, "min_force": 9.0,
               "torque_saturation": 0.0, "wall_time": 1.0, **row}
        (folder / "parts" / f"sample-{row['index']:07d}.json").write_text(json.dumps(row))
    return folder


ROWS = [{"index": 2, "max_position_error": 3e-3, "rms_force_error_ratio": 0.01},
        {"index": 0, "max_position_error": 1e-3, "rms_force_error_ratio": 0.02},
        {"index": 1, "max_position_error": 1.5e-3, "rms_force_error_ratio": 0.04,
         "contact_lost": True},
        {"index": 3, "status": "diverged", "max_position_error": None,
         "rms_force_error_ratio": None}]


def test_reads_rows_sorted_and_the_first_worlds(tmp_path):
    campaign = read_campaign(_campaign(tmp_path, ROWS))
    assert [r["index"] for r in campaign.rows] == [0, 1, 2, 3]
    assert campaign.acceptance == Acceptance(**ACCEPT) and campaign.name == "ums2-vsc"
    assert [r["index"] for r in read_campaign(campaign.folder, first=2).rows] == [0, 1]


def test_verdict_counts_against_independent_facts(tmp_path):
    campaign = read_campaign(_campaign(tmp_path, ROWS))
    v = verdict(campaign.rows, campaign.acceptance)
    # world 0 passes; 1 lost contact; 2 has e_p 3 mm > 2 mm; 3 diverged.
    assert (v["runs"], v["passed"], v["pass_rate"]) == (4, 1, 0.25)
    assert v["statuses"] == {"ok": 3, "diverged": 1, "timeout": 0, "error": 0}
    assert v["contact_lost"] == 1 and v["indices"] == [0, 3]
    assert v["max_position_error_max"] == 3e-3 and v["rms_force_error_ratio_max"] == 0.04
    lo, hi = v["pass_rate_interval_95"]
    assert 0.0 < lo < 0.25 < hi < 1.0
    assert verdict([], campaign.acceptance)["pass_rate"] is None


def test_an_unfinished_campaign_is_judged_by_its_scenario(tmp_path):
    campaign = read_campaign(_campaign(tmp_path, ROWS[:1], summary=False))
    assert campaign.summary is None and math.isfinite(campaign.acceptance.max_position_error)


def test_a_folder_without_a_campaign_is_refused(tmp_path):
    with pytest.raises(CampaignError, match="holds no campaign"):
        read_campaign(tmp_path)


def test_the_report_tool_reads_through_it(tmp_path, capsys, monkeypatch):
    folder = _campaign(tmp_path, ROWS)
    monkeypatch.setattr(sys, "argv", ["campaign_report.py", str(folder)])
    root = Path(__file__).resolve().parents[2]
    runpy.run_path(str(root / "tools" / "campaign_report.py"), run_name="__main__")
    out = capsys.readouterr().out
    assert "| ums2-vsc | 4 | 1/4 = 25.0 % |" in out
    assert "| 3 | 4.00 % | 9.00 | 1 | 1 | 0.0 % | 12 |" in out  # e_p [mm], lost, not ok
