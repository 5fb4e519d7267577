"""The fusion bench on randomised drive cycles.

``tirenet bench fusion`` (default): one random cycle per seed
(:func:`tirenet.bench.cycles.cycle_for_seed`), driven by the seed's plant
(:func:`tirenet.vehicle.plants.plant_for_seed`). The earlier fixed cycle (five 20 s
segments at 80 km/h) stays in :mod:`tirenet.bench.fusion` (``--cycle fixed``).

Pipeline (design.md, "Truth, plants and seeds")::

    simulate_cycle(cycle, plant, seed)  -> measurements (observer streams, classifier
                                           probabilities per revolution), Truth
    estimate_cycle(measurements)        -> fx / fy / classifier / fused traces (no truth)
    score_cycle(estimates, truth)       -> the bench's figures (:data:`CYCLE_TARGETS`)

Simulation: the two-track car of :mod:`tirenet.vehicle.two_track` (the plant) drives the
route; per segment the tire's friction scale is the catalogue's ``mf_mu_scale`` times the
segment's ``mu_factor``. A driver (the simulated world: it may read the truth) holds the
segment's set speed with the rear axle (PI; drive torque limited to 0.2 mu g, engine
braking to 0.1 mu g; ours), brakes with all four wheels to ``u * mu * g`` in a braking event
and follows ``u * mu * g`` of lateral acceleration in a right-hand bend (PI on the lateral
acceleration with yaw damping and a counter-steer on the body slip angle, :data:`YAW_DAMP_S`,
:data:`BETA_GAIN`), ``mu`` the plant tire's smaller peak
(longitudinal, lateral) at the static front-left load. Production sensor models read the
car, :class:`~tirenet.estimation.vehicle_state.VehicleStateEstimator` (nominal car and
tire) gives the front-left wheel's slip ratio, slip angle, Fx, Fy and load; the
accelerometer of that tire is simulated in chunks of three revolutions
(:func:`tirenet.sensing.rig.simulate_run`, the cycle's rig tire) and classified with the
checkpoint's DSP and CNN, given the observers' speed and slips.

Estimation (measurements and the nominal tire only): the brush
:class:`~tirenet.estimation.RealtimeEstimator` and the Magic Formula
:class:`~tirenet.estimation.MFEstimator` on fx and on fy (the lateral estimate mapped to the
longitudinal peak with the nominal tire's ``mu_x/mu_y``); the slip angle fed to the fy
estimators passes a first-order lag (:data:`FY_LAG_S`) so that it lines up with the
observers' lateral force, which lags the slip (the observers' lateral filter is a random
walk on the axle forces; the wheel-force filter of Fx models its lag, the lateral one does
not). The fusion (:class:`~tirenet.estimation.FrictionFusion` with :data:`CYCLE_FUSION`)
takes the class-to-friction map of the nominal tire as a prior with its honest spread
(:data:`CLASS_EXTRA_REL_STD`) and the force estimators chosen in :data:`FORCE_ESTIMATORS`.

Truth (scoring only): the plant tire's longitudinal peak friction per segment at the
plant's static front-left load, its utilisation ``hypot(Fx, Fy)/(mu Fz)``, the events.

Scored (targets: :data:`CYCLE_TARGETS`, the project's specification): (a) on the stretches
after each segment's first event whose front-left utilisation exceeds 50 % (from that
event's end to the segment's end), the share
of time within +/-10 %; (b) over the whole cycle, the share with the truth inside
``mu_hat +/- 2 sigma``; (c) after each change to a lower friction, the time until the truth
is inside +/-10 % or inside +/-2 sigma (first entry).
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

import numpy as np

from tirenet.bench.cycles import DriveCycle, cycle_for_seed
from tirenet.errors import ConfigError, InputError, TirenetError
from tirenet.tire.magic_formula import MagicFormula
from tirenet.tire.surfaces import get_surface
from tirenet.tire.tables import pure_slip_peak
from tirenet.tire.tir import SAMPLE_TIR_61
from tirenet.truth import Truth, scoring
from tirenet.vehicle.plants import NOMINAL_PLANT, Plant

__all__ = ["simulate_cycle", "estimate_cycle", "score_cycle", "run_cycle_bench",
           "run_cycle_population", "format_cycle_population", "CYCLE_TARGETS", "CYCLE_FUSION",
           "FY_LAG_S", "CLASS_EXTRA_REL_STD", "FORCE_ESTIMATORS"]

CYCLE_TARGETS = {"after_event_within_median": 0.95, "after_event_within_worst": 0.90,
                 "coverage_2sigma": (0.90, 0.98), "lower_change_s": 1.0}
"""The fusion targets on the random cycles (the project's specification; the scores in the
module docstring)."""

RATE_HZ = 100.0
PRESSURE_PA = 2.3e5
CHUNK_REV = 3
BAND = 0.10
_SPUN_SLIP_ANGLE_RAD = 0.5   # as the fixed cycle (tirenet.bench.fusion)
_SLIP_LOCKED = -0.95
YAW_DAMP_S = 0.1
"""The driver's yaw damping [s] (ours: twice the fixed cycle's 0.05, with which the driver
spun the car of tuning seed 0 at the end of a bend at 86 % utilisation)."""
BETA_GAIN = 0.5
"""The driver's counter-steer on the body slip angle [rad/rad] (ours, with the above: no spin
on tuning seed 0)."""
_I_DECAY = 0.995   # per 10 ms step: the bend's steering integrator fades in about 2 s (ours)

FY_LAG_S = 0.02
"""Time constant of the first-order lag on the slip angle fed to the fy estimators [s].
Chosen on tuning seeds (a grid of lags; the residual of a per-segment odd-polynomial fit of
the observers' Fy/Fz on the lagged slip angle lowest at 0.02 s: BENCHMARKS.md, "Moved with the
citation clean-up (session 10)"). The plant has no tire relaxation, so the lag is the
observers' lateral filter's, and small."""

CLASS_EXTRA_REL_STD = 0.14
"""Relative spread added to each class's catalogue spread in the prior: the car's tire is not
the nominal one. Set to the RMS relative deviation of the plant tire's longitudinal peak from the nominal
tire's, measured on the plants of tuning seeds (BENCHMARKS.md, "Moved with the citation
clean-up (session 10)"). The road's own spread about the catalogue value is the catalogue's
``mu_std``."""

FORCE_ESTIMATORS = {"fx": "mf", "fy": "brush"}
"""Which estimator feeds the fusion per channel: ``"brush"`` (RealtimeEstimator) or
``"mf"`` (MFEstimator on the nominal tire). Chosen on tuning seeds 0-3 with
:data:`CYCLE_FUSION` ("whichever the evidence favours"): the MF fx estimator has a slightly lower
median than the brush one but a better worst seed and better coverage; MF on fy was not tried on the final
inputs. Figures: BENCHMARKS.md, "Moved with the citation clean-up (session 10)"."""

CYCLE_FUSION = None  # set below


def _segment_surface(surface: str, factor: float):
    s = get_surface(surface)
    mu = s.mu_peak * factor
    return replace(s, mu_peak=mu, mu_range=(min(s.mu_range[0], mu), max(s.mu_range[1], mu)))


def _drive(cycle: DriveCycle, plant: Plant | None, rng: np.random.Generator, t: np.ndarray,
           seg: np.ndarray, mu_drive: np.ndarray, tir_path: str) -> dict[str, np.ndarray]:
    """The car on the route; the front-left wheel's observer outputs and truth per step."""
    from tirenet.estimation.observers import ObserverParams
    from tirenet.estimation.vehicle_state import VehicleStateEstimator
    from tirenet.vehicle.longitudinal import G_MPS2 as g
    from tirenet.bench.fusion import STREAM_KEYS, stream_row
    from tirenet.vehicle.sensors import CarSensorSuite
    from tirenet.vehicle.two_track import TwoTrackVehicle

    dt = 1.0 / RATE_HZ
    segs = cycle.segments
    starts = cycle.starts_s
    s0 = _segment_surface(segs[0].surface, segs[0].mu_factor)
    veh = (TwoTrackVehicle(surface=s0, tir_path=tir_path) if plant is None
           else TwoTrackVehicle(surface=s0, plant=plant))
    veh.reset(segs[0].speed_kmh / 3.6)
    nominal = ObserverParams(tir_path=tir_path)     # the control unit's design data
    re_w = veh.rolling_radius_m                     # the driver's (simulated world) car
    m = veh.params.vehicle.mass_kg
    gains = veh.params.brake_gains_nm_per_pa
    sensors = CarSensorSuite(veh, rng)
    est = VehicleStateEstimator(nominal, dt)
    n_sub = int(round(dt / veh.dt))
    keys = STREAM_KEYS
    out = {k: np.empty(t.size) for k in keys}
    v_int = 0.0
    delta_i = 0.0
    cur = -1
    for i in range(t.size):
        if seg[i] != cur:
            cur = int(seg[i])
            veh.set_surface(_segment_surface(segs[cur].surface, segs[cur].mu_factor))
            v_int = 0.0
        sg = segs[cur]
        mu = float(mu_drive[cur])
        v_set = sg.speed_kmh / 3.6
        tau = float(t[i] - starts[cur])
        brake = corner = 0.0
        for ev in sg.events:
            lv = ev.level(tau)
            if lv > 0.0:
                if ev.kind == "brake":
                    brake = ev.peak_utilization * lv
                else:
                    corner = ev.peak_utilization * lv
        p_cmd = np.zeros(4)
        td = np.zeros(4)
        if brake > 0.0:
            p_cmd[:] = min(m * brake * mu * g * re_w / gains.sum(), veh.p_max_pa)
        else:   # speed hold, PI, rear axle, traction-limited; engine braking above the set speed
            err = v_set - veh.vx_mps
            v_int = min(max(v_int + dt * err, -5.0), 5.0)
            a_cmd = min(max(0.8 * err + 0.3 * v_int, -0.1 * mu * g), 0.2 * mu * g)
            td[2:] = 0.5 * m * a_cmd * re_w + 0.5 * (0.015 * m * g) * re_w
        ay_t = -mu * g * corner       # right-hand bend: the front-left wheel is the outer one
        vv = max(veh.vx_mps, 5.0)
        # yaw damping and counter-steer on the body slip angle (a driver catches a slide)
        damp = -YAW_DAMP_S * (veh.yaw_rate_radps - ay_t / vv) + BETA_GAIN * veh.beta_rad
        if corner > 0.0:
            ff = ay_t * veh.params.vehicle.wheelbase_m / vv ** 2
            delta_i = min(max(delta_i + dt * 0.02 * (ay_t - veh.ay_mps2), -0.1), 0.05)
            delta = min(max(ff + delta_i + damp, -0.12), 0.12)
        else:
            delta_i *= _I_DECAY
            delta = min(max(delta_i + damp, -0.05), 0.05)
        for _ in range(n_sub):
            veh.step(delta, p_cmd, 1, td)
            sensors.advance(veh)
        e = est.step(sensors.frame(veh, delta * veh.params.steering_ratio, dt, drive_torque_nm=td))
        if abs(veh.slip_angle_rad[0]) > _SPUN_SLIP_ANGLE_RAD:
            raise ConfigError(f"the cycle's driver spun the car at t = {t[i]:.2f} s (front-left "
                              f"slip angle {math.degrees(veh.slip_angle_rad[0]):.0f} deg)")
        for k, val in zip(STREAM_KEYS, stream_row(e, veh)):
            out[k][i] = val
    return out


def simulate_cycle(checkpoint: str | Path, cycle: DriveCycle, plant: Plant | None, seed: int, *,
                   tir_path: str = str(SAMPLE_TIR_61),
                   progress: Callable[[Iterable], Iterable] | None = None) -> tuple[dict, Truth]:
    """Drive ``cycle`` with ``plant`` (None: the nominal car, the exact model).

    Returns
    -------
    measurements : dict
        ``t`` [s], the observers' ``sr, sa, fx, fy, fz, v`` of the front-left wheel, the
        classifier's ``classes``, revolution times ``rev_t`` and probabilities ``rev_p``.
    truth : Truth
        ``mu_true`` per step, ``mu_true_segments``, ``utilization``, ``segment``,
        ``events`` (per segment, absolute start/end [s] and kind), ``cycle``, ``plant``.
    """
    from tirenet.classify.onnx_cnn import OnnxSurfaceClassifier
    from tirenet.sensing.rig import TIRES, RunConditions, simulate_run
    from tirenet.vehicle.two_track import PlanarParams

    rng = np.random.default_rng(seed)
    clf = OnnxSurfaceClassifier(checkpoint)
    missing = [s for s in cycle.route if s not in clf.classes]
    if missing:
        raise InputError(f"route surfaces {missing} are not classes of the classifier {clf.classes}")
    fz_plant = (float(PlanarParams().static_wheel_loads_n[0]) if plant is None
                else float(plant.planar_params(PlanarParams()).static_wheel_loads_n[0]))
    mf_plant = MagicFormula.from_tir(tir_path) if plant is None else plant.tire_model()
    starts = cycle.starts_s
    t = np.arange(int(round(cycle.duration_s * RATE_HZ))) / RATE_HZ
    seg = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(cycle.segments) - 1)
    scales = [get_surface(s.surface).mf_mu_scale * s.mu_factor for s in cycle.segments]
    mu_true_seg = np.array([pure_slip_peak(mf_plant, fz_plant, sc, "x")[1] for sc in scales])
    mu_drive = np.minimum(mu_true_seg, [pure_slip_peak(mf_plant, fz_plant, sc, "y")[1] for sc in scales])
    st = _drive(cycle, plant, rng, t, seg, mu_drive, tir_path)
    mu_true = mu_true_seg[seg]
    util = np.hypot(st["fx"], st["fy"]) / (mu_true * st["fz"])
    events = [[(float(starts[k] + ev.start_s), float(starts[k] + ev.end_s), ev.kind)
               for ev in sg.events] for k, sg in enumerate(cycle.segments)]
    truth = Truth("fusion cycle bench", mu_true=mu_true, mu_true_segments=mu_true_seg,
                  utilization=util, segment=seg, events=events, cycle=cycle,
                  plant=plant if plant is not None else NOMINAL_PLANT,
                  **{k + "_true": st[k] for k in ("sr", "sa", "fx", "fy", "fz", "v")})
    # the rig chunks (the hardware's stand-in) run on the simulator's arrays
    sim_v, sim_sr, sim_sa, sim_fz = st["v"], st["sr"], st["sa"], st["fz"]
    # the CNN's slip-angle side input: the observers' slip angle where the measured force
    # bears it out (SA_CONSISTENCY)
    _, sa_side = _slip_angle_checked({"sa": st["sa_m"], "fy": st["fy_m"]}, tir_path)
    tire = TIRES[cycle.rig_tire]
    chunk_starts = []
    t0 = 0.0
    while t0 < t[-1]:
        chunk_starts.append(t0)
        i = min(int(t0 * RATE_HZ), t.size - 1)
        t0 += CHUNK_REV * 2 * math.pi * tire.radius_m / max(float(sim_v[i]), 3.0)
    chunk_starts.append(t0)
    rev_t: list[float] = []
    rev_p: list[np.ndarray] = []
    it = range(len(chunk_starts) - 1)
    for c in (progress(it) if progress else it):
        t0 = chunk_starts[c]
        i = min(int(t0 * RATE_HZ), t.size - 1)
        j = max(min(int(chunk_starts[c + 1] * RATE_HZ), t.size), i + 1)
        vc = min(max(float(np.mean(sim_v[i:j])), 3.0), 60.0)
        cond = RunConditions(cycle.segments[seg[i]].surface, vc, fz_n=float(np.mean(sim_fz[i:j])),
                             pressure_pa=PRESSURE_PA,
                             slip_ratio=float(np.clip(np.mean(sim_sr[i:j]), -0.85, 0.95)),
                             slip_angle_rad=float(np.clip(np.mean(sim_sa[i:j]), -0.34, 0.34)), tire=tire)
        run, _ = simulate_run(cond, rng, n_rev=CHUNK_REV + 1)
        inputs, res = clf.inputs_from_run(run.radial, run.circumferential, run.fs_hz,
                                          speed_mps=max(float(np.mean(st["v_m"][i:j])), 0.1),
                                          slip_ratio=float(np.mean(st["sr_m"][i:j])),
                                          slip_angle_rad=float(np.mean(sa_side[i:j])))
        if res.n_accepted == 0:
            continue
        p = clf.predict_proba(inputs)
        for k in range(res.n_accepted):
            rev_t.append(t0 + res.trailing_idx[k] / run.fs_hz)
            rev_p.append(p[k])
    order = np.argsort(rev_t)
    meas = {"t": t, "classes": tuple(clf.classes), "rev_t": np.asarray(rev_t)[order],
            "rev_p": np.asarray(rev_p).reshape(-1, len(clf.classes))[order],
            **{k: st[k + "_m"] for k in ("sr", "sa", "fx", "fy", "fz", "v")}}
    return meas, truth


def lag_filter(x: np.ndarray, tau_s: float, dt: float) -> np.ndarray:
    """First-order lag ``y' = (x - y)/tau`` (exact discretisation; ``tau`` 0: ``x``)."""
    x = np.asarray(x, dtype=float)
    if tau_s <= 0.0:
        return x.copy()
    a = 1.0 - math.exp(-dt / tau_s)
    y = np.empty_like(x)
    acc = float(x[0])
    for i, v in enumerate(x):
        acc += a * (float(v) - acc)
        y[i] = acc
    return y


SA_CONSISTENCY = 3.0
"""The observers' slip angle is used only where ``|sa| <= SA_CONSISTENCY*|Fy|/C + 0.02 rad``
(``C`` the nominal tire's cornering stiffness at the nominal static load): the sideslip
estimate of :class:`~tirenet.estimation.vehicle_state.VehicleStateEstimator` was seen to
diverge after a bend near the limit (tuning seed 3: 0.6 rad and growing on a straight with
the true slip angle 0.002 rad and Fy about 0), and such pairs (large slip angle, no force)
would be read as a saturated tire. 3x covers the population's cornering-stiffness spread
(LKY 0.8-1.2) and the bend of the curve up to the peak (|Fy|/C is about half the slip angle
there); 0.02 rad covers the force noise (ours). Elsewhere the fy estimators hold and the
classifier's slip gate is given ``|Fy|/C`` (with the slip angle's sign).

Since the straight-driving bound of the sideslip EKF
(:data:`tirenet.estimation.vehicle_state.VY_STRAIGHT_GATE`) the runaway on the straight is
gone (tuning seed 3: front-left slip angle within 0.003 rad of the truth on the straight
after the bend, was 0.6 rad), but the estimate is still far off inside a bend near the limit
and at its exit (the same bend: 0.17 rad estimated against 0.02 rad true at the exit with
|Fy| 2 kN; the plant's tire is not the nominal one), so the check stays."""


def _slip_angle_checked(meas: dict, tir_path: str) -> tuple[np.ndarray, np.ndarray]:
    from tirenet.vehicle.two_track import PlanarParams

    mf = MagicFormula.from_tir(tir_path)
    fz = float(PlanarParams().static_wheel_loads_n[0])
    c = abs(float(mf.pure_fy(np.array([0.002]), fz)[0] - mf.pure_fy(np.array([-0.002]), fz)[0])) / 0.004
    sa, fy = meas["sa"], meas["fy"]
    ok = np.abs(sa) <= SA_CONSISTENCY * np.abs(fy) / c + 0.02
    gate = np.where(ok, sa, np.sign(sa) * np.minimum(np.abs(sa), np.abs(fy) / c))
    return ok, gate


def estimator_traces(meas: dict, *, tir_path: str = str(SAMPLE_TIR_61),
                     fy_lag_s: float | None = None) -> dict[str, list]:
    """The force estimators on the measurements: one estimate per step and estimator.

    ``fx``, ``fy`` (brush :class:`~tirenet.estimation.RealtimeEstimator`), ``mf_fx``,
    ``mf_fy`` (:class:`~tirenet.estimation.MFEstimator` on the nominal tire); the fy ones
    are fed the lagged slip angle (``fy_lag_s``, default :data:`FY_LAG_S`) and mapped to the
    longitudinal peak with the nominal tire's ``mu_x/mu_y`` at the nominal static load.
    """
    from tirenet.estimation import MFEstimator, RealtimeEstimator
    from tirenet.vehicle.two_track import PlanarParams

    fy_lag_s = FY_LAG_S if fy_lag_s is None else fy_lag_s
    mf = MagicFormula.from_tir(tir_path)
    fz = float(PlanarParams().static_wheel_loads_n[0])     # the nominal car's static load
    ratio_xy = float(np.median([pure_slip_peak(mf, fz, get_surface(s).mf_mu_scale, "x")[1]
                                / pure_slip_peak(mf, fz, get_surface(s).mf_mu_scale, "y")[1]
                                for s in meas["classes"]]))
    t = meas["t"]
    sr, fx, fy, fzm = meas["sr"], meas["fx"], meas["fy"], meas["fz"]
    sa_lag = lag_filter(meas["sa"], fy_lag_s, float(t[1] - t[0]))
    sa_ok, _ = _slip_angle_checked(meas, tir_path)
    ests: dict[str, Any] = {"fx": RealtimeEstimator("fx"), "fy": RealtimeEstimator("fy"),
                            "mf_fx": MFEstimator("fx", mf), "mf_fy": MFEstimator("fy", mf)}
    out: dict[str, list] = {k: [] for k in ests}
    for i in range(t.size):
        for name in ("fx", "mf_fx"):
            # a (nearly) locked wheel's slip ratio carries no force-slip information
            out[name].append(ests[name].update(float(sr[i]), float(fx[i]), float(fzm[i]))
                             if sr[i] > _SLIP_LOCKED else ests[name].estimate)
        for name in ("fy", "mf_fy"):
            y = (ests[name].update(float(sa_lag[i]), float(fy[i]), float(fzm[i])) if sa_ok[i]
                 else ests[name].estimate._replace(updated=False))
            out[name].append(y._replace(mu=y.mu * ratio_xy, mu_std=y.mu_std * ratio_xy))
    return out


def fuse_cycle(meas: dict, traces: dict[str, list], *, tir_path: str = str(SAMPLE_TIR_61),
               params=None, class_extra_rel_std: float | None = None,
               force_estimators: dict[str, str] | None = None) -> dict[str, np.ndarray]:
    """The classifier alone and the fusion on the measurements and :func:`estimator_traces`.

    Returns ``fx``, ``fy``, ``mf_fx``, ``mf_fy``, ``classifier`` (with
    ``classifier_sigma``), ``fused`` (with ``fused_sigma``) per step [-].
    """
    from tirenet.estimation import FrictionFusion
    from tirenet.estimation.fusion import class_friction_map
    from tirenet.vehicle.two_track import PlanarParams

    params = CYCLE_FUSION if params is None else params
    rel = CLASS_EXTRA_REL_STD if class_extra_rel_std is None else class_extra_rel_std
    chosen = dict(FORCE_ESTIMATORS if force_estimators is None else force_estimators)
    mf = MagicFormula.from_tir(tir_path)
    fz = float(PlanarParams().static_wheel_loads_n[0])
    t, sr = meas["t"], meas["sr"]
    _, sa = _slip_angle_checked(meas, tir_path)     # the classifier gate's slip angle
    cm, cv = class_friction_map(meas["classes"], tire=mf, fz_n=fz, extra_rel_std=rel)
    fusion = FrictionFusion(meas["classes"], params=params)
    clf_only = FrictionFusion(meas["classes"], params=params)
    for f in (fusion, clf_only):
        f.state.class_mu, f.state.class_var = list(cm), list(cv)
    out = {k: np.array([e.mu for e in v]) for k, v in traces.items()}
    for k in ("classifier", "classifier_sigma", "fused", "fused_sigma"):
        out[k] = np.empty(t.size)
    feed_fx = traces["fx" if chosen["fx"] == "brush" else "mf_fx"]
    feed_fy = traces["fy" if chosen["fy"] == "brush" else "mf_fy"]
    rev_t, rev_p = meas["rev_t"], meas["rev_p"]
    r = 0
    for i in range(t.size):
        while r < rev_t.size and rev_t[r] <= t[i]:
            for f in (fusion, clf_only):
                f.update(float(rev_t[r]), class_proba=rev_p[r], slip_ratio=float(sr[i]),
                         slip_angle=float(sa[i]))
            r += 1
        fo = fusion.update(float(t[i]), slip_ratio=float(sr[i]), slip_angle=float(sa[i]),
                           estimates={"fx": feed_fx[i], "fy": feed_fy[i]})
        co = clf_only.update(float(t[i]))
        out["classifier"][i], out["classifier_sigma"][i] = co.mu, co.sigma
        out["fused"][i], out["fused_sigma"][i] = fo.mu, fo.sigma
    return out


def estimate_cycle(meas: dict, *, tir_path: str = str(SAMPLE_TIR_61), params=None,
                   fy_lag_s: float | None = None, class_extra_rel_std: float | None = None,
                   force_estimators: dict[str, str] | None = None) -> dict[str, np.ndarray]:
    """Every estimator on the measurements (no truth): :func:`estimator_traces` then
    :func:`fuse_cycle`."""
    traces = estimator_traces(meas, tir_path=tir_path, fy_lag_s=fy_lag_s)
    return fuse_cycle(meas, traces, tir_path=tir_path, params=params,
                      class_extra_rel_std=class_extra_rel_std, force_estimators=force_estimators)


def score_cycle(est: dict[str, np.ndarray], truth: Truth, t: np.ndarray,
                meas: dict | None = None) -> dict[str, Any]:
    """The issue's figures for each estimator (the only reader of the truth).

    With ``meas``, also the errors of the observers' inputs to the estimators during the
    events (``input_errors``: rms of Fx and Fy over the true load, of the slip ratio and
    of the slip angle [deg], and the median of Fy/Fz over the truth's, a scale error).
    """
    with scoring():
        mu, util, seg, events = truth.mu_true, truth.utilization, truth.segment, truth.events
        mu_seg = truth.mu_true_segments
        starts = truth.cycle.starts_s
        tf = ({k: getattr(truth, k + "_true") for k in ("sr", "sa", "fx", "fy", "fz")}
              if meas is not None and "fx_true" in truth.fields() else None)
    n_seg = len(events)
    # stretches after each segment's first event above 50 % front-left utilisation
    after = np.zeros(t.size, dtype=bool)
    first_event_util = []
    for k in range(n_seg):
        found = None
        for (a, b, _kind) in events[k]:
            m = (t >= a) & (t < b)
            if m.any() and float(np.max(util[m])) > 0.5:
                found = b
                break
        first_event_util.append(found)
        if found is not None:
            after |= (t >= found) & (t < starts[k + 1])
    lower = [k for k in range(1, n_seg) if mu_seg[k] < mu_seg[k - 1]]
    scores: dict[str, Any] = {}
    for name in ("fx", "fy", "mf_fx", "mf_fy", "classifier", "fused"):
        x = est[name]
        inside = np.abs(x / mu - 1.0) <= BAND
        sd = est.get(name + "_sigma")
        cov = None if sd is None else np.abs(x - mu) <= 2.0 * sd
        s: dict[str, Any] = {"within_frac": float(inside.mean()),
                             "after_event_within": float(inside[after].mean()) if after.any() else None,
                             "rmse": float(np.sqrt(np.mean((x - mu) ** 2)))}
        if cov is not None:
            s["coverage_2sigma"] = float(cov.mean())
            ok = inside | cov
            lc = []
            for k in lower:
                idx = np.flatnonzero(seg == k)
                good = idx[ok[idx]]
                lc.append(float(t[good[0]] - starts[k]) if good.size else None)
            s["lower_change_s"] = lc
        scores[name] = s
    input_errors = None
    if tf is not None and meas is not None:
        ev_m = np.zeros(t.size, dtype=bool)
        for evs in events:
            for (a, b, _kind) in evs:
                ev_m |= (t >= a) & (t < b)
        lat = ev_m & (np.abs(tf["fy"]) > 0.2 * tf["fz"])
        input_errors = {
            "fx_rms_over_fz": float(np.sqrt(np.mean(((meas["fx"] - tf["fx"]) / tf["fz"])[ev_m] ** 2))),
            "fy_rms_over_fz": float(np.sqrt(np.mean(((meas["fy"] - tf["fy"]) / tf["fz"])[ev_m] ** 2))),
            "sr_rms": float(np.sqrt(np.mean((meas["sr"] - tf["sr"])[ev_m] ** 2))),
            "sa_rms_deg": float(np.degrees(np.sqrt(np.mean((meas["sa"] - tf["sa"])[ev_m] ** 2)))),
            "fy_scale_median": float(np.median(meas["fy"][lat] / tf["fy"][lat])) if lat.any() else None}
    return {"scores": scores, "input_errors": input_errors, "after_event_share": float(after.mean()),
            "segments_with_event_above_50": int(sum(f is not None for f in first_event_util)),
            "lower_changes": len(lower)}


def _simulate_cached(checkpoint: str | Path, cyc: DriveCycle, p: Plant | None, seed: int,
                     cache: str | Path | None) -> tuple[dict, Truth]:
    """:func:`simulate_cycle`, kept in ``cache`` (a folder) when given: the simulation does
    not depend on the estimators, so a change of the fusion is re-scored without driving
    the cycles again.

    The entry (:mod:`tirenet.bench.cycle_cache`: arrays in ``.npz`` read without pickle,
    key and events in JSON) is used only if its key matches: seed, cycle, plant, the
    checkpoint's card hash and a content hash of the ``tirenet`` package and the plant tire's
    file, so a code change re-simulates. Files of the earlier pickle cache (``*.pkl``) are
    ignored, never opened. A malformed entry raises
    :class:`~tirenet.bench.cycle_cache.CycleCacheError`.
    """
    from tirenet.bench import cycle_cache as cc
    from tirenet.vehicle.plants import resolve_tire_path

    if cache is None:
        return simulate_cycle(checkpoint, cyc, p, seed)
    plant = p or NOMINAL_PLANT
    try:
        tire_file: Path | None = resolve_tire_path(plant.tire.tir_path)
    except (OSError, TirenetError):     # the simulation itself reports a missing tire
        tire_file = None
    key = cc.cache_key(seed=seed, cycle=cyc.describe(), plant=plant.describe(),
                       checkpoint=checkpoint, tire_file=tire_file)
    got = cc.read_entry(cache, key, p is None, len(cyc.segments))
    if got is not None:
        meas, values = got
        return meas, Truth("fusion cycle bench", **values, cycle=cyc, plant=plant)
    meas, truth = simulate_cycle(checkpoint, cyc, p, seed)
    with scoring():
        values = {k: getattr(truth, k) for k in truth.fields()}
    cc.write_entry(cache, key, p is None, meas, values)
    return meas, truth


def run_cycle_bench(checkpoint: str | Path, seed: int, *, plant: str | Plant | None = "population",
                    cycle: DriveCycle | None = None, keep_trace: bool = False,
                    cache: str | Path | None = None, **est_kwargs) -> dict:
    """One random cycle (the seed's, unless given) driven by the seed's plant; scored.

    ``cache``: a folder keeping the simulations (see :func:`_simulate_cached`)."""
    from tirenet.vehicle.plants import bench_plant

    cyc = cycle_for_seed(seed) if cycle is None else cycle
    p: Plant | None = None if plant is None or plant == "nominal" else bench_plant(plant, seed)
    meas, truth = _simulate_cached(checkpoint, cyc, p, seed, cache)
    est = estimate_cycle(meas, **est_kwargs)
    res = score_cycle(est, truth, meas["t"], meas)
    with scoring():
        res["mu_true_segments"] = truth.mu_true_segments.tolist()
    res.update({"seed": int(seed), "plant": (p or NOMINAL_PLANT).describe(), "cycle": cyc.describe()})
    if keep_trace:
        res["trace"] = {"t_s": meas["t"].tolist(), **{k: v.tolist() for k, v in est.items()}}
    return res


def run_cycle_population(checkpoint: str | Path, seeds: Sequence[int] | None = None, *,
                         plant: str | Plant = "population", cache: str | Path | None = None,
                         progress: Callable[[Iterable], Iterable] | None = None) -> dict:
    """:func:`run_cycle_bench` on every seed (default the report seeds); summaries.

    ``cache``: a folder keeping the simulations (re-scoring without re-driving)."""
    from tirenet.bench.stats import summarize
    from tirenet.seeds import REPORT_SEEDS, check_report_seeds

    seeds = check_report_seeds(REPORT_SEEDS) if seeds is None else tuple(int(s) for s in seeds)
    t0 = time.perf_counter()
    per_seed: list[dict[str, Any]] = []
    for s in (progress(seeds) if progress else seeds):
        try:
            per_seed.append(run_cycle_bench(checkpoint, s, plant=plant, cache=cache))
        except ConfigError as exc:      # the cycle's driver spun the car: recorded, not scored
            per_seed.append({"seed": int(s), "error": str(exc), "cycle": cycle_for_seed(s).describe()})
    ok = [r for r in per_seed if "error" not in r]
    summary: dict[str, Any] = {}
    if ok:
        for name in ok[0]["scores"]:
            sc = [r["scores"][name] for r in ok]
            summary[name] = {
                "after_event_within": summarize([x["after_event_within"] for x in sc
                                                 if x["after_event_within"] is not None], worse="low"),
                "within_frac": summarize([x["within_frac"] for x in sc], worse="low")}
            if "coverage_2sigma" in sc[0]:
                summary[name]["coverage_2sigma"] = summarize([x["coverage_2sigma"] for x in sc],
                                                             worse="low")
                lc = [v for x in sc for v in x["lower_change_s"]]
                summary[name]["lower_change_s"] = {
                    "n": len(lc), "never": sum(v is None for v in lc),
                    "worst": None if any(v is None for v in lc) or not lc else max(lc),
                    "within_target": sum(v is not None and v <= CYCLE_TARGETS["lower_change_s"]
                                         for v in lc)}
    return {"seeds": list(seeds), "plant": plant if isinstance(plant, str) else plant.describe(),
            "per_seed": per_seed, "summary": summary, "targets": CYCLE_TARGETS,
            "failed_seeds": [r["seed"] for r in per_seed if "error" in r],
            "runtime_s": time.perf_counter() - t0}



def _pct(v: float | None) -> str:
    return "-" if v is None else f"{100 * v:.1f} %"


def format_cycle_population(res: dict) -> str:
    """Markdown: the targets table first, then per estimator, then per seed."""
    from tirenet.bench.stats import format_summary

    tg = res["targets"]
    ok = [r for r in res["per_seed"] if "error" not in r]
    lines: list[str] = []
    if res["summary"]:
        f = res["summary"]["fused"]
        ae, cov, lc = f["after_event_within"], f["coverage_2sigma"], f["lower_change_s"]
        covs = [r["scores"]["fused"]["coverage_2sigma"] for r in ok]
        lc_worst = "never (on {} of {})".format(lc["never"], lc["n"]) if lc["never"] else (
            "-" if lc["worst"] is None else f"{lc['worst']:.2f} s")
        lo, hi = tg["coverage_2sigma"]
        lines += [
            "| target (fused) | measured | target | met |", "|---|---|---|---|",
            f"| within +/-10 % after the segment's first event above 50 % utilisation, median | "
            f"{_pct(ae['median'])} | >= {100 * tg['after_event_within_median']:.0f} % | "
            f"{'met' if ae['median'] >= tg['after_event_within_median'] else '**MISSED**'} |",
            f"| the same, worst seed | {_pct(ae['worst'])} | >= {100 * tg['after_event_within_worst']:.0f} % | "
            f"{'met' if ae['worst'] >= tg['after_event_within_worst'] else '**MISSED**'} |",
            f"| +/-2 sigma coverage over the whole cycle, median (seeds {_pct(min(covs))} .. "
            f"{_pct(max(covs))}) | {_pct(cov['median'])} | {100 * lo:.0f}-{100 * hi:.0f} % | "
            f"{'met' if lo <= cov['median'] <= hi else '**MISSED**'} |",
            f"| after a change to a lower friction: truth inside +/-10 % or +/-2 sigma, worst change "
            f"({lc['within_target']} of {lc['n']} changes within {tg['lower_change_s']:.0f} s) | "
            f"{lc_worst} | <= {tg['lower_change_s']:.0f} s | "
            f"{'met' if lc['n'] and lc['within_target'] == lc['n'] else '**MISSED**'} |",
            "",
            "| estimator | within +/-10 % after the first event > 50 %: median [90 % CI] (worst) | "
            "within +/-10 %, whole cycle | +/-2 sigma coverage |", "|---|---|---|---|"]
        for name, sm in res["summary"].items():
            lines.append(f"| {name} | {format_summary(sm['after_event_within'], '.3f')} | "
                         f"{format_summary(sm['within_frac'], '.3f')} | "
                         + (format_summary(sm["coverage_2sigma"], ".3f") if "coverage_2sigma" in sm
                            else "-") + " |")
    lines += ["", "| seed | plant tire | rig tire | route (true mu_x) | fused after first event > 50 % | "
              "fused whole cycle | coverage 2 sigma | after each lower change [s] |",
              "|---|---|---|---|---|---|---|---|"]
    for r in res["per_seed"]:
        cyc = r["cycle"]
        route = ", ".join(sg["surface"] for sg in cyc["segments"])
        if "error" in r:
            lines.append(f"| {r['seed']} | - | {cyc['rig_tire']} | {route} | {r['error']} (not scored) | | | |")
            continue
        sc = r["scores"]["fused"]
        route = ", ".join(f"{sg['surface']} {m:.2f}" for sg, m in zip(cyc["segments"], r["mu_true_segments"]))
        tire = Path(r["plant"]["tire"]["tir_path"]).name if "tire" in r["plant"] else "nominal"
        lc = ", ".join("never" if v is None else f"{v:.2f}" for v in sc["lower_change_s"]) or "-"
        lines.append(f"| {r['seed']} | {tire} | {cyc['rig_tire']} | {route} | {_pct(sc['after_event_within'])} | "
                     f"{_pct(sc['within_frac'])} | {_pct(sc['coverage_2sigma'])} | {lc} |")
    lines += ["", f"{len(res['seeds'])} seeds, {len(ok)} scored"
              + (f" (the cycle's driver spun the car on seeds {res['failed_seeds']})" if res["failed_seeds"] else "")
              + f", {res['runtime_s']:.0f} s."]
    return "\n".join(lines)

def _cycle_fusion_params():
    """The fusion's tuning for the random cycles (ours, chosen on tuning seeds 0-3; the
    figures behind each value: BENCHMARKS.md, "Moved with the citation clean-up"): held
    estimates keep their weight for the segment (``drift_rate`` 0.002/s) until the class
    friction moves by 15 % (``change_rel``, a surface change); every fresh force estimate
    carries at least 30 % of its value as std (``rel_std_floor``: the force estimates on the
    observers' inputs are far further off at the ends of events than their fit sigmas say);
    the output sigma is scaled by 1.2 (``sigma_scale``, for the 2-sigma coverage)."""
    from tirenet.estimation.fusion import FusionParams
    return FusionParams(drift_rate=0.002, change_rel=0.15, rel_std_floor=0.3, sigma_scale=1.2)


CYCLE_FUSION = _cycle_fusion_params()
