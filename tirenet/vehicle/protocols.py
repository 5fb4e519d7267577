"""Vehicle test protocols: FMVSS 126 (sine with dwell, slowly increasing steer).

The standard's numbers and criteria live here, beside the vehicle models, so that the
environments (``tirenet/ESC-v0``), the benches and users' scripts share one copy. The
ISO 3888-2 lane-change course and its driver are in :mod:`tirenet.vehicle.driver`.

Sources
-------
[FMVSS126] 49 CFR 571.126, *Electronic stability control systems for light vehicles*,
    S5.2 (yaw-rate ratio and responsiveness criteria) and S7.5-S7.9 (slowly increasing
    steer, sine with dwell), https://www.ecfr.gov/current/title-49/part-571/section-571.126
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from tirenet.vehicle.longitudinal import G_MPS2
from tirenet.vehicle.plants import Plant
from tirenet.vehicle.two_track import PlanarParams, TwoTrackVehicle

__all__ = [
    "SWD_FREQ_HZ", "SWD_DWELL_S", "RAMP_RATE_DPS", "A_TARGET_G", "A_UTILISATION",
    "YRR_1_0_MAX", "YRR_1_75_MAX", "LAT_DISP_MIN_M", "LAT_DISP_T_S", "LAT_DISP_FROM_FACTOR",
    "STEER_START_S", "TAIL_S",
    "SteeringAmplitude",
    "find_steering_amplitude",
    "sine_with_dwell_angle",
    "fmvss126_criteria",
]

# FMVSS 126 (49 CFR 571.126, S5.2 and S7.5-S7.9)
SWD_FREQ_HZ = 0.7
SWD_DWELL_S = 0.5
RAMP_RATE_DPS = 13.5
A_TARGET_G = 0.3
A_UTILISATION = 1.0 / 3.0     # ours: on surfaces where 0.3 g is > 1/3 of the maximum
YRR_1_0_MAX = 0.35
YRR_1_75_MAX = 0.20
LAT_DISP_MIN_M = 1.83
LAT_DISP_T_S = 1.07
LAT_DISP_FROM_FACTOR = 5.0    # the responsiveness criterion applies from 5A on
STEER_START_S = 0.5           # straight running before the beginning of steer (ours)
TAIL_S = 2.0                  # simulated after completion of steer (>= 1.75 s)


def sine_with_dwell_angle(t_s: np.ndarray | float, amplitude: float, *,
                          t_start_s: float = STEER_START_S, freq_hz: float = SWD_FREQ_HZ,
                          dwell_s: float = SWD_DWELL_S) -> np.ndarray | np.float64:
    """FMVSS 126 steering-wheel angle: 0.7 Hz sine, 500 ms dwell at the second peak.

    ``amplitude*sin(2*pi*f*tau)`` for ``tau = t - t_start`` in ``[0, 0.75/f)``, then
    ``-amplitude`` for ``dwell_s``, then the last quarter of the sine back to 0; 0
    before and after. The completion of steer is at ``t_start + 1/f + dwell_s``.
    """
    w = 2.0 * math.pi * freq_hz
    t1 = 0.75 / freq_hz
    t2 = t1 + dwell_s
    t3 = 1.0 / freq_hz + dwell_s
    if isinstance(t_s, float):
        # scalar fast path (the envs call it every physics step); same numpy sine as below
        ts = t_s - t_start_s
        if ts < 0.0 or ts >= t3:
            return np.float64(0.0)
        if ts < t1:
            return amplitude * np.sin(w * ts)
        if ts < t2:
            return np.float64(-amplitude)
        return amplitude * np.sin(w * (ts - dwell_s))
    tau = np.asarray(t_s, dtype=float) - t_start_s
    out = np.where(tau < 0.0, 0.0,
          np.where(tau < t1, amplitude * np.sin(w * tau),
          np.where(tau < t2, -amplitude,
          np.where(tau < t3, amplitude * np.sin(w * (tau - dwell_s)), 0.0))))
    return out


def fmvss126_criteria(t_s: np.ndarray, yaw_rate_radps: np.ndarray, y_m: np.ndarray, *,
                      t_start_s: float = STEER_START_S, freq_hz: float = SWD_FREQ_HZ,
                      dwell_s: float = SWD_DWELL_S, first_lobe_sign: float = 1.0,
                      lateral_applies: bool = True) -> dict[str, Any]:
    """FMVSS 126 criteria of one sine-with-dwell run (S5.2.1-S5.2.3).

    Parameters
    ----------
    t_s, yaw_rate_radps, y_m : numpy.ndarray
        Time [s], yaw rate [rad/s] and lateral position of the CG in the initial-heading
        frame [m], sampled together (linear interpolation between samples).
    t_start_s, freq_hz, dwell_s
        Beginning of steer and the profile (:func:`sine_with_dwell_angle`).
    first_lobe_sign : float
        +1 if the first steering lobe is to the left.
    lateral_applies : bool
        Whether the responsiveness criterion counts (amplitudes >= 5A).

    Returns
    -------
    dict
        ``r_peak_radps`` (first peak of the yaw rate after the steering changes sign, of
        the second lobe's sign; the largest one if no local peak is found),
        ``yrr_1_0``, ``yrr_1_75`` (``r(t)/r_peak`` at 1.0 s / 1.75 s after completion of
        steer; None when the run ended before), ``lateral_displacement_m`` (at 1.07 s after
        the beginning of steer, positive toward the first lobe), ``pass_yrr_1_0``,
        ``pass_yrr_1_75``, ``pass_lateral`` (True when it does not apply), ``passed``.
    """
    t = np.asarray(t_s, float)
    r = np.asarray(yaw_rate_radps, float) * first_lobe_sign
    y = np.asarray(y_m, float) * first_lobe_sign
    t_sign = t_start_s + 0.5 / freq_hz
    t_cos = t_start_s + 1.0 / freq_hz + dwell_s
    q = -r  # second lobe positive
    idx = np.nonzero(t >= t_sign)[0]
    r_peak = None
    if idx.size:
        seg = q[idx]
        for k in range(1, seg.size - 1):
            if seg[k] > 0.0 and seg[k] >= seg[k - 1] and seg[k] > seg[k + 1]:
                r_peak = float(seg[k])
                break
        if r_peak is None and np.max(seg) > 0.0:
            r_peak = float(np.max(seg))

    def at(tt: float, x: np.ndarray) -> float | None:
        if t.size == 0 or tt > t[-1] + 1e-9 or tt < t[0]:
            return None
        return float(np.interp(tt, t, x))

    yrr = {}
    for key, dt in (("yrr_1_0", 1.0), ("yrr_1_75", 1.75)):
        qv = at(t_cos + dt, q)
        yrr[key] = None if (qv is None or r_peak is None) else qv / r_peak
    lat = at(t_start_s + LAT_DISP_T_S, y)
    p1 = yrr["yrr_1_0"] is not None and yrr["yrr_1_0"] <= YRR_1_0_MAX
    p2 = yrr["yrr_1_75"] is not None and yrr["yrr_1_75"] <= YRR_1_75_MAX
    pl = (not lateral_applies) or (lat is not None and lat >= LAT_DISP_MIN_M)
    return {
        "r_peak_radps": r_peak,
        "yrr_1_0": yrr["yrr_1_0"],
        "yrr_1_75": yrr["yrr_1_75"],
        "lateral_displacement_m": lat,
        "lateral_applies": bool(lateral_applies),
        "pass_yrr_1_0": bool(p1),
        "pass_yrr_1_75": bool(p2),
        "pass_lateral": bool(pl),
        "passed": bool(p1 and p2 and pl),
    }


@dataclass(frozen=True)
class SteeringAmplitude:
    """Result of the slowly increasing steer test.

    Attributes
    ----------
    a_deg : float
        ``A``: steering-wheel angle at ``target_g`` [deg].
    target_g : float
        Lateral acceleration that defines A [g]: 0.3, or ``ay_max/3`` where 0.3 g is more
        than a third of the surface's maximum (ours, e.g. packed snow).
    ay_max_g : float
        Largest lateral acceleration reached in the ramp [g].
    """

    a_deg: float
    target_g: float
    ay_max_g: float


@lru_cache(maxsize=256)
def find_steering_amplitude(surface: str, params: PlanarParams | None = None,
                            tir_path: str | None = None, speed_kmh: float = 80.0,
                            plant: Plant | None = None) -> SteeringAmplitude:
    """FMVSS 126 slowly increasing steer (S7.6) at constant speed, left, on ``surface``.

    ``plant`` (a :class:`~tirenet.vehicle.plants.Plant`): run the test on that plant
    (``params`` is then the nominal car it perturbs, ``tir_path`` must be None). The
    standard measures A on the vehicle under test, so a simulated test of a plant finds
    A on the plant: it is a step of the test protocol, not something the ESC computes
    (no controller or estimator sees it), like the test driver's steering robot.

    Steering-wheel angle rises at 13.5 deg/s from straight running at ``speed_kmh``,
    speed held by a drive torque on the front wheels (ideal cruise control), until the
    lateral acceleration has not grown for 1 s or the angle reaches 270 deg. A is the
    angle at which the (true, unfiltered) lateral acceleration first reaches the target
    (linear interpolation). *Simplified*: one direction (the standard averages left and
    right runs, and takes A from a linear regression of filtered data).
    """
    veh = TwoTrackVehicle(params, surface, tir_path, plant=plant)
    v0 = speed_kmh / 3.6
    veh.reset(v0)
    ratio = veh.params.steering_ratio
    sw, ay = [0.0], [0.0]
    best, t_best, t = 0.0, 0.0, 0.0
    while True:
        t += 0.01
        d_sw = math.radians(RAMP_RATE_DPS) * t
        if d_sw > math.radians(270.0) or t - t_best > 1.0:
            break
        drive = 4000.0 * max(0.0, v0 - veh.vx_mps)
        veh.step(d_sw / ratio, None, 10, np.array([drive, drive, 0.0, 0.0]))
        sw.append(d_sw)
        ay.append(veh.ay_mps2)
        if veh.ay_mps2 > best:
            best, t_best = veh.ay_mps2, t
    sw_a, ay_a = np.array(sw), np.array(ay)
    ay_max = float(np.max(ay_a))
    target = min(A_TARGET_G * G_MPS2, A_UTILISATION * ay_max)
    k = int(np.argmax(ay_a >= target))
    a = np.interp(target, ay_a[k - 1:k + 1], sw_a[k - 1:k + 1])
    return SteeringAmplitude(math.degrees(float(a)), target / G_MPS2, ay_max / G_MPS2)

