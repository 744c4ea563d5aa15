"""Screenshots and HTML sizes of the built-in scenarios in the viewer (docs/viewing.md).

    python docs/figures/viewing/make_viewing.py --out /tmp/viewing

runs ``vsc-force view NAME --html OUT/NAME.html`` for ``ums2_paper`` and
``panda_tilted_plane`` (full duration), prints each file's size, and takes a t = 1 s
screenshot of each page with headless Chromium into docs/figures/viewing/NAME.png.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[3] / "tests"))
from support.headless import HeadlessChromium

from vsc_force.cli import main as cli

HERE = Path(__file__).resolve().parent
SCENARIOS = ("ums2_paper", "panda_tilted_plane")


def main() -> None:
    """Write the two pages, print their sizes and save the screenshots."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("results/viewing"))
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    for name in SCENARIOS:
        html = args.out / f"{name}.html"
        assert cli(["view", name, "--html", str(html)]) == 0
        print(f"{name}: {html.stat().st_size:,} bytes")
        with HeadlessChromium(width=1000, height=640) as browser:
            page = browser.open(html, seek=1.0)
        (HERE / f"{name}.png").write_bytes(page.screenshot)
        print(f"  errors: {page.errors or 'none'}; external requests: "
              f"{page.external_requests() or 'none'}")


if __name__ == "__main__":
    main()
