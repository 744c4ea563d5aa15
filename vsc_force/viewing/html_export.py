"""A meshcat window kept in memory, written out as one self-contained HTML page.

:class:`RecordingWindow` stands in for meshcat-python's ``ViewerWindow``: a
``meshcat.Visualizer(window=RecordingWindow())`` accepts the usual ``set_object``,
``set_transform``, ``set_property``, ``set_animation`` and ``delete`` calls, and keeps
the resulting scene tree in this process (no server, no ports). The tree follows the
meshcat server's rules: a new object clears the node's properties, a delete removes the
subtree.

``Visualizer.static_html()`` (which asks the window for its scene) then returns a page
that embeds meshcat's own viewer script (``main.min.js`` from the installed meshcat
package) and the scene's commands as base64 msgpack strings. The page replays them in
order, synchronously, and adds a small overlay: a title, a legend and a clock that shows
the simulated time of the running animation (``t0 + viewer.animator.time`` [s]). It
loads nothing from the network.
"""

from __future__ import annotations

import base64
import html
import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import umsgpack
from meshcat.servers.zmqserver import VIEWER_ROOT


@dataclass(eq=False)
class _Node:
    object: bytes | None = None
    transform: bytes | None = None
    properties: list[bytes] = field(default_factory=list)
    children: dict[str, _Node] = field(default_factory=dict)


@dataclass(frozen=True)
class PageOverlay:
    """Text drawn over the 3D view of the standalone page.

    Attributes:
        title: Page title and heading ("" for none).
        legend: (CSS colour or gradient, text) lines, e.g.
            ``("#d62728", "measured force, 1 cm/N")``.
        time_offset: Simulated time of the animation's first frame [s]; the clock shows
            ``time_offset + animation time``.
        speed: Initial playback rate (the meshcat mixer's ``timeScale``) [-].
    """

    title: str = ""
    legend: Sequence[tuple[str, str]] = ()
    time_offset: float = 0.0
    speed: float = 1.0


class RecordingWindow:
    """An in-memory meshcat window: records the scene instead of sending it to a server.

    Args:
        overlay: Title, legend and clock settings of the page :meth:`get_scene` returns.
    """

    def __init__(self, overlay: PageOverlay | None = None):
        self.overlay = overlay or PageOverlay()
        self._root = _Node()
        self._animation: bytes | None = None
        self.web_url = ""

    # ------------------------------------------------------------------ window API
    def send(self, command) -> None:
        """Record one meshcat command (anything with a ``lower()`` method)."""
        data = command.lower()
        kind = data["type"]
        packed = umsgpack.packb(data)
        if kind == "set_animation":
            self._animation = packed
            return
        path = [p for p in data["path"].split("/") if p]
        if kind == "delete":
            self._delete(path)
            return
        node = self._find(path)
        if kind == "set_object":
            node.object = packed
            node.properties = []
        elif kind == "set_transform":
            node.transform = packed
        elif kind == "set_property":
            node.properties.append(packed)
        else:  # pragma: no cover - meshcat-python sends no other commands here
            raise ValueError(f"unsupported meshcat command {kind!r}")

    def get_scene(self) -> str:
        """The standalone HTML page of the recorded scene (what ``static_html()`` returns)."""
        return page_html(self.commands(), self.overlay)

    def get_image(self):  # pragma: no cover - there is no browser to render an image
        """Not available: an in-memory window has no renderer."""
        raise NotImplementedError("a RecordingWindow has no renderer; open the HTML instead")

    # ------------------------------------------------------------------ scene
    def commands(self) -> list[bytes]:
        """The scene as msgpack meshcat commands, in replay order (animation last)."""
        out: list[bytes] = []
        stack = [self._root]
        while stack:
            node = stack.pop()
            if node.object is not None:
                out.append(node.object)
            out.extend(node.properties)
            if node.transform is not None:
                out.append(node.transform)
            stack.extend(reversed(list(node.children.values())))
        if self._animation is not None:
            out.append(self._animation)
        return out

    def _find(self, path: list[str]) -> _Node:
        node = self._root
        for name in path:
            node = node.children.setdefault(name, _Node())
        return node

    def _delete(self, path: list[str]) -> None:
        if not path:
            self._root = _Node()
            self._animation = None
            return
        parent = self._find(path[:-1])
        parent.children.pop(path[-1], None)


def meshcat_script() -> str:
    """Source of meshcat's bundled viewer script (``main.min.js``)."""
    return (Path(VIEWER_ROOT) / "main.min.js").read_text(encoding="utf-8")


_STYLE = """
body { margin: 0; font-family: sans-serif; }
#meshcat-pane { width: 100vw; height: 100vh; overflow: hidden; }
#vsc-overlay { position: absolute; left: 12px; top: 10px; pointer-events: none;
  color: #111; text-shadow: 0 0 3px #fff, 0 0 3px #fff; }
#vsc-title { font-size: 17px; font-weight: bold; margin-bottom: 2px; }
#vsc-clock { font: bold 22px monospace; margin-bottom: 6px; }
.vsc-legend { font-size: 13px; line-height: 18px; }
.vsc-swatch { display: inline-block; width: 12px; height: 12px; margin-right: 6px;
  vertical-align: -1px; border: 1px solid #333; }
"""

_REPLAY = """
(function () {
  var commands = JSON.parse(document.getElementById("vsc-commands").textContent);
  for (var c = 0; c < commands.length; c++) {
    var text = atob(commands[c]);
    var bytes = new Uint8Array(text.length);
    for (var i = 0; i < text.length; i++) { bytes[i] = text.charCodeAt(i); }
    viewer.handle_command_bytearray(bytes);
  }
  var clock = document.getElementById("vsc-clock");
  var t0 = Number(clock.dataset.t0), speed = Number(clock.dataset.speed);
  viewer.animator.mixer.timeScale = speed;
  function tick() {
    clock.textContent = "t = " + (t0 + viewer.animator.time).toFixed(3) + " s";
    requestAnimationFrame(tick);
  }
  tick();
  window.vscReady = true;
})();
"""


def page_html(commands: Sequence[bytes], overlay: PageOverlay | None = None) -> str:
    """A standalone HTML page that replays meshcat commands with meshcat's viewer script.

    Args:
        commands: msgpack-encoded meshcat commands, replayed in order.
        overlay: Title, legend and clock settings.

    Returns:
        The page (UTF-8 text); it references no external resource.
    """
    overlay = overlay or PageOverlay()
    encoded = json.dumps([base64.b64encode(c).decode("ascii") for c in commands],
                         indent=0)
    legend = "".join(
        f'<div class="vsc-legend"><span class="vsc-swatch" style="background:'
        f'{html.escape(color)}"></span>{html.escape(text)}</div>'
        for color, text in overlay.legend)
    title = html.escape(overlay.title)
    heading = f'<div id="vsc-title">{title}</div>' if overlay.title else ""
    return (
        "<!DOCTYPE html>\n<html>\n<head>\n<meta charset=\"utf-8\">\n"
        f"<title>{title or 'vsc-force'}</title>\n<style>{_STYLE}</style>\n</head>\n<body>\n"
        '<div id="meshcat-pane"></div>\n'
        f'<div id="vsc-overlay">{heading}'
        f'<div id="vsc-clock" data-t0="{overlay.time_offset!r}" '
        f'data-speed="{float(overlay.speed)!r}">t = {overlay.time_offset:.3f} s</div>'
        f"{legend}</div>\n"
        # meshcat's viewer bundle (MIT licence, see meshcat's main.min.js.LICENSE.txt)
        f"<script>\n{meshcat_script()}\n</script>\n"
        '<script>var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));'
        "</script>\n"
        f'<script type="application/json" id="vsc-commands">\n{encoded}\n</script>\n'
        f"<script>{_REPLAY}</script>\n</body>\n</html>\n"
    )
