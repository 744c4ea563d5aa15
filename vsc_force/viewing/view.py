"""Viewing a run: from a result (or a scenario, or a result directory) to meshcat.

:func:`view` shows a :class:`~vsc_force.results.SimulationResult` with the functions of
:mod:`vsc_force.viewing.player`: as a standalone HTML animation (``html=...``) or live in meshcat.
:func:`view_target` is what ``vsc-force view`` runs: it accepts a built-in scenario name, a
scenario file (both are simulated first) or a result directory written by
``vsc-force run``.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..scenarios.builders import load_base_robot, model_variant, surface_stack
from ..scenarios.results import SimulationResult
from ..scenarios.schema import Scenario


def _scene_objects(result: SimulationResult):
    scenario = Scenario.from_dict(result.scenario)
    data = scenario.data
    base = load_base_robot(data, scenario.base_dir)
    frame = data["robot"]["contact_frame"]
    robot = model_variant(base, data["plant"], frame, "plant")
    true_surfaces = list(surface_stack(data["plant"]["surfaces"], "plant.surfaces",
                                       scenario.base_dir))
    estimated = list(surface_stack(data["controller"]["surfaces"], "controller.surfaces",
                                   scenario.base_dir))
    return robot, frame, true_surfaces, estimated


def view(result: SimulationResult, html: str | os.PathLike | None = None, *,
         open_browser: bool = False, speed: float = 1.0, fps: float = 30.0,
         hold: bool = False, wait_for_browser: bool = True) -> Path | None:
    """Show a run in meshcat.

    Draws the robot, the true surfaces (solid), the controller's estimated surfaces
    (translucent), the measured and desired contact forces as arrows, the contact point's
    path and a clock.

    Args:
        result: The run (from :func:`vsc_force.simulate` or ``SimulationResult.load``).
        html: Write a self-contained HTML animation there instead of playing live.
        open_browser: Open the page (live viewer or HTML file) in a web browser.
        speed: Playback rate (1 = real time).
        fps: Animation frames per second of simulated time.
        hold: Live only: keep the viewer up after playback until Ctrl-C.
        wait_for_browser: Live only: wait for a browser before playing.

    Returns:
        The HTML path, or None for live playback.
    """
    from .player import play, render_html

    robot, frame, true_surfaces, estimated = _scene_objects(result)
    a = result.arrays
    extras = {
        "contact_points": a.get("p"),
        "force": a.get("F"),
        "desired_force": a.get("f_d_world"),
    }
    title = f"{result.name} ({result.info.get('controller_kind', 'vsc')})"
    if html is not None:
        path = render_html(robot, frame, a["t"], a["q"], html, true_surfaces=true_surfaces,
                           estimated_surfaces=estimated, fps=fps, title=title, speed=speed,
                           **extras)
        if open_browser:
            import webbrowser

            webbrowser.open(Path(path).resolve().as_uri(), new=2)
        return path
    play(robot, frame, a["t"], a["q"], true_surfaces=true_surfaces,
         estimated_surfaces=estimated, fps=fps, title=title, speed=speed,
         open_browser=open_browser, hold=hold, wait_for_browser=wait_for_browser, **extras)
    return None


def view_target(target: str, overrides: Sequence[str] = (), html: str | None = None,
                open_browser: bool = False, speed: float = 1.0) -> Path | None:
    """``vsc-force view``: view a result directory, or simulate a scenario and view it."""
    path = Path(target)
    if path.is_dir():
        result = SimulationResult.load(path)
    else:
        from ..scenarios.experiment import build_experiment
        from ..scenarios.simulation import simulate

        result = simulate(build_experiment(Scenario.load(target, list(overrides))),
                          analyse=False)
    out = view(result, html=html, open_browser=open_browser, speed=speed,
               hold=html is None)
    if out is not None:
        size = out.stat().st_size / 1e6
        print(f"wrote {out} ({size:.1f} MB, {len(np.asarray(result.arrays['t']))} samples)")
    return out
