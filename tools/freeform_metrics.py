"""The acceptance numbers of a freeform run from its result.npz (docs/surfaces.md).

python tools/freeform_metrics.py results/panda_freeform/result.npz
"""

import sys

import numpy as np

a = np.load(sys.argv[1])
t = a["t"]
ep = np.abs(a["e_p"]).max(axis=1)
df = (a["f_true"] - a["f_d"])[:, 0]
fd = float(np.abs(a["f_d"]).max())
after = t >= float(sys.argv[2]) if len(sys.argv) > 2 else t >= 0
print(f"max |e_p| {1e3 * ep.max():.3f} mm (from t = {t[after][0]:g} s: "
      f"{1e3 * ep[after].max():.3f} mm)")
print(f"rms(f_true - f_d) {np.sqrt(np.mean(df**2)):.3f} N = "
      f"{100 * np.sqrt(np.mean(df**2)) / fd:.2f} % of f_d (from t = {t[after][0]:g} s: "
      f"{100 * np.sqrt(np.mean(df[after]**2)) / fd:.2f} %)")
print(f"min f_true {a['f_true'].min():.2f} N, contact always: {bool(np.all(a['active']))}")
