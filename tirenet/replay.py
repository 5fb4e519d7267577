"""Replay of recorded, timestamped, asynchronous sensor streams through the estimators.

A real car's signals arrive on their own clocks (CAN wheel speeds in bursts, a 104 Hz
IMU, a 10 Hz GNSS receiver whose fixes are logged 0.2 s late). :func:`replay` takes them
as they were logged (:class:`DriveLog`: one :class:`Stream` per signal, each with its own
time stamps) and runs the control-unit chain at a fixed period ``dt`` on one clock:

- at each step ``t_k`` every stream contributes what had arrived by ``t_k``: the latest
  wheel-speed and steering frames (zero-order hold: an ECU reads the last CAN frame), the
  mean of the IMU samples since the previous step (the ECU's anti-alias average; the
  last one if none arrived);
- the frame goes to :class:`~tirenet.estimation.VehicleStateEstimator` (speed, sideslip,
  loads, forces, slips, the EKF's friction scale with its validity flag);
- with ``use_gnss``, each GNSS fix (at its own fix time) corrects the wheel-speed scale
  (a one-state Kalman filter on the ratio of GNSS speed to the wheels' median, the
  rolling radius the car's ESC assumes is not the true one) and, brought to the present
  with the estimator's own speed change since the fix time, the speed filter;
- per wheel a longitudinal and a lateral :class:`~tirenet.estimation.RealtimeEstimator`
  on the estimator's slips and forces (not fed within ``GLITCH_HOLDOFF_S`` of a
  wheel-speed glitch, ``StateEstimate.wheel_glitch``: outliers at the source), and a
  :class:`~tirenet.estimation.FrictionFusion` of the two (no intelligent-tire
  classifier on a production car: its prior, flagged ``valid=False``, where no
  estimate exists).

The caller never resamples. Nothing here reads a reference ("truth") signal: the
scoring helpers (:func:`score_speed`) take the reference separately.

:func:`load_comma2k19` reads the CSV folder of the comma2k19 example segment
(``shared/data/real/comma2k19/``, its README) into a :class:`DriveLog`;
:func:`load_comma2k19_reference` reads its post-processed pose speed for scoring only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from collections.abc import Callable, Iterable
from typing import Any, NamedTuple, cast

import numpy as np

from tirenet.constants import G_UNIT_MPS2
from tirenet.estimation.fusion import FrictionFusion
from tirenet.estimation.realtime import RealtimeEstimator
from tirenet.estimation.vehicle_state import SensorFrame, VehicleStateEstimator
from tirenet.estimation.observers import observer_params
from tirenet.vehicle.presets import TOYOTA_RAV4, CarPreset
from tirenet.errors import FileFormatError, InputError
from tirenet.sensing.rigdata import read_csv_table

__all__ = [
    "GNSS_SPEED_SIGMA_MPS",
    "DriveLog",
    "ReplayResult",
    "Stream",
    "comma2k19_report",
    "load_comma2k19",
    "load_comma2k19_reference",
    "replay",
    "score_speed",
]

DEG = math.pi / 180.0
PROGRESS_STEPS = 100
"""Steps of :func:`replay` per progress tick (1 s of data at the default ``dt``)."""
GNSS_SPEED_SIGMA_MPS = 0.1
"""One-sigma error assumed for a GNSS speed [m/s] (ours: twice the 0.05 m/s velocity
accuracy of u-blox M8 receivers' datasheets, for multipath and the fix-time mapping)."""
WHEEL_SCALE_Q_PER_S = 1e-6
"""Random-walk intensity of the wheel-speed scale [1/s] (ours: tire wear and pressure
change the rolling radius by ~0.1 % over minutes)."""
WHEEL_SCALE_SIGMA0 = 0.03
"""Prior one-sigma of the wheel-speed scale [-] (ours: rolling radii differ by +-3 % from
the nominal with load, pressure, wear and tire make)."""
GLITCH_HOLDOFF_S = 0.5
"""After a wheel-speed glitch (``StateEstimate.wheel_glitch``) the friction estimators are
not fed for this long [s] (ours: the glitch's transient in the sideslip EKF's ``vy``
and the force filters decays within ~0.3 s)."""
SCALE_MAX_ACCEL_MPS2 = 0.3
"""The wheel-speed scale learns from a GNSS fix only while the wheels' speed changes by
less than this around the fix time [m/s^2] (ours: the fix-time mapping and the wheel
readings' age are each uncertain by some 10 ms, 0.3 m/s^2 x 20 ms = 0.006 m/s, below
the GNSS speed noise)."""
MIN_SPEED_FRICTION_MPS = 5.0
"""Slowest speed at which the friction estimators are fed [m/s] (ours: below it the slip
denominators amplify the wheel-speed quantisation)."""


class Stream(NamedTuple):
    """One logged signal: time stamps ``t_s`` (n,) [s], strictly sortable, and values (n, ...)."""

    t_s: np.ndarray
    values: np.ndarray


@dataclass
class DriveLog:
    """Asynchronous streams of one drive, in tirenet's frames and units.

    Attributes
    ----------
    wheel_speed_mps : Stream
        Four wheel speeds (FL, FR, RL, RR) [m/s] as the car reports them (its own
        rolling-radius scale), values (n, 4).
    accel_mps2 : Stream
        Specific force in ISO body axes (x forward, y left, z up; ``f_z`` about +g at
        rest) [m/s^2], values (n, 3).
    gyro_radps : Stream
        Body rates ISO (p, q, r) [rad/s], values (n, 3).
    steering_wheel_rad : Stream
        Steering-wheel angle, positive left [rad], values (n,).
    gnss_speed_mps : Stream or None
        GNSS ground speed [m/s] at the fix times (``t_s`` = fix time on the log clock),
        values (n,).
    gnss_logged_s : ndarray or None
        When each GNSS fix became available (log time) [s], (n,): a fix is used only
        from then on.
    pressure_pa : Stream or None
        Wheel brake pressures [Pa] (n, 4); None: not on the bus (treated as 0).
    notes : dict
        What the loader did (axis mapping, mount alignment), for the report.
    """

    wheel_speed_mps: Stream
    accel_mps2: Stream
    gyro_radps: Stream
    steering_wheel_rad: Stream
    gnss_speed_mps: Stream | None = None
    gnss_logged_s: np.ndarray | None = None
    pressure_pa: Stream | None = None
    notes: dict | None = None


@dataclass
class ReplayResult:
    """Outputs of :func:`replay` at the step times ``t_s`` (k,) [s].

    speed_mps (k,); sideslip_rad (k,); yaw_rate_radps (k,); mu_scale, mu_scale_std (k,)
    and mu_scale_valid (k,) bool: the EKF's friction scale; wheel_scale (k,): the
    wheel-speed scale in use (1 without GNSS); fx_mu, fx_std, fx_valid, fy_mu, fy_std,
    fy_valid (k, 4): the per-wheel real-time estimators; fused_mu, fused_sigma,
    fused_valid (k, 4): the per-wheel fusion; faults: the estimator's fault counts.
    """

    t_s: np.ndarray
    speed_mps: np.ndarray
    sideslip_rad: np.ndarray
    yaw_rate_radps: np.ndarray
    mu_scale: np.ndarray
    mu_scale_std: np.ndarray
    mu_scale_valid: np.ndarray
    wheel_scale: np.ndarray
    fx_mu: np.ndarray
    fx_std: np.ndarray
    fx_valid: np.ndarray
    fy_mu: np.ndarray
    fy_std: np.ndarray
    fy_valid: np.ndarray
    fused_mu: np.ndarray
    fused_sigma: np.ndarray
    fused_valid: np.ndarray
    faults: dict

    def friction_outputs(self):
        """``{name: (value, sigma, valid)}`` of every friction output, arrays (k,) or (k, 4)."""
        return {"ekf_mu_scale": (self.mu_scale, self.mu_scale_std, self.mu_scale_valid),
                "fx": (self.fx_mu, self.fx_std, self.fx_valid),
                "fy": (self.fy_mu, self.fy_std, self.fy_valid),
                "fused": (self.fused_mu, self.fused_sigma, self.fused_valid)}


def _check_stream(name: str, s: Stream, width: int | None) -> Stream:
    t = np.asarray(s.t_s, dtype=float).ravel()
    v = np.asarray(s.values, dtype=float)
    if t.size == 0:
        raise InputError(f"stream {name} is empty")
    if v.shape[0] != t.size or (width is not None and v.shape[1:] != (width,)) or (
            width is None and v.ndim != 1):
        raise InputError(f"stream {name}: values of shape {v.shape} do not match "
                         f"{t.size} time stamps x {width or 1}")
    if not np.all(np.isfinite(t)):
        raise InputError(f"stream {name}: time stamps must be finite")
    order = np.argsort(t, kind="stable")
    return Stream(t[order], v[order])


def _latest_index(t_stream: np.ndarray, t_grid: np.ndarray) -> np.ndarray:
    """Index of the latest sample at or before each grid time (-1: none yet)."""
    return np.searchsorted(t_stream, t_grid, side="right") - 1


def replay(log: DriveLog, preset: CarPreset | str = TOYOTA_RAV4, *, dt: float = 0.01,
           use_gnss: bool = True, friction: bool = True,
           gnss_sigma_mps: float = GNSS_SPEED_SIGMA_MPS,
           progress: Callable[[Iterable], Iterable] | None = None) -> ReplayResult:
    """Run the estimator chain over a :class:`DriveLog` (module docstring).

    Parameters
    ----------
    log : DriveLog
        The streams, each on its own time stamps.
    preset : CarPreset or str
        The nominal car (:mod:`tirenet.vehicle.presets`).
    dt : float
        Control period [s], in (0, 0.05].
    use_gnss : bool
        Use the GNSS speed (scale of the wheel speeds and speed updates).
    friction : bool
        Run the per-wheel real-time friction estimators and the fusion.
    gnss_sigma_mps : float
        One-sigma error of a GNSS speed [m/s].
    progress : callable, optional
        Wraps an iterable (``tqdm``), advanced every :data:`PROGRESS_STEPS` steps of ``dt``.

    Returns
    -------
    ReplayResult
    """
    ws = _check_stream("wheel_speed_mps", log.wheel_speed_mps, 4)
    acc = _check_stream("accel_mps2", log.accel_mps2, 3)
    gyr = _check_stream("gyro_radps", log.gyro_radps, 3)
    ste = _check_stream("steering_wheel_rad", log.steering_wheel_rad, None)
    prs = None if log.pressure_pa is None else _check_stream("pressure_pa", log.pressure_pa, 4)
    gnss = None
    if use_gnss:
        if log.gnss_speed_mps is None:
            raise InputError("use_gnss=True but the log has no gnss_speed_mps stream")
        gnss = _check_stream("gnss_speed_mps", log.gnss_speed_mps, None)
        avail = (gnss.t_s if log.gnss_logged_s is None
                 else np.asarray(log.gnss_logged_s, float)[np.argsort(log.gnss_speed_mps.t_s,
                                                                      kind="stable")])
    if not (math.isfinite(dt) and 0 < dt <= 0.05):
        raise InputError(f"dt must be in (0, 0.05] s, got {dt!r}")
    params = observer_params(preset)
    est = VehicleStateEstimator(params, dt=dt)
    re = est.re
    t0 = max(ws.t_s[0], acc.t_s[0], gyr.t_s[0], ste.t_s[0])
    t1 = min(ws.t_s[-1], acc.t_s[-1], gyr.t_s[-1], ste.t_s[-1])
    if not t1 > t0 + dt:
        raise InputError("the streams do not overlap in time")
    grid = t0 + dt * np.arange(int((t1 - t0) / dt) + 1)
    k = grid.size
    iw, ist = _latest_index(ws.t_s, grid), _latest_index(ste.t_s, grid)
    ia_hi = _latest_index(acc.t_s, grid)
    ig_hi = _latest_index(gyr.t_s, grid)
    ip = None if prs is None else _latest_index(prs.t_s, grid)
    acc_c = np.vstack([np.zeros((1, 3)), np.cumsum(acc.values, axis=0)])
    gyr_c = np.vstack([np.zeros((1, 3)), np.cumsum(gyr.values, axis=0)])

    out = {n: np.full(k, np.nan) for n in ("speed", "beta", "r", "mu", "mu_std", "scale")}
    mu_valid = np.zeros(k, dtype=bool)
    w4 = {n: np.full((k, 4), np.nan) for n in ("fx_mu", "fx_std", "fy_mu", "fy_std",
                                               "fused_mu", "fused_sigma")}
    b4 = {n: np.zeros((k, 4), dtype=bool) for n in ("fx_valid", "fy_valid", "fused_valid")}
    rt_x = [RealtimeEstimator("fx") for _ in range(4)]
    rt_y = [RealtimeEstimator("fy") for _ in range(4)]
    fusions = [FrictionFusion(("dry_asphalt",)) for _ in range(4)]
    # wheel-speed scale (GNSS / wheels), one-state Kalman filter
    scale, p_scale = 1.0, WHEEL_SCALE_SIGMA0 ** 2
    hist_v = np.zeros(k)         # estimator speed per step (GNSS delay compensation)
    hist_wmed = np.zeros(k)      # median wheel speed per step [m/s], car's scale
    g_next = 0
    zero4 = np.zeros(4)
    ia_lo = ig_lo = -1
    t_glitch = -math.inf
    from tirenet.bench.results import ticks

    tick = ticks(progress, -(-k // PROGRESS_STEPS))   # one tick per PROGRESS_STEPS steps
    for j in range(k):
        if j % PROGRESS_STEPS == PROGRESS_STEPS - 1 or j == k - 1:
            tick()
        t = grid[j]
        a_hi, g_hi = ia_hi[j], ig_hi[j]
        if a_hi > ia_lo:
            f = (acc_c[a_hi + 1] - acc_c[ia_lo + 1]) / (a_hi - ia_lo)
        else:
            f = acc.values[max(a_hi, 0)]
        if g_hi > ig_lo:
            gy = (gyr_c[g_hi + 1] - gyr_c[ig_lo + 1]) / (g_hi - ig_lo)
        else:
            gy = gyr.values[max(g_hi, 0)]
        ia_lo, ig_lo = a_hi, g_hi
        wv = ws.values[max(iw[j], 0)]
        hist_wmed[j] = float(np.median(wv))
        frame = SensorFrame(
            gyro_radps=gy, accel_mps2=f, wheel_speed_radps=wv * scale / re,
            steering_wheel_rad=float(ste.values[max(ist[j], 0)]),
            pressure_pa=zero4 if ip is None else cast(Stream, prs).values[max(ip[j], 0)])
        s = est.step(frame)
        if gnss is not None:
            while g_next < gnss.t_s.size and avail[g_next] <= t:
                tf, z = gnss.t_s[g_next], float(gnss.values[g_next])
                g_next += 1
                jf = int(round((tf - t0) / dt))
                if not (0 <= jf <= j) or not math.isfinite(z):
                    continue
                j_a, j_b = max(jf - 10, 0), min(jf + 10, j)
                a_fix = (hist_wmed[j_b] - hist_wmed[j_a]) / max((j_b - j_a) * dt, dt)
                if hist_wmed[jf] > MIN_SPEED_FRICTION_MPS and abs(a_fix) < SCALE_MAX_ACCEL_MPS2:
                    # scale: z = scale * wheels(tf); measurement of the ratio
                    r_meas = (gnss_sigma_mps / hist_wmed[jf]) ** 2 + 0.003 ** 2
                    p_scale += WHEEL_SCALE_Q_PER_S * (tf - t0 if g_next == 1 else 0.1)
                    kk = p_scale / (p_scale + r_meas)
                    scale += kk * (z / hist_wmed[jf] - scale)
                    p_scale *= 1.0 - kk
                est.speed_measurement_update(max(z + s.speed_mps - hist_v[jf], 0.0),
                                             gnss_sigma_mps)
            s_speed = float(est.state["speed"][0][0])
        else:
            s_speed = s.speed_mps
        hist_v[j] = s_speed
        out["speed"][j], out["beta"][j], out["r"][j] = s_speed, s.sideslip_rad, s.yaw_rate_radps
        out["mu"][j], out["mu_std"][j], out["scale"][j] = s.mu_scale, s.mu_scale_std, scale
        mu_valid[j] = s.mu_scale_valid
        if s.wheel_glitch.any():
            t_glitch = t
        if friction:
            quiet = t - t_glitch > GLITCH_HOLDOFF_S
            for w in range(4):
                ex, ey = rt_x[w].estimate, rt_y[w].estimate
                if (quiet and s_speed > MIN_SPEED_FRICTION_MPS and s.wheel_valid[w]
                        and s.fz_n[w] > 0):
                    kap = float(np.clip(s.slip_ratio[w], -0.99, 10.0))
                    alp = float(np.clip(s.slip_angle_rad[w], -1.5, 1.5))
                    ex = rt_x[w].update(kap, float(s.fx_n[w]), float(s.fz_n[w]))
                    ey = rt_y[w].update(alp, float(s.fy_n[w]), float(s.fz_n[w]))
                fo = fusions[w].update(float(t - t0), estimates={"fx": ex, "fy": ey},
                                       slip_ratio=float(np.clip(s.slip_ratio[w], -1.0, 10.0)))
                w4["fx_mu"][j, w], w4["fx_std"][j, w] = ex.mu, ex.mu_std
                w4["fy_mu"][j, w], w4["fy_std"][j, w] = ey.mu, ey.mu_std
                b4["fx_valid"][j, w], b4["fy_valid"][j, w] = ex.valid, ey.valid
                w4["fused_mu"][j, w], w4["fused_sigma"][j, w] = fo.mu, fo.sigma
                b4["fused_valid"][j, w] = fo.valid
    return ReplayResult(
        t_s=grid, speed_mps=out["speed"], sideslip_rad=out["beta"], yaw_rate_radps=out["r"],
        mu_scale=out["mu"], mu_scale_std=out["mu_std"], mu_scale_valid=mu_valid,
        wheel_scale=out["scale"], faults=est.fault_counts, **w4, **b4)


# --- comma2k19 ------------------------------------------------------------------------------
def _read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    return read_csv_table(path, "comma2k19 file", FileFormatError)


def _mount_rotation(f_dev_iso: np.ndarray) -> tuple[np.ndarray, float, float]:
    """Rotation taking the device's ISO-mapped axes to the car's, from the mean specific force.

    Assumes the car's mean specific force over the log is straight up (a level road and
    no net acceleration on average); it then fixes the mount's pitch and roll, not its
    yaw. Returns ``(R (3, 3), pitch_rad, roll_rad)`` with ``f_car = R @ f_dev``.
    """
    m = f_dev_iso.mean(axis=0)
    g = np.linalg.norm(m)
    if not 0.5 * G_UNIT_MPS2 < g < 1.5 * G_UNIT_MPS2:   # the unit g: a sanity scale
        raise InputError(f"mean specific force {g:.2f} m/s^2 is not gravity: not an IMU log")
    pitch = math.atan2(m[0], math.hypot(m[1], m[2]))   # +: device x tilted up (reads +g)
    roll = math.atan2(-m[1], m[2])
    cp, sp, cr, sr = math.cos(pitch), math.sin(pitch), math.cos(roll), math.sin(roll)
    # undo roll about x, then pitch about y
    rx = np.array([[1, 0, 0], [0, cr, sr], [0, -sr, cr]])
    ry = np.array([[cp, 0, -sp], [0, 1, 0], [sp, 0, cp]])
    return ry @ rx, pitch, roll


def load_comma2k19(folder: str | Path) -> DriveLog:
    """The comma2k19 segment's CSVs as a :class:`DriveLog` (no reference signals read).

    Wheel speeds from ``wheel_speeds.csv``; IMU from the dashcam (``imu_accelerometer``,
    ``imu_gyro``: device x forward, y right, z down -> ISO ``(x, -y, -z)``), rotated by
    the mount's pitch and roll estimated from the log's mean specific force
    (:func:`_mount_rotation`; the README's 3.8 deg pitch is found so, its 0.8 deg yaw is
    not corrected); steering from ``steering_angle.csv`` (deg, positive left); GNSS
    speed from ``gnss_ublox.csv`` at its fix times, available from its logging times. No
    brake pressure is on the bus (README): none is given.
    """
    d = Path(folder)
    _, w = _read_csv(d / "wheel_speeds.csv")
    _, a = _read_csv(d / "imu_accelerometer.csv")
    _, g = _read_csv(d / "imu_gyro.csv")
    _, st = _read_csv(d / "steering_angle.csv")
    hdr, gn = _read_csv(d / "gnss_ublox.csv")
    flip = np.array([1.0, -1.0, -1.0])
    f_iso = a[:, 1:4] * flip
    rot, pitch, roll = _mount_rotation(f_iso)
    f_car = f_iso @ rot.T
    w_car = (g[:, 1:4] * flip) @ rot.T
    i_fix, i_spd = hdr.index("fix_time_s"), hdr.index("speed_mps")
    return DriveLog(
        wheel_speed_mps=Stream(w[:, 0], w[:, 1:5]),
        accel_mps2=Stream(a[:, 0], f_car),
        gyro_radps=Stream(g[:, 0], w_car),
        steering_wheel_rad=Stream(st[:, 0], st[:, 1] * DEG),
        gnss_speed_mps=Stream(gn[:, i_fix], gn[:, i_spd]),
        gnss_logged_s=gn[:, 0],
        notes={"mount_pitch_deg": math.degrees(pitch), "mount_roll_deg": math.degrees(roll),
               "imu_axes": "device (x fwd, y right, z down) -> ISO (x, -y, -z), then mount "
                           "pitch/roll from the mean specific force"},
    )


def load_comma2k19_reference(folder: str | Path) -> Stream:
    """The post-processed pose speed (``pose.csv``) [m/s]: for scoring only."""
    hdr, p = _read_csv(Path(folder) / "pose.csv")
    return Stream(p[:, 0], p[:, hdr.index("speed_mps")])


def score_speed(t_s: np.ndarray, speed_mps: np.ndarray, reference: Stream, *,
                t_windows: tuple = ()) -> dict:
    """Speed error against a reference at the reference's own times.

    The estimate is interpolated linearly to the reference times inside its span.
    Returns ``rms_pct`` (RMS of the relative error, %), ``max_pct`` (largest
    ``|error|/reference``, %), ``bias_pct`` and, per window ``(t_start, t_end)`` in
    ``t_windows`` (log time), the largest relative error there (``window_max_pct``).
    """
    t_ref, v_ref = reference
    m = (t_ref >= t_s[0]) & (t_ref <= t_s[-1]) & (v_ref > 1.0)
    v = np.interp(t_ref[m], t_s, speed_mps)
    e = (v - v_ref[m]) / v_ref[m]
    res: dict[str, Any] = {"rms_pct": 100 * float(np.sqrt(np.mean(e ** 2))),
           "max_pct": 100 * float(np.max(np.abs(e))), "bias_pct": 100 * float(np.mean(e)),
           "n": int(m.sum())}
    win = []
    for a, b in t_windows:
        mm = (t_ref[m] >= a) & (t_ref[m] <= b)
        win.append(100 * float(np.max(np.abs(e[mm]))) if mm.any() else math.nan)
    res["window_max_pct"] = win
    return res


COMMA2K19_GLITCHES_S = ((1.4, 1.8), (5.7, 6.6), (34.2, 34.5), (38.2, 38.9))
"""Front-wheel speed excursions of the comma2k19 segment (its README), seconds after the
first wheel-speed sample; scored with 0.2 s margins."""


def comma2k19_report(folder: str | Path, progress: Callable[[Iterable], Iterable] | None = None) -> dict:
    """Replay a comma2k19-format folder with and without GNSS; the figures of BENCHMARKS.md,
    "Real-data replay (comma2k19)".

    The reference (``pose.csv``) is read after the replays, for scoring only. Returns a
    JSON-ready dict: per mode the speed scores (:func:`score_speed`, glitch windows of
    :data:`COMMA2K19_GLITCHES_S`), the largest sideslip [deg], NaN count, and per
    friction output the number of valid samples and of valid samples with sigma < 0.1;
    and the raw four-wheel mean's speed scores. ``progress`` wraps an iterable (``tqdm``)
    for each of the two replays, advanced every :data:`PROGRESS_STEPS` steps.
    """
    log = load_comma2k19(folder)
    runs = {"no_gnss": replay(log, use_gnss=False, progress=progress),
            "gnss": replay(log, use_gnss=True, progress=progress)}
    ref = load_comma2k19_reference(folder)
    t_first = float(log.wheel_speed_mps.t_s[0])
    wins = tuple((t_first + a - 0.2, t_first + b + 0.2) for a, b in COMMA2K19_GLITCHES_S)
    w = log.wheel_speed_mps
    rep = {"raw_wheel_mean": score_speed(w.t_s, w.values.mean(axis=1), ref, t_windows=wins),
           "mount": log.notes}
    for name, r in runs.items():
        fr = {}
        n_nan = 0
        for out_name, (v, sd, ok) in r.friction_outputs().items():
            fr[out_name] = {"valid": int(ok.sum()),
                            "valid_sigma_below_0.1": int((ok & (sd < 0.1)).sum())}
            n_nan += int(np.isnan(v).sum())
        for arr in (r.speed_mps, r.sideslip_rad, r.yaw_rate_radps):
            n_nan += int(np.isnan(arr).sum())
        rep[name] = {"speed": score_speed(r.t_s, r.speed_mps, ref, t_windows=wins),
                     "sideslip_max_deg": float(np.degrees(np.max(np.abs(r.sideslip_rad)))),
                     "nan": n_nan, "friction": fr, "wheel_scale_end": float(r.wheel_scale[-1]),
                     "faults": r.faults}
    return rep
