"""The heightfield's interpolation error on two grid spacings (docs/surfaces.md).

    python tools/heightfield_error.py

Samples h = A sin(2πu/L) cos(πv/L) (A = 1 cm, L = 30 cm) on grids of 21 and 41 nodes a
side and prints the largest error of h, ∇h, ∇²h at 300 random points at least 2 cm from
the edges, and the ratios (16, 8, 4 for orders 4, 3, 2).
"""

import numpy as np

from vsc_force.model.freeform import HeightField

A, L = 0.01, 0.3
a, b = 2 * np.pi / L, np.pi / L


def wave(u, v):
    """The test surface's height, gradient and Hessian at (u, v)."""
    s, c, sv, cv = np.sin(a * u), np.cos(a * u), np.sin(b * v), np.cos(b * v)
    return (A * s * cv, A * np.array([a * c * cv, -b * s * sv]),
            A * np.array([[-a * a * s * cv, -a * b * c * sv], [-a * b * c * sv, -b * b * s * cv]]))


uv = np.random.default_rng(2).uniform(0.02, L - 0.02, (300, 2))
errors = []
for n in (21, 41):
    hf = HeightField.from_function(lambda u, v: wave(u, v)[0], [0, 0, 0], L / (n - 1), (n, n))
    e = np.zeros(3)
    for u, v in uv:
        got, want = hf.height(u, v), wave(u, v)
        e = np.maximum(e, [abs(got[k] - want[k]).max() for k in range(3)])
    errors.append(e)
    print(f"spacing {1e3 * L / (n - 1):.1f} mm: |h| {e[0]:.2e} m, |grad h| {e[1]:.2e}, "
          f"|hess h| {e[2]:.2e} 1/m")
print("ratios", np.round(errors[0] / errors[1], 1).tolist())
