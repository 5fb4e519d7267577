"""Wheel-speed frame timing, resolution and noise of the comma2k19 RAV4 minute.

The figures behind :class:`tirenet.vehicle.sensors.CanWheelSpeedSpec`:
``python benchmarks/comma2k19_wheel_timing.py`` (reads ``wheel_speeds.csv`` through
``TIRENET_SHARED_DATA``).
"""

import numpy as np

from tirenet.shared_data import require_shared_data

d = np.loadtxt(require_shared_data("real/comma2k19/wheel_speeds.csv"), delimiter=",", skiprows=1)
t = d[:, 0]
dt = np.diff(t) * 1e3
print(f"frames {len(t)} in {t[-1] - t[0]:.2f} s ({(len(t) - 1) / (t[-1] - t[0]):.1f} Hz)")
print("interval [ms] mean %.2f std %.2f, 5/50/95 %% %.1f/%.1f/%.1f, range %.2f-%.1f"
      % (dt.mean(), dt.std(), *np.percentile(dt, [5, 50, 95]), dt.min(), dt.max()))
kmh = d[:, 1:] * 3.6
print(f"largest deviation from the 0.01 km/h grid: {np.max(np.abs(kmh * 100 - np.round(kmh * 100))) / 100:.1e} km/h")
for c, name in ((1, "fl"), (2, "fr"), (3, "rl"), (4, "rr")):
    v = d[:, c]
    res = np.array([v[i] - np.polyval(np.polyfit(t[i - 10:i + 11] - t[i], v[i - 10:i + 11], 2), 0.0)
                    for i in range(10, len(t) - 10)])
    mad = 1.4826 * np.median(np.abs(res - np.median(res)))
    print(f"{name}: residual about a local quadratic (21 frames) std {res.std():.3f} m/s, 1.4826*MAD {mad:.3f} m/s")
