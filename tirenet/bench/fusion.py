"""Drive-cycle benchmark of the integrated friction estimator (``tirenet bench fusion``).

A car drives a route at 80 km/h (default) over segments of different surfaces; in
each segment the driver rolls freely, brakes gently (about 25 % of the surface's
peak), brakes hard (past the peak, ABS), and corners (to about 90 % of the peak). Two
measurement streams are produced:

- the inner-liner accelerometer of the front-left tire
  (:func:`tirenet.sensing.rig.simulate_run` in chunks of a few revolutions at the
  current conditions), processed with the checkpoint card's feature settings
  (:meth:`~tirenet.classify.onnx_cnn.OnnxSurfaceClassifier.inputs_from_run`) and its
  CNN into per-revolution class probabilities (the class list is the card's);
- 100 Hz slip ratio, slip angle, Fx, Fy and load of the same tire. With
  ``force_source="observers"`` (default: the estimators must never read the
  simulator's forces or slips) they are the outputs of
  :class:`~tirenet.estimation.vehicle_state.VehicleStateEstimator` fed by production
  sensor models (:mod:`tirenet.vehicle.sensors`) of a
  :class:`~tirenet.vehicle.two_track.TwoTrackVehicle` driving the cycle
  (:func:`_observer_streams`): the estimators never see the simulator's forces or
  slips. With ``force_source="direct"`` (the earlier stand-in) they are Magic
  Formula forces of one tire at ``fz_n`` with white noise (``force_noise_frac`` of
  Fz, ``slip_noise``), at constant speed, and the slip profile is scaled to the
  surface's peak slips.

The force estimators (:class:`~tirenet.estimation.RealtimeEstimator` fx and fy, and
mz with the direct source only), the classifier alone and the fusion
(:class:`~tirenet.estimation.FrictionFusion` on the classifier, fx and fy) run on
these measurements only; the truth (the tire's longitudinal peak friction on the
current surface at the static front-left load, ``mu_x``; ``fz_n`` with the direct
source) is read by the scoring alone. The fy estimate is mapped to the longitudinal
peak with the tire's own ``mu_x/mu_y`` ratio at the load (a property of the tire
file, not of the road).

Limitations (stated): one tire is scored; the truth ignores the load transfer
(the tire's peak friction varies a few per cent with load); the car has no Mz
observer, so the Mz estimator runs only with the direct source (where it is scored
but not fused: the brush moment model does not settle on Magic Formula tires,
BENCHMARKS.md Table 3); the surface changes instantly between two control steps.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence, cast

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from tirenet.classify.onnx_cnn import OnnxSurfaceClassifier  # noqa: E402
from tirenet.estimation import FrictionFusion, RealtimeEstimator  # noqa: E402
from tirenet.errors import ConfigError, InputError  # noqa: E402
from tirenet.estimation.fusion import class_friction_map  # noqa: E402
from tirenet.sensing.rig import TIRES, RunConditions, simulate_run  # noqa: E402
from tirenet.tire.magic_formula import MagicFormula  # noqa: E402
from tirenet.tire.surfaces import get_surface  # noqa: E402
from tirenet.tire.tables import pure_slip_peak  # noqa: E402
from tirenet.tire.tir import SAMPLE_TIR_61  # noqa: E402
from tirenet.truth import Truth, scoring  # noqa: E402
from tirenet.vehicle.plants import NOMINAL_PLANT, Plant  # noqa: E402
from tirenet.vehicle.sensors import CarSensorSuite  # noqa: E402  (importable here, its earlier home)

__all__ = ["CycleConfig", "run_fusion_bench", "format_fusion", "plot_fusion", "TARGETS", "FORCE_SOURCES",
           "run_fusion_population", "format_fusion_population"]

TARGETS = {"within_frac": 0.95, "reconverge_s": 1.0, "update_us": 50.0}
FORCE_SOURCES = ("observers", "direct")
"""Targets: fused within +/-10 % for >= 95 % of the cycle, re-convergence <= 1 s."""


_SPUN_SIDESLIP_RAD = 0.5
"""A front-left slip angle beyond this (about 29 deg) means the car spun: the cycle stops
with an error instead of scoring estimators on a car going sideways. The cycle's driver
spins the car with segments of 10-15 s on the default route (its bend's ramp to 90 % of
the peak lateral acceleration scales with the segment); the default 20 s is safe."""

_SLIP_LOCKED = -0.95
"""Measured slip ratios at or below this are a locked wheel: not fed to the Fx estimator."""

@dataclass(frozen=True)
class CycleConfig:
    """The drive cycle.

    Attributes
    ----------
    route : tuple of str
        Surfaces of the segments, in order (must be classes of the checkpoint).
    segment_s : float
        Duration of each segment [s].
    speed_kmh : float
        Vehicle speed [km/h].
    fz_n : float
        Wheel load [N].
    pressure_pa : float
        Inflation pressure [Pa].
    rate_hz : float
        Force/slip measurement rate [Hz].
    force_noise_frac : float
        Std of the Fx, Fy measurement noise as a fraction of Fz.
    mz_noise_nm : float
        Std of the Mz measurement noise [N m].
    slip_noise : float
        Std of the slip-ratio and slip-angle [rad] measurement noise.
    tir_path : str
        Tire model of the force data.
    rig_tire : str
        Tire of the accelerometer simulation (:data:`tirenet.sensing.rig.TIRES`).
    chunk_rev : int
        Revolutions per accelerometer simulation chunk.
    band : float
        Accuracy band for the scoring (0.1 = +/-10 %).
    seed : int
    force_source : {"observers", "direct"}
        Where the estimators' force and slip inputs come from. ``"observers"`` (default):
        a two-track car drives the cycle, production sensor models
        (:mod:`tirenet.vehicle.sensors`) read it and
        :class:`~tirenet.estimation.vehicle_state.VehicleStateEstimator` turns the
        readings into the front-left wheel's slip ratio, slip angle, Fx, Fy and load;
        ``fz_n``, ``force_noise_frac``, ``mz_noise_nm`` and ``slip_noise`` are then
        unused (the load is the car's, the errors are the observers'). ``"direct"``:
        the earlier stand-in, Magic Formula forces of one tire at ``fz_n`` plus white
        noise (``force_noise_frac`` of Fz, ``slip_noise``).
    """

    route: tuple[str, ...] = ("regular_asphalt", "wet_asphalt", "gravel", "smooth_asphalt", "rough_asphalt")
    segment_s: float = 20.0
    speed_kmh: float = 80.0
    fz_n: float = 4000.0
    pressure_pa: float = 2.3e5
    rate_hz: float = 100.0
    force_noise_frac: float = 0.03
    mz_noise_nm: float = 2.0
    slip_noise: float = 0.002
    tir_path: str = str(SAMPLE_TIR_61)
    rig_tire: str = "205/55R16"
    chunk_rev: int = 3
    band: float = 0.10
    seed: int = 0
    force_source: str = "observers"

    def __post_init__(self) -> None:
        if self.force_source not in FORCE_SOURCES:
            raise ConfigError(f"force_source must be one of {FORCE_SOURCES}, got {self.force_source!r}")


def _profile(t: np.ndarray, seg_s: float, kappa_pk: np.ndarray, alpha_pk: np.ndarray):
    """Slip ratio and slip angle of the manoeuvres within each segment (fractions of the peak slips)."""
    u = (t % seg_s) / seg_s  # phase within the segment
    sr = np.zeros_like(t)
    sa = np.zeros_like(t)

    def bump(lo, hi, ramp):  # trapezoid 0 -> 1 -> 0 over [lo, hi] (phase units)
        up = np.clip((u - lo) / ramp, 0, 1)
        down = np.clip((hi - u) / ramp, 0, 1)
        return np.minimum(up, down)

    sr -= 0.08 * kappa_pk * bump(0.20, 0.35, 0.05)  # gentle braking (~30 % utilisation)
    sr -= 1.3 * kappa_pk * bump(0.50, 0.65, 0.06)   # hard braking (past the peak, ABS-like)
    sa += 0.9 * alpha_pk * bump(0.75, 0.95, 0.08)   # cornering
    return sr, sa


def _set_surface(veh, surface: str) -> None:
    """Switch a :class:`~tirenet.vehicle.two_track.TwoTrackVehicle` to another surface.

    The simulator has one surface per instance; the route changes it between control
    steps by swapping the tire table (cached per friction scale in ``two_track``).
    """
    veh.set_surface(surface)


STREAM_KEYS = ("sr_m", "sa_m", "fx_m", "fy_m", "fz_m", "v_m", "sr", "sa", "fx", "fy", "fz", "v")
"""The per-step stream of the drive-cycle benches: the front-left wheel's estimated slip
ratio, slip angle [rad], Fx, Fy, Fz [N] and speed [m/s] (``*_m``), then the plant's truth of
the same (forces from the plant's own tire table), for scoring."""


def stream_row(e, veh) -> tuple:
    """One step of :data:`STREAM_KEYS` from the state estimate ``e`` and the plant ``veh``."""
    fx_t, fy_t = veh.table.lookup(veh.slip_ratio[0], veh.slip_angle_rad[0], veh.fz_n[0],
                                  veh.left_mirrored)
    return (e.slip_ratio[0], e.slip_angle_rad[0], e.fx_n[0], e.fy_n[0], e.fz_n[0], e.speed_mps,
            veh.slip_ratio[0], veh.slip_angle_rad[0], float(fx_t), float(fy_t), veh.fz_n[0],
            veh.vx_mps)


def _observer_streams(cfg: CycleConfig, rng: np.random.Generator, t: np.ndarray, seg: np.ndarray,
                      mu_peak_seg: np.ndarray, plant: Plant | None = None) -> dict[str, np.ndarray]:
    """Drive the cycle with the two-track car; the front-left wheel's observer outputs.

    A driver (part of the simulated world, so it may read the truth) holds
    ``cfg.speed_kmh`` with a rear drive torque (PI, traction-limited, so that the
    front-left wheel rolls freely between the manoeuvres, as in the slip profile of
    the ``"direct"`` source), brakes gently
    (all four wheels, to about 25 % of the surface's peak friction), brakes hard with
    the Bosch-style ABS of :mod:`tirenet.control.abs` per axle (fed the *estimated*
    speed, 0.8 s bursts so that the car does not stop), and corners to about 90 % of
    the peak lateral acceleration in a right-hand bend (PI on the lateral acceleration;
    the front-left wheel is the outer one). The readings of
    the default production sensors (:mod:`tirenet.vehicle.sensors`: IMU with noise,
    bias and scale error; 48-tooth wheel-speed sensors; steering and pressure sensors)
    go to :class:`~tirenet.estimation.vehicle_state.VehicleStateEstimator` at
    ``cfg.rate_hz``; the drive torques are known to it (powertrain CAN).

    The car driven is ``plant`` (None: the nominal car on ``cfg.tir_path``, the exact
    model); the estimator and the ABS keep the nominal car and ``cfg.tir_path`` (the
    nominal tire) and its rolling radius. The driver is part of the simulated world (it
    reads the plant's mass and brake gains to aim its gentle braking).

    Returns per control step: ``sr_m, sa_m, fx_m, fy_m, fz_m, v_m`` (the estimator's FL
    slip ratio, slip angle [rad], Fx, Fy, Fz [N] and the car's speed [m/s]), and the truth
    for the accelerometer simulation and the scoring: ``sr, sa, fx, fy, fz, v`` (FL wheel;
    car speed [m/s]).
    """
    from tirenet.control.abs import BoschABS, Measurements
    from tirenet.estimation.observers import ObserverParams
    from tirenet.estimation.vehicle_state import VehicleStateEstimator
    from tirenet.vehicle.longitudinal import G_MPS2 as g
    from tirenet.vehicle.two_track import TwoTrackVehicle

    dt = 1.0 / cfg.rate_hz
    v_set = cfg.speed_kmh / 3.6
    if plant is None:
        veh = TwoTrackVehicle(surface=cfg.route[0], tir_path=cfg.tir_path)
    else:
        veh = TwoTrackVehicle(surface=cfg.route[0], plant=plant)
    veh.reset(v_set)
    # the control unit's design data: the nominal car and tire, never the simulator's
    nominal = ObserverParams(tir_path=cfg.tir_path)
    re = nominal.radius()
    # the driver (simulated world) aims its braking with the car it drives
    re_w = veh.rolling_radius_m
    m = veh.params.vehicle.mass_kg
    gains = veh.params.brake_gains_nm_per_pa
    sensors = CarSensorSuite(veh, rng)
    est = VehicleStateEstimator(nominal, dt)
    abs_ctl = BoschABS(nominal.planar.vehicle, re_m=re)
    p_max = nominal.planar.vehicle.brakes.p_max_pa
    n_sub = int(round(dt / veh.dt))
    keys = STREAM_KEYS
    out = {k: np.empty(t.size) for k in keys}
    v_int = 0.0
    delta_i = 0.0
    cur = -1
    in_hard = False
    e = None
    acc_x = 0.0
    rd = veh.omega_radps.copy()
    pm = np.zeros(4)
    for i in range(t.size):
        if seg[i] != cur:
            cur = int(seg[i])
            _set_surface(veh, cfg.route[cur])
        mu = float(mu_peak_seg[cur])
        u = (t[i] % cfg.segment_s) / cfg.segment_s
        p_cmd = np.zeros(4)
        td = np.zeros(4)
        gentle = _bump(u, 0.20, 0.35, 0.05)
        hard = 0.50 <= u < 0.50 + 0.8 / cfg.segment_s
        corner = _bump(u, 0.70, 0.90, 0.08)     # straight again before the next surface
        if hard:
            if not in_hard:
                abs_ctl.reset()
                in_hard = True
            w2 = np.array([0.5 * (rd[0] + rd[1]), 0.5 * (rd[2] + rd[3])])
            meas = Measurements(float(t[i]), w2, e.speed_mps if e is not None else v_set, acc_x,
                                np.array([pm[0], pm[2]]), 0.8)
            pa = np.clip(abs_ctl.act(meas), 0.0, p_max)
            p_cmd = np.array([pa[0], pa[0], pa[1], pa[1]])
        else:
            in_hard = False
            if gentle > 0.0:
                a_b = 0.25 * mu * g * gentle
                p_cmd[:] = min(m * a_b * re_w / gains.sum(), veh.p_max_pa)
            else:   # speed hold, PI, rear drive, traction-limited
                err = v_set - veh.vx_mps
                v_int = min(max(v_int + dt * err, -5.0), 5.0)
                a_cmd = min(max(0.8 * err + 0.3 * v_int, 0.0), 0.2 * mu * g)
                td[2:] = 0.5 * m * a_cmd * re_w + 0.5 * (0.015 * m * g) * re_w
        # right-hand corner: the front-left wheel is the outer, loaded one
        ay_t = -0.9 * mu * g * corner
        vv = max(veh.vx_mps, 5.0)
        # yaw damping: steer against a yaw rate beyond the steady one (keeps the car
        # from spinning at the limit, as a driver does)
        damp = -0.05 * (veh.yaw_rate_radps - ay_t / vv)
        if corner > 0.0:
            ff = ay_t * veh.params.vehicle.wheelbase_m / vv ** 2
            delta_i = min(max(delta_i + dt * 0.02 * (ay_t - veh.ay_mps2), -0.1), 0.05)
            delta = min(max(ff + delta_i + damp, -0.12), 0.12)
        else:
            delta_i = 0.0
            delta = min(max(damp, -0.05), 0.05)
        for _ in range(n_sub):
            veh.step(delta, p_cmd, 1, td)
            sensors.advance(veh)
        f = sensors.frame(veh, delta * veh.params.steering_ratio, dt, drive_torque_nm=td)
        rd, pm, acc_x = f.wheel_speed_radps, f.pressure_pa, float(f.accel_mps2[0])
        e = est.step(f)
        if abs(veh.slip_angle_rad[0]) > _SPUN_SIDESLIP_RAD:
            raise ConfigError(f"the drive cycle's driver spun the car at t = {t[i]:.2f} s "
                              f"(front-left slip angle {math.degrees(veh.slip_angle_rad[0]):.0f} deg) "
                              f"at speed_kmh = {cfg.speed_kmh:g} with segment_s = {cfg.segment_s:g}: "
                              "choose a lower speed or longer segments")
        for k, val in zip(STREAM_KEYS, stream_row(e, veh)):
            out[k][i] = val
    return out


def _bump(u: float, lo: float, hi: float, ramp: float) -> float:
    """Trapezoid 0 -> 1 -> 0 over the phase interval ``[lo, hi]`` (scalar ``_profile`` bump)."""
    return float(min(min(max((u - lo) / ramp, 0.0), 1.0), min(max((hi - u) / ramp, 0.0), 1.0)))


def run_fusion_bench(checkpoint: str | Path, cfg: CycleConfig = CycleConfig(),
                     progress: Callable[[Iterable], Iterable] | None = None, *,
                     plant: Plant | None = None) -> dict:
    """Simulate the cycle, run every estimator, score them; returns a JSON-ready dict.

    ``plant``: the car and tire the simulator drives (observers source only; None: the
    nominal car on ``cfg.tir_path``, the exact model). The estimators keep the nominal
    tire ``cfg.tir_path`` and the nominal car; the truth (the plant tire's longitudinal
    peak friction per segment at the plant's static front-left load, the simulator's
    speed, slips and forces) is kept in a :class:`tirenet.truth.Truth` and read by the
    scoring only. The signal processing is given the observers' speed estimate.
    """
    rng = np.random.default_rng(cfg.seed)
    clf = OnnxSurfaceClassifier(checkpoint)
    missing = [s for s in cfg.route if s not in clf.classes]
    if missing:
        raise InputError(f"route surfaces {missing} are not classes of the classifier {clf.classes}")
    observers = cfg.force_source == "observers"
    if plant is not None and not observers:
        raise ConfigError("plant= drives the two-track car: it needs force_source='observers'")
    mf = MagicFormula.from_tir(cfg.tir_path)        # the estimators' nominal tire
    if observers:   # the car's static front-left load: truth and class map refer to it
        from tirenet.vehicle.two_track import PlanarParams
        fz = float(PlanarParams().static_wheel_loads_n[0])
        fz_plant = (fz if plant is None
                    else float(plant.planar_params(PlanarParams()).static_wheel_loads_n[0]))
        mf_plant = mf if plant is None else plant.tire_model()
    else:
        fz = fz_plant = cfg.fz_n
        mf_plant = mf
    v = cfg.speed_kmh / 3.6
    n_seg = len(cfg.route)
    dt = 1.0 / cfg.rate_hz
    t = np.arange(int(round(n_seg * cfg.segment_s * cfg.rate_hz))) * dt
    seg = np.minimum((t // cfg.segment_s).astype(int), n_seg - 1)
    scales = np.array([get_surface(s).mf_mu_scale for s in cfg.route])
    # the nominal tire's pure-slip peaks per surface, (slip, friction), shape (n_seg, 2) each
    pk_x = np.array([pure_slip_peak(mf, fz, s, "x") for s in scales])
    pk_y = np.array([pure_slip_peak(mf, fz, s, "y") for s in scales])
    sr, sa = _profile(t, cfg.segment_s, pk_x[seg, 0], pk_y[seg, 0])
    mu_x_file = float(mf.peak_friction(fz, direction="x"))

    # truth: the plant tire's longitudinal peak friction on each surface (scoring only)
    mu_true_seg = np.array([pure_slip_peak(mf_plant, fz_plant, s, "x")[1] for s in scales])
    # estimator side: the nominal tire's mu_x/mu_y ratio (a property of the tire file, it
    # does not vary with the scale)
    ratio_xy = float(np.median(pk_x[:, 1] / pk_y[:, 1]))
    mu_true = mu_true_seg[seg]
    if observers:
        # the driver (simulated world) aims at the plant tire's friction; a plant tire
        # whose lateral peak is below its longitudinal one is cornered to its lateral peak
        mu_drive = mu_true_seg if plant is None else np.minimum(mu_true_seg, np.array(
            [pure_slip_peak(mf_plant, fz_plant, s, "y")[1] for s in scales]))
        st = _observer_streams(cfg, rng, t, seg, mu_drive, plant)
        sr, sa, v_t, fz_t = st["sr"], st["sa"], st["v"], st["fz"]
        sr_m, sa_m, fx_m, fy_m, fz_m = st["sr_m"], st["sa_m"], st["fx_m"], st["fy_m"], st["fz_m"]
        v_m = st["v_m"]          # the observers' speed: what the signal processing is given
        util = np.hypot(st["fx"], st["fy"]) / (mu_true * fz_t)
        mz_m = None
    else:
        # force measurements (MF combined slip, package convention)
        f = mf.forces(sr, sa, fz, mu_scale=scales[seg])
        fx_m = f.fx + rng.normal(0, cfg.force_noise_frac * fz, t.size)
        fy_m = f.fy + rng.normal(0, cfg.force_noise_frac * fz, t.size)
        mz_m = f.mz + rng.normal(0, cfg.mz_noise_nm, t.size)
        sr_m = sr + rng.normal(0, cfg.slip_noise, t.size)
        sa_m = sa + rng.normal(0, cfg.slip_noise, t.size)
        v_t = np.full(t.size, v)
        v_m = v_t                # the stand-in's constant speed (its cycle's set speed)
        fz_t = fz_m = np.full(t.size, fz)
        util = np.hypot(f.fx, f.fy) / (mu_true * fz)
    truth = Truth("fusion bench", mu_true=mu_true, mu_true_segments=mu_true_seg, utilization=util,
                  speed_mps=v_t, slip_ratio=sr, slip_angle_rad=sa, fz_n=fz_t,
                  plant=plant if plant is not None else NOMINAL_PLANT)
    # the simulator's side of the rig chunks (the hardware's stand-in) runs on the truth;
    # it is not an estimator: it is handed the arrays, not the record
    sim_v, sim_sr, sim_sa, sim_fz = v_t, sr, sa, fz_t
    del v_t, sr, sa, fz_t, mu_true, util

    # accelerometer -> per-revolution class probabilities (chunks at the current conditions)
    tire = TIRES[cfg.rig_tire]
    rev_t_list: list[Any] = []
    rev_p_list: list[Any] = []
    starts = []
    t0 = 0.0
    while t0 < t[-1]:   # chunks of chunk_rev revolutions at the current speed
        starts.append(t0)
        i = min(int(t0 * cfg.rate_hz), t.size - 1)
        t0 += cfg.chunk_rev * 2 * math.pi * tire.radius_m / max(float(sim_v[i]), 3.0)
    starts.append(t0)
    for c, t0 in enumerate(progress(starts[:-1]) if progress else starts[:-1]):
        i = min(int(t0 * cfg.rate_hz), t.size - 1)
        j = max(min(int(starts[c + 1] * cfg.rate_hz), t.size), i + 1)
        vc = max(float(np.mean(sim_v[i:j])), 3.0)
        cond = RunConditions(cfg.route[seg[i]], vc, fz_n=float(np.mean(sim_fz[i:j])),
                             pressure_pa=cfg.pressure_pa,
                             slip_ratio=float(np.clip(np.mean(sim_sr[i:j]), -0.85, 0.95)),
                             slip_angle_rad=float(np.clip(np.mean(sim_sa[i:j]), -0.34, 0.34)), tire=tire)
        run, _truth = simulate_run(cond, rng, n_rev=cfg.chunk_rev + 1)
        # the checkpoint card's feature settings (classes, side inputs), not hard-coded;
        # speed and slip as the car measures them (the observers' streams)
        v_meas = max(float(np.mean(v_m[i:j])), 0.1)
        inputs, res = clf.inputs_from_run(run.radial, run.circumferential, run.fs_hz, speed_mps=v_meas,
                                          slip_ratio=float(np.mean(sr_m[i:j])),
                                          slip_angle_rad=float(np.mean(sa_m[i:j])))
        if res.n_accepted == 0:
            continue
        p = clf.predict_proba(inputs)
        for k in range(res.n_accepted):
            rev_t_list.append(t0 + res.trailing_idx[k] / run.fs_hz)
            rev_p_list.append(p[k])
    rev_t = np.asarray(rev_t_list)
    rev_p = np.asarray(rev_p_list)
    order = np.argsort(rev_t)
    rev_t, rev_p = rev_t[order], rev_p[order]

    # estimators on the measurements
    names = ("fx", "fy") if mz_m is None else ("fx", "fy", "mz")   # no Mz observer in the car
    ests = {m: RealtimeEstimator(m, a=float(cast(float, mf.contact_half_length(fz))) if m == "mz" else None)
            for m in names}
    cm, cv = class_friction_map(clf.classes, tire=mf, fz_n=fz)
    fusion = FrictionFusion(clf.classes)
    fusion.state.class_mu, fusion.state.class_var = list(cm), list(cv)
    clf_only = FrictionFusion(clf.classes)
    clf_only.state.class_mu, clf_only.state.class_var = list(cm), list(cv)
    out = {k: np.empty(t.size) for k in names + ("classifier", "fused", "fused_sigma")}
    dominant = []
    r = 0
    for i in range(t.size):
        # a (nearly) locked wheel's slip ratio carries no force-slip information
        # (s/(1+s) -> -inf): the estimator holds its last value there
        e_fx = (ests["fx"].update(float(sr_m[i]), float(fx_m[i]), float(fz_m[i]))
                if sr_m[i] > _SLIP_LOCKED else ests["fx"].estimate)
        e_fy = ests["fy"].update(float(sa_m[i]), float(fy_m[i]), float(fz_m[i]))
        if mz_m is not None:
            out["mz"][i] = ests["mz"].update(float(sa_m[i]), float(mz_m[i]), fz).mu
        fy_as_x = e_fy._replace(mu=e_fy.mu * ratio_xy, mu_std=e_fy.mu_std * ratio_xy)
        fused_out = clf_out = None
        while r < rev_t.size and rev_t[r] <= t[i]:
            fused_out = fusion.update(float(rev_t[r]), class_proba=rev_p[r], slip_ratio=float(sr_m[i]),
                                      slip_angle=float(sa_m[i]))
            clf_out = clf_only.update(float(rev_t[r]), class_proba=rev_p[r], slip_ratio=float(sr_m[i]),
                                      slip_angle=float(sa_m[i]))
            r += 1
        fused_out = fusion.update(float(t[i]), slip_ratio=float(sr_m[i]), slip_angle=float(sa_m[i]),
                                  estimates={"fx": e_fx, "fy": fy_as_x})
        clf_out = clf_only.update(float(t[i]))
        out["fx"][i], out["fy"][i] = e_fx.mu, fy_as_x.mu
        out["classifier"][i] = clf_out.mu
        out["fused"][i], out["fused_sigma"][i] = fused_out.mu, fused_out.sigma
        dominant.append(fused_out.dominant)

    # scoring (the only reader of the truth)
    with scoring():
        mu_true, util = truth.mu_true, truth.utilization
    scores = {}
    changes = [k * cfg.segment_s for k in range(1, n_seg)]
    for name in names + ("classifier", "fused"):
        err = out[name] / mu_true - 1.0
        inside = np.abs(err) <= cfg.band
        reconv: list[float | None] = []
        first: list[float | None] = []
        for tc in changes:
            m = (t >= tc) & (t < tc + cfg.segment_s)
            idx = np.flatnonzero(m)
            bad = idx[~inside[idx]]
            good = idx[inside[idx]]
            first.append(float(t[good[0]] - tc) if good.size else None)
            if bad.size == 0:
                reconv.append(0.0)
            elif bad[-1] == idx[-1]:
                reconv.append(None)  # not inside at the end of the segment
            else:
                reconv.append(float(t[bad[-1] + 1] - tc))
        scores[name] = {"within_frac": float(inside.mean()),
                        "rmse": float(np.sqrt(np.mean((out[name] - mu_true) ** 2))),
                        "reconverge_s": reconv, "first_entry_s": first}
    dom = {s: float(np.mean(np.asarray(dominant) == s)) for s in set(dominant)}
    return {
        "config": asdict(cfg),
        "plant": (plant or NOMINAL_PLANT).describe(),
        "classes": list(clf.classes),
        "mu_true_segments": mu_true_seg.tolist(),
        "mu_x_over_mu_y": ratio_xy,
        "mu_x_file": mu_x_file,
        "scores": scores,
        "dominant_share": dom,
        "revolutions": int(rev_t.size),
        "targets": TARGETS,
        "trace": {"t_s": t.tolist(), "mu_true": mu_true.tolist(), "utilization": util.tolist(),
                  "segment": seg.tolist(), "dominant": dominant,
                  **{k: v.tolist() for k, v in out.items()}},
    }


def format_fusion(res: dict) -> str:
    """Markdown table of :func:`run_fusion_bench`."""
    def rc(v):
        return "never" if v is None else f"{v:.2f}"

    lines = ["| estimator | within +/-10 % | RMSE | first inside after each change [s] | "
             "settled (inside to the segment's end) after each change [s] |",
             "|---|---|---|---|---|"]
    for name, s in res["scores"].items():
        lines.append(f"| {name} | {100 * s['within_frac']:.1f} % | {s['rmse']:.3f} | "
                     f"{', '.join(rc(v) for v in s['first_entry_s'])} | "
                     f"{', '.join(rc(v) for v in s['reconverge_s'])} |")
    fused = res["scores"]["fused"]
    def worst(key):
        vals = fused[key]
        return "never" if any(v is None for v in vals) else f"{max(vals):.2f} s"

    lines += ["", f"Fused: {100 * fused['within_frac']:.1f} % of the cycle within +/-10 % (target >= "
                  f"{100 * res['targets']['within_frac']:.0f} %); after a surface change, worst first "
                  f"entry {worst('first_entry_s')} and worst settling {worst('reconverge_s')} "
                  f"(target <= {res['targets']['reconverge_s']:.0f} s). Dominant source share: "
              + ", ".join(f"{k} {100 * v:.0f} %" for k, v in sorted(res["dominant_share"].items()))]
    return "\n".join(lines)


def plot_fusion(res: dict, path: Path) -> Path:
    """mu_hat +/- sigma over the truth, with utilisation and the surface segments."""
    tr = {k: np.asarray(v) for k, v in res["trace"].items() if k != "dominant"}
    t = tr["t_s"]
    from tirenet.bench.figures import save_figure

    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(13, 7), sharex=True, gridspec_kw={"height_ratios": [3, 1]})
    seg_s = res["config"]["segment_s"]
    for k, s in enumerate(res["config"]["route"]):
        ax.axvspan(k * seg_s, (k + 1) * seg_s, color=f"C{k}", alpha=0.06)
        ax.text(k * seg_s + 0.5, 0.05, get_surface(s).label, fontsize=8)
    ax.plot(t, tr["mu_true"], "k", lw=2, label="true peak friction")
    ax.fill_between(t, tr["mu_true"] * 0.9, tr["mu_true"] * 1.1, color="k", alpha=0.08, label="+/-10 %")
    ax.plot(t, tr["classifier"], color="C2", lw=1, alpha=0.8, label="classifier only")
    ax.plot(t, tr["fx"], color="C1", lw=1, alpha=0.6, label="LM fx only (held)")
    ax.plot(t, tr["fy"], color="C4", lw=1, alpha=0.6, label="LM fy only (held)")
    ax.plot(t, tr["fused"], color="C3", lw=1.6, label="fused")
    ax.fill_between(t, tr["fused"] - tr["fused_sigma"], tr["fused"] + tr["fused_sigma"], color="C3", alpha=0.2)
    ax.set_ylim(0, 1.6)
    ax.set_ylabel("peak friction [-]")
    ax.legend(fontsize=8, ncol=3, loc="upper right")
    ax.grid(alpha=0.3)
    ax2.plot(t, tr["utilization"], color="0.3")
    ax2.set_ylabel("utilisation [-]")
    ax2.set_xlabel("time [s]")
    ax2.grid(alpha=0.3)
    fig.suptitle(f"Integrated friction estimate over the drive cycle ({res['config']['speed_kmh']:.0f} km/h)")
    fig.tight_layout()
    return save_figure(fig, path, dpi=110)


def run_fusion_population(checkpoint: str | Path, seeds: Sequence[int] | None = None,
                          cfg: CycleConfig = CycleConfig(), *, plant: str | Plant = "population",
                          progress: Callable[[Iterable], Iterable] | None = None) -> dict:
    """The drive cycle on report seeds with population plants.

    Every seed drives its plant (:func:`tirenet.vehicle.plants.plant_for_seed`;
    ``"nominal"``: the exact model, a labelled comparison; a :class:`Plant`: that one) with
    its own noise (``cfg.seed`` is replaced by the seed). A spin of the cycle's driver on
    the first seed raises (:class:`~tirenet.errors.ConfigError`, as the one-seed bench);
    on a later seed it is recorded (``failed_seeds``). Returns per-seed scores and, per
    estimator, :func:`tirenet.bench.stats.summarize` of the share within the band (worse
    low) and of the RMSE (worse high), the share of seeds meeting the fused target, and the
    runtime.
    """
    import time
    from dataclasses import replace

    from tirenet.bench.stats import summarize
    from tirenet.seeds import REPORT_SEEDS, check_report_seeds
    from tirenet.vehicle.plants import bench_plant

    if cfg.force_source != "observers":
        raise ConfigError("the population cycle drives plants: it needs force_source='observers'")
    seeds = check_report_seeds(REPORT_SEEDS) if seeds is None else tuple(int(s) for s in seeds)
    t0 = time.perf_counter()
    per_seed: list[dict[str, Any]] = []
    for s in (progress(seeds) if progress else seeds):
        # "nominal": the bench's own exact-model path (plant=None)
        p: Plant | None = None if plant == "nominal" else bench_plant(plant, s)
        try:
            res = run_fusion_bench(checkpoint, replace(cfg, seed=int(s)), plant=p)
        except ConfigError as exc:
            # the cycle's driver spun the car: on the first seed the cycle settings are the
            # likely cause (a user error, as in the one-seed bench); later, this plant's
            # spin is reported in the result, not hidden
            if not per_seed:
                raise
            per_seed.append({"seed": int(s), "plant": (p or NOMINAL_PLANT).describe(), "error": str(exc)})
            continue
        per_seed.append({"seed": int(s), "plant": res["plant"], "mu_true_segments": res["mu_true_segments"],
                         "scores": res["scores"], "dominant_share": res["dominant_share"]})
    ok = [r for r in per_seed if "error" not in r]
    summary: dict[str, Any] = {}
    if ok:
        for name in ok[0]["scores"]:
            summary[name] = {
                "within_frac": summarize([r["scores"][name]["within_frac"] for r in ok], worse="low"),
                "rmse": summarize([r["scores"][name]["rmse"] for r in ok], worse="high")}
    fused_ok = [r["scores"]["fused"]["within_frac"] >= TARGETS["within_frac"] for r in ok]
    return {"config": asdict(cfg), "seeds": list(seeds),
            "plant": plant if isinstance(plant, str) else plant.describe(),
            "per_seed": per_seed, "summary": summary, "targets": TARGETS,
            "fused_target_share": float(np.mean(fused_ok)) if ok else 0.0,
            "failed_seeds": [r["seed"] for r in per_seed if "error" in r],
            "runtime_s": time.perf_counter() - t0}


def format_fusion_population(res: dict) -> str:
    """Markdown table of :func:`run_fusion_population`."""
    from tirenet.bench.stats import format_summary

    lines = ["| estimator | within +/-10 %: median [90 % CI] (worst) | RMSE: median [90 % CI] (worst) |",
             "|---|---|---|"]
    for name, s in res["summary"].items():
        lines.append(f"| {name} | {format_summary(s['within_frac'], '.3f')} | "
                     f"{format_summary(s['rmse'], '.3f')} |")
    n_ok = len(res["per_seed"]) - len(res["failed_seeds"])
    lines += ["", f"Fused within +/-10 % for >= {100 * res['targets']['within_frac']:.0f} % of the cycle "
                  f"on {100 * res['fused_target_share']:.0f} % of {n_ok} seeds"
                  + (f"; the cycle's driver spun the car on seeds {res['failed_seeds']} (not scored)"
                     if res["failed_seeds"] else "")
                  + f". {len(res['seeds'])} seeds, {res['runtime_s']:.0f} s."]
    return "\n".join(lines)
