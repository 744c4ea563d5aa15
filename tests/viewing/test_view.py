"""`vsc-force view SCENARIO --html FILE` end to end, checked in headless Chromium."""

from __future__ import annotations

import pytest
from test_viewer import MESH_COUNT_JS, browser, changed_fraction, needs_chromium  # noqa: F401

from vsc_force.cli import main
from vsc_force.scenarios.results import SimulationResult
from vsc_force.viewing.html_export import page_html
from vsc_force.viewing.view import _scene_objects

CASES = {"ums2_paper": ("duration=4.0", 5e6), "panda_tilted_plane": ("duration=1.0", 25e6)}


@pytest.fixture(scope="module", params=sorted(CASES))
def cli_html(request, tmp_path_factory):
    name = request.param
    override, limit = CASES[name]
    out = tmp_path_factory.mktemp("view") / f"{name}.html"
    assert main(["view", name, "--set", override, "--html", str(out)]) == 0
    return name, out, limit


def test_html_size(cli_html):
    name, path, limit = cli_html
    assert path.stat().st_size <= limit, f"{name}: {path.stat().st_size} bytes"


@needs_chromium
def test_cli_html_opens_and_draws_the_robot(cli_html, browser, tmp_path):  # noqa: F811
    _, path, _ = cli_html
    page = browser.open(path, seek=0.5, evaluate={"meshes": MESH_COUNT_JS})
    assert page.errors == []
    assert page.external_requests() == []
    assert page.values["meshes"][0] > 0 and page.values["meshes"][1] > 0
    blank = tmp_path / "blank.html"
    blank.write_text(page_html([]), encoding="utf-8")
    empty = browser.open(blank)
    assert changed_fraction(page.screenshot, empty.screenshot) > 0.01


def test_view_result_directory(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", "ums2_paper", "--quiet", "--set", "duration=0.5", "--out", str(out)]) == 0
    html = tmp_path / "from_dir.html"
    assert main(["view", str(out), "--html", str(html)]) == 0
    assert html.stat().st_size > 0
    result = SimulationResult.load(out)
    robot, frame, true_s, est_s = _scene_objects(result)
    assert robot.nv == 2
    assert frame == "tool" and len(true_s) == len(est_s) == 1
    assert true_s[0].normal.tolist() == [1.0, -0.3, 0.0]


def test_view_errors(tmp_path, capsys):
    assert main(["view", str(tmp_path), "--html", str(tmp_path / "x.html")]) == 2
    err = capsys.readouterr().err
    assert "not a result directory" in err or "unknown scenario" in err
