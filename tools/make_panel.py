"""Write the curved panel of the panda_freeform scenario (a heightfield file).

    python tools/make_panel.py   # -> vsc_force/scenarios/panda_freeform_panel.npy

30 x 30 cm at 2.5 mm (121 x 121 heights [m]): a cylindrical bend of 6 mm across u plus a
±6 mm wave along v, h(u, v) = 0.012 (1 - ((u - 0.15)/0.21)²) + 0.006 sin(2π v/0.3)
cos(π (u - 0.15)/0.3): 1.3 cm of relief, slopes up to 6°, curvature radii down to 0.5 m.
"""

from pathlib import Path

import numpy as np


def panel_height(u, v):
    """The panel's height [m] at the grid coordinates (u, v) [m]."""
    return (0.012 * (1 - ((u - 0.15) / 0.21) ** 2)
            + 0.006 * np.sin(2 * np.pi * v / 0.3) * np.cos(np.pi * (u - 0.15) / 0.3))


if __name__ == "__main__":
    n, d = 121, 0.0025
    u = np.arange(n) * d
    h = panel_height(u[:, None], u[None, :])
    out = (Path(__file__).resolve().parents[1] / "vsc_force" / "scenarios"
           / "panda_freeform_panel.npy")
    np.save(out, h)
    print(out, h.shape, f"relief {1e3 * (h.max() - h.min()):.1f} mm")
