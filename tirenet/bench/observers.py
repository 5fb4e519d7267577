"""Observer benchmark: the vehicle-state estimator against simulator truth.

``run_observer_bench()`` drives the planar two-track car
(:class:`~tirenet.vehicle.two_track.TwoTrackVehicle`, 1 kHz physics) through standard
manoeuvres on dry asphalt and packed snow, feeds the sensor models of
:mod:`tirenet.vehicle.sensors` (IMU with noise, bias, scale error and gravity from grade,
bank and a body roll/pitch stand-in; 48-tooth wheel-speed sensors; steering and pressure
sensors) to :class:`~tirenet.estimation.vehicle_state.VehicleStateEstimator` at 100 Hz,
and scores the estimates against the simulator's truth, kept in a
:class:`tirenet.truth.Truth` (``run["truth"]``) and read only inside
:func:`tirenet.truth.scoring`. The estimator, the ABS and the ESC are
built from the *nominal* car (:class:`~tirenet.estimation.observers.ObserverParams`
defaults: :class:`~tirenet.vehicle.two_track.PlanarParams`, the nominal tire, its rolling
radius), never from the simulator; the simulator drives ``plant`` (:mod:`tirenet.vehicle.plants`; the
bench's default is the population on the report seeds, :func:`run_observer_population`):

- ``abs_stop``: straight stop from 25 m/s with the Bosch-style ABS of
  :mod:`tirenet.control.abs` per axle, fed the *estimated* speed (closed loop);
- ``sine_with_dwell``: FMVSS 126 profile of :func:`tirenet.vehicle.protocols.sine_with_dwell_angle`
  (0.7 Hz, 500 ms dwell) at 80 km/h, amplitude ``swd_factor*A`` with A from
  :func:`tirenet.vehicle.protocols.find_steering_amplitude` (the nominal car's), with the
  rule-based friction-aware ESC of :mod:`tirenet.control.esc` acting on the estimator's
  speed and friction (``with_esc=False``: the labelled extra run without ESC);
- ``lane_change``: ours: an open-loop double lane change (two opposite 0.5 Hz full sine
  periods of amplitude ``2A`` with 1 s between them) at 80 km/h, with the same ESC;
- ``grade_bank``: 20 m/s with a cruise-control drive torque (known to the estimator, as
  from the powertrain CAN), grade 0 -> +6 % -> -4 %, bank 0 -> +5 deg -> 0, a 0.3 g brake
  application and a gentle lane change. The road angles act on the car
  (:meth:`~tirenet.vehicle.two_track.TwoTrackVehicle.set_road`: gravity along the road
  and across it, loads) and enter the IMU (gravity).

Targets: sideslip RMS <= 0.5 deg (dry) / 1 deg (snow) in sine-with-dwell; speed
error <= 2 % in a full ABS stop; force RMS <= 5 % of the load in braking and cornering
(checked for Fx and Fy of every wheel in the ABS stop, the sine with dwell and the lane
change); load error <= 5 %; one update <= 100 us.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from tirenet.bench.results import Progress, ticks
from tirenet.control.abs import BoschABS, Measurements
from tirenet.estimation.observers import ObserverParams
from tirenet.estimation.vehicle_state import VehicleStateEstimator
from tirenet.vehicle.longitudinal import G_MPS2
from tirenet.vehicle.protocols import find_steering_amplitude, sine_with_dwell_angle
from tirenet.vehicle.plants import NOMINAL_TIRE, Plant
from tirenet.vehicle.sensors import CarSensorSuite
from tirenet.vehicle.two_track import PlanarParams, TwoTrackVehicle
from tirenet.errors import InputError
from tirenet.truth import Truth, scoring

__all__ = ["MANOEUVRES", "simulate", "run_observer_bench", "format_observers", "plot_observers",
           "TARGETS", "run_observer_population", "format_observer_population", "truth_of"]

MANOEUVRES = ("abs_stop", "sine_with_dwell", "lane_change", "grade_bank")
DEG = math.pi / 180.0
TARGETS: dict[str, Any] = {"sideslip_rms_deg": {"dry_asphalt": 0.5, "packed_snow": 1.0},
           "speed_err_pct": 2.0, "force_rms_pct_fz": 5.0, "load_err_pct": 5.0,
           "update_us": 100.0}


def _sw_profile(man: str, t: float, amp: float) -> float:
    if man == "sine_with_dwell":
        return float(sine_with_dwell_angle(t, amp, t_start_s=2.0))
    if man in ("lane_change", "grade_bank"):
        t0 = 2.0 if man == "lane_change" else 9.0
        a = amp if man == "lane_change" else 0.25 * amp
        tau = t - t0
        if 0 <= tau < 2.0:
            return a * math.sin(math.pi * tau)
        if 3.0 <= tau < 5.0:
            return -a * math.sin(math.pi * (tau - 3.0))
    return 0.0


def _road(man: str, t: float) -> tuple[float, float]:
    if man != "grade_bank":
        return 0.0, 0.0
    g = np.interp(t, [0, 2, 4, 7, 9, 13, 15], [0, 0, 0.06, 0.06, 0.0, -0.04, -0.04])
    b = np.interp(t, [0, 5, 7, 11, 13], [0, 0, 5 * DEG, 5 * DEG, 0])
    return float(math.atan(g)), float(b)


def simulate(manoeuvre: str, surface: str = "dry_asphalt", *, seed: int = 0, noise: bool = True,
             swd_factor: float = 5.0, mu0: float = 1.0, faults: dict | None = None,
             with_esc: bool = True, plant: Plant | None = None,
             dt_ctrl: float = 0.01) -> dict[str, Any]:
    """Run one manoeuvre; returns per-control-step arrays ``est_*`` and the truth.

    ``faults``: optional ``{"kind": "nan"|"stuck"|"dropout", "channel": ..., "t0": s,
    "t1": s}`` applied to the readings (bench/test use). ``plant``: the car and tire the
    simulator drives (None: the nominal, the exact model). The truth (``true_*`` arrays,
    ``true_mu``, the plant) is ``out["truth"]``, a :class:`tirenet.truth.Truth`
    (:func:`truth_of` reads it for scoring).
    """
    if manoeuvre not in MANOEUVRES:
        raise InputError(f"unknown manoeuvre {manoeuvre!r}; expected one of {MANOEUVRES}")
    rng = np.random.default_rng(seed)
    veh = TwoTrackVehicle(surface=surface, plant=plant)
    # the control unit's design data: the nominal car and tire, never the simulator's
    nominal = ObserverParams()
    nom_car = nominal.planar
    re = nominal.radius()
    v0 = {"abs_stop": 25.0, "grade_bank": 20.0}.get(manoeuvre, 80.0 / 3.6)
    veh.reset(v0)
    sensors = CarSensorSuite(veh, rng, noise=noise)
    est = VehicleStateEstimator(nominal, dt_ctrl, mu0=mu0)
    amp = 0.0
    if manoeuvre in ("sine_with_dwell", "lane_change", "grade_bank"):
        a_deg = _amp_cache(surface)
        amp = math.radians(a_deg) * (swd_factor if manoeuvre == "sine_with_dwell" else 2.0)
    t_end = {"abs_stop": 14.0, "sine_with_dwell": 6.5, "lane_change": 9.0, "grade_bank": 16.0}[manoeuvre]
    abs_ctl = BoschABS(nom_car.vehicle, re_m=re) if manoeuvre == "abs_stop" else None
    p_max = nom_car.vehicle.brakes.p_max_pa
    esc = None
    if manoeuvre in ("sine_with_dwell", "lane_change") and with_esc:
        from tirenet.control.esc import ESCMeasurements, ReferenceModel, RuleBasedESC
        ref = ReferenceModel(nom_car, *_nominal_axle_stiffness(nom_car))
        # friction from the state estimator (its EKF scale on the nominal tire's mu_y)
        esc = RuleBasedESC(ref, fixed_mu=None, p_max_pa=p_max, rolling_radius_m=re)
        mu_y_nominal = _nominal_mu_y(nom_car)
    afs = 0.0
    n_sub = int(round(dt_ctrl / veh.dt))
    p_cmd = np.zeros(4)
    td = np.zeros(4)
    rec: dict[str, list] = {}
    cost = []
    # sensor readings of the previous control step (the controls below act on them; set at
    # the end of the first step, before any control reads them)
    rd: np.ndarray | None = None
    pm: np.ndarray | None = None
    gyro: np.ndarray | None = None
    accm: np.ndarray | None = None
    swm: float | None = None
    acc_x = 0.0
    e = None
    held: dict[str, float] = {}
    t = 0.0
    prev_grade, prev_bank = _road(manoeuvre, 0.0)
    while t < t_end - 1e-9:
        sw = _sw_profile(manoeuvre, t, amp)
        # controls
        if manoeuvre == "abs_stop":
            if t >= 1.0:
                # t >= 1 is after the first step (t = 0), which set the readings
                assert rd is not None and pm is not None and abs_ctl is not None
                w2 = np.array([0.5 * (rd[0] + rd[1]), 0.5 * (rd[2] + rd[3])]) if t > 0 else np.zeros(2)
                m = Measurements(t, w2, e.speed_mps if e is not None else v0, acc_x,
                                 np.array([pm[0], pm[2]]), 0.8)
                pa = np.clip(abs_ctl.act(m), 0.0, p_max)
                p_cmd = np.array([pa[0], pa[0], pa[1], pa[1]])
        elif esc is not None and e is not None:
            # e is set at the end of a step, together with the readings
            assert gyro is not None and accm is not None and swm is not None
            assert rd is not None and pm is not None
            em = ESCMeasurements(float(gyro[2]), float(accm[1]), swm, e.speed_mps, rd * re, pm,
                                 float(e.mu_scale) * mu_y_nominal, bool(e.mu_scale_valid))
            afs, pe = esc(em, dt_ctrl)
            p_cmd = np.clip(pe, 0.0, p_max)
        elif manoeuvre == "grade_bank":
            v_set = 20.0
            if 6.0 <= t < 7.5:
                p_cmd = np.full(4, 2.0e6)
                td = np.zeros(4)
            else:
                p_cmd = np.zeros(4)
                grade, _ = _road(manoeuvre, t)
                ff = (nom_car.vehicle.mass_kg * G_MPS2 * math.sin(grade)) * re / 2.0
                td = np.full(4, 0.0)
                td[:2] = max(0.0, 300.0 * (v_set - veh.vx_mps) + ff)
        for _ in range(n_sub):
            if manoeuvre == "grade_bank":
                veh.set_road(*_road(manoeuvre, veh.t_s))
            veh.step(sw / veh.params.steering_ratio + afs, p_cmd, 1, td if manoeuvre == "grade_bank" else None)
            sensors.advance(veh)
        t = veh.t_s
        grade, bank = _road(manoeuvre, t)
        # the ESC's steering correction is its own actuator's angle: the estimator is told it
        frame = sensors.frame(veh, sw, dt_ctrl, drive_torque_nm=td if manoeuvre == "grade_bank" else None,
                              afs_rad=afs, grade_rad=grade, bank_rad=bank,
                              road_rates_radps=((grade - prev_grade) / dt_ctrl, (bank - prev_bank) / dt_ctrl))
        prev_grade, prev_bank = grade, bank
        roll, pitch = sensors.body.roll, sensors.body.pitch
        rd, pm, swm = frame.wheel_speed_radps, frame.pressure_pa, frame.steering_wheel_rad
        gyro, accm = frame.gyro_radps, frame.accel_mps2
        if faults and faults["t0"] <= t < faults["t1"]:
            ch, kind = faults["channel"], faults["kind"]
            arr, idx = {"gyro_r": (gyro, 2), "acc_x": (accm, 0), "acc_y": (accm, 1),
                        "wheel_FL": (rd, 0), "wheel_FR": (rd, 1), "wheel_RL": (rd, 2),
                        "wheel_RR": (rd, 3)}[ch]
            if kind == "nan":
                arr[idx] = np.nan
            elif kind == "dropout":
                arr[idx] = 0.0
            elif kind == "stuck":
                held.setdefault(ch, float(arr[idx]))
                arr[idx] = held[ch]
        acc_x = float(accm[0])
        t0 = time.perf_counter()
        e = est.step(frame)
        cost.append(time.perf_counter() - t0)
        # truth (the simulator writes it; scoring reads it)
        fz_sim = veh.fz_n.copy()
        fx_t = np.empty(4)
        fy_t = np.empty(4)
        for k in range(4):
            a, b = veh.table.lookup(veh.slip_ratio[k], veh.slip_angle_rad[k], fz_sim[k],
                                    veh.left_mirrored and k % 2 == 0)
            fx_t[k], fy_t[k] = float(a), float(b)
        row = {
            "t": t, "true_vx": veh.vx_mps, "est_vx": e.speed_mps,
            "true_beta": veh.beta_rad, "est_beta": e.sideslip_rad,
            "true_r": veh.yaw_rate_radps, "est_r": e.yaw_rate_radps,
            "true_fz": fz_sim, "est_fz": e.fz_n,
            "true_fx": fx_t, "est_fx": e.fx_n, "true_fy": fy_t, "est_fy": e.fy_n,
            "true_kappa": veh.slip_ratio.copy(), "est_kappa": e.slip_ratio,
            "true_alpha": veh.slip_angle_rad.copy(), "est_alpha": e.slip_angle_rad,
            "true_grade": grade, "est_grade": e.grade_rad, "true_bank": bank, "est_bank": e.bank_rad,
            "true_roll": roll, "est_roll": e.roll_rad, "true_pitch": pitch, "est_pitch": e.pitch_rad,
            "est_mu": e.mu_scale, "n_faults": len(e.faults), "wheel_valid": e.wheel_valid.copy(),
            "pressure": veh.pressure_pa.copy(),
        }
        for key, v in row.items():
            rec.setdefault(key, []).append(v)
        if manoeuvre == "abs_stop" and veh.vx_mps < 1.0:
            break
    arrays = {k: np.array(v) for k, v in rec.items()}
    out: dict[str, Any] = {k: v for k, v in arrays.items() if not k.startswith("true_")}
    out["cost_s"] = np.array(cost)
    out["fault_counts"] = est.fault_counts
    out["truth"] = Truth("observer bench", true_mu=veh.surface.mf_mu_scale,
                         plant=veh.plant, **{k: v for k, v in arrays.items() if k.startswith("true_")})
    return out


def truth_of(run: dict[str, Any]) -> dict[str, Any]:
    """The truth of a :func:`simulate` run as a dict (reads it: scoring only)."""
    tr = run["truth"]
    with scoring():
        return {k: getattr(tr, k) for k in tr.fields()}


def _nominal_axle_stiffness(car: PlanarParams) -> tuple[float, float]:
    """Front and rear axle cornering stiffness [N/rad] of the nominal tire at the nominal
    car's static loads (the ESC's reference model)."""
    from tirenet.tire.tables import load_tire

    f, r = car.vehicle.static_axle_loads_n / 2.0
    c = load_tire(NOMINAL_TIRE).cornering_stiffness(np.array([f, r]))
    return float(2.0 * c[0]), float(2.0 * c[1])


def _nominal_mu_y(car: PlanarParams) -> float:
    """The nominal tire's lateral peak friction at the nominal mean wheel load [-]."""
    from tirenet.tire.tables import load_tire

    return float(load_tire(NOMINAL_TIRE).peak_friction(car.vehicle.mass_kg * G_MPS2 / 4.0,
                                                       direction="y"))


_AMP: dict[str, float] = {}


def _amp_cache(surface: str) -> float:
    if surface not in _AMP:
        _AMP[surface] = find_steering_amplitude(surface).a_deg
    return _AMP[surface]


def _rms(x: np.ndarray) -> float:
    x = np.asarray(x, float)
    return float(np.sqrt(np.mean(x ** 2))) if x.size else float("nan")


def score(tr: dict, manoeuvre: str) -> dict[str, float]:
    """Error metrics of one :func:`simulate` run (see the module docstring); the scoring
    reads the run's truth."""
    tr = {**tr, **truth_of(tr)}
    t = tr["t"]
    v = tr["true_vx"]
    mv = v > 3.0
    if manoeuvre == "abs_stop":
        win = (t >= 1.0) & mv
    elif manoeuvre in ("sine_with_dwell", "lane_change"):
        win = (t >= 2.0) & mv
    else:
        win = (t >= 1.0) & mv
    # per-wheel errors are relative to the wheel's true load, floored at 5 % of the mean
    # static wheel load (ours): a lifted wheel (a population plant in a sine with dwell)
    # has no relative force error
    fz_floor = 0.05 * float(np.mean(tr["true_fz"][0]))
    fz = np.maximum(tr["true_fz"][win], fz_floor)
    rel_v = (tr["est_vx"] - v) / np.maximum(v, 1e-3)
    sv = (t >= 1.0) & (v > 1.0)
    res = {
        "sideslip_rms_deg": math.degrees(_rms((tr["est_beta"] - tr["true_beta"])[win])),
        "sideslip_max_true_deg": math.degrees(float(np.max(np.abs(tr["true_beta"][win])))),
        "yaw_rate_rms_dps": math.degrees(_rms((tr["est_r"] - tr["true_r"])[win])),
        "speed_err_rms_pct": 100 * _rms(rel_v[sv]),
        "speed_err_max_pct": 100 * float(np.max(np.abs(rel_v[(t >= 1.0) & (v > 5.0)]))),
        "fx_rms_pct_fz": 100 * _rms(((tr["est_fx"] - tr["true_fx"])[win] / fz).ravel()),
        "fy_rms_pct_fz": 100 * _rms(((tr["est_fy"] - tr["true_fy"])[win] / fz).ravel()),
        "fy_axle_rms_pct_fz": 100 * _rms(np.stack([
            (tr["est_fy"][win][:, :2].sum(1) - tr["true_fy"][win][:, :2].sum(1)) / fz[:, :2].sum(1),
            (tr["est_fy"][win][:, 2:].sum(1) - tr["true_fy"][win][:, 2:].sum(1)) / fz[:, 2:].sum(1)]).ravel()),
        "speed_err_rms_v3_pct": 100 * _rms(rel_v[(t >= 1.0) & (v > 3.0)]),
        "load_err_rms_pct": 100 * _rms(((tr["est_fz"] - tr["true_fz"])[win] / fz).ravel()),
        "wheel_lift_share": float(np.mean(tr["true_fz"][win] < fz_floor)),
        "load_err_max_pct": 100 * float(np.max(np.abs((tr["est_fz"] - tr["true_fz"])[win] / fz))),
        "kappa_rms": _rms((tr["est_kappa"] - tr["true_kappa"])[win].ravel()),
        "alpha_rms_deg": math.degrees(_rms((tr["est_alpha"] - tr["true_alpha"])[win].ravel())),
        "grade_rms_deg": math.degrees(_rms((tr["est_grade"] - tr["true_grade"])[win])),
        "bank_rms_deg": math.degrees(_rms((tr["est_bank"] - tr["true_bank"])[win])),
        "roll_rms_deg": math.degrees(_rms((tr["est_roll"] - tr["true_roll"])[win])),
        "mu_final": float(tr["est_mu"][-1]),
        "mu_true": float(tr["true_mu"]),
        "update_us_median": 1e6 * float(np.median(tr["cost_s"][5:])),
        "update_us_p99": 1e6 * float(np.percentile(tr["cost_s"][5:], 99)),
    }
    return res


def run_observer_bench(surfaces: Sequence[str] = ("dry_asphalt", "packed_snow"),
                       manoeuvres: Sequence[str] = MANOEUVRES, *, seed: int = 0,
                       keep_traces: bool = True, progress: Progress | None = None,
                       plant: Plant | None = None) -> dict[str, Any]:
    """Every manoeuvre on every surface (noisy sensors, one seed, one plant: None is the
    exact model); scores and traces (``progress``: wraps an iterable over the runs, e.g.
    ``tqdm``, advanced as each finishes). The reported figures come from
    :func:`run_observer_population`."""
    res: dict[str, Any] = {"runs": {}, "targets": TARGETS, "seed": seed,
                           "plant": (plant.describe() if plant is not None else "nominal")}
    tick = ticks(progress, len(surfaces) * len(manoeuvres))
    for s in surfaces:
        for m in manoeuvres:
            tr = simulate(m, s, seed=seed, plant=plant)
            entry = {"surface": s, "manoeuvre": m, "metrics": score(tr, m),
                     "fault_counts": tr["fault_counts"]}
            if keep_traces:
                entry["trace"] = tr
            res["runs"][f"{m}/{s}"] = entry
            tick()
    res["checks"] = _checks(res)
    from tirenet.bench.results import machine_load

    res["load"] = machine_load()     # beside the update timings: they are wall-clock times
    return res


_SUMMARY_METRICS = (("sideslip_rms_deg", "beta RMS [deg]"), ("sideslip_max_true_deg", "|beta| max [deg]"),
                    ("speed_err_rms_pct", "v RMS [%]"),
                    ("speed_err_max_pct", "v max [%]"), ("fx_rms_pct_fz", "Fx RMS [%Fz]"),
                    ("fy_rms_pct_fz", "Fy RMS [%Fz]"), ("load_err_rms_pct", "Fz RMS [%]"),
                    ("grade_rms_deg", "grade RMS [deg]"), ("update_us_median", "update [us]"))


def _target_of(key: str, manoeuvre: str, surface: str) -> float | None:
    if key == "sideslip_rms_deg" and manoeuvre == "sine_with_dwell":
        return float(TARGETS["sideslip_rms_deg"].get(surface, 1.0))
    if key in ("speed_err_rms_pct",) and manoeuvre == "abs_stop":
        return float(TARGETS["speed_err_pct"])
    if key in ("fx_rms_pct_fz", "fy_rms_pct_fz") and manoeuvre in ("abs_stop", "sine_with_dwell",
                                                                     "lane_change"):
        return float(TARGETS["force_rms_pct_fz"])
    if key == "load_err_rms_pct":
        return float(TARGETS["load_err_pct"])
    if key == "update_us_median":
        return float(TARGETS["update_us"])
    return None


def _population_run(args: tuple) -> dict[str, Any]:
    """One (manoeuvre, surface, seed, plant) run of :func:`run_observer_population`: its scores."""
    _, m, surf, sd, p, with_esc = args
    tr = simulate(m, surf, seed=sd, plant=p, with_esc=with_esc)
    return {**score(tr, m), "n_faults": int(sum(tr["fault_counts"].values()))}


def run_observer_population(seeds: Sequence[int] | None = None,
                            surfaces: Sequence[str] = ("dry_asphalt", "packed_snow"),
                            manoeuvres: Sequence[str] = MANOEUVRES, *,
                            plant: str | Plant = "population",
                            no_esc_extra: bool = True, workers: int = 1) -> dict[str, Any]:
    """The observer bench on report seeds with population plants.

    Every seed drives its plant (:func:`tirenet.vehicle.plants.plant_for_seed`; ``plant=
    "nominal"``: the exact model, a labelled comparison; a :class:`Plant`: that one) with
    its own sensor noise (``default_rng(seed)``) through every manoeuvre and surface.
    ``no_esc_extra``: also the sine with dwell without ESC, the labelled extra run
    ``sine_with_dwell_no_esc/<surface>`` (scored as the sine with dwell). ``workers`` > 1:
    the runs as tasks of the sweep engine (:func:`tirenet.parallel.map_cases`), identical
    results.

    Returns
    -------
    dict
        ``runs[key]["per_seed"]`` (metrics per seed), ``runs[key]["summary"]`` (per metric:
        :func:`tirenet.bench.stats.summarize`, worse high), ``checks`` (per run and target:
        the share of seeds meeting it), ``runtime_s``.
    """
    from tirenet.bench.stats import summarize
    from tirenet.seeds import REPORT_SEEDS, check_report_seeds
    from tirenet.vehicle.plants import bench_plant

    seeds = check_report_seeds(REPORT_SEEDS) if seeds is None else tuple(int(x) for x in seeds)
    from tirenet.parallel import check_workers, map_cases

    t0 = time.perf_counter()
    runs: dict[str, Any] = {}
    tasks = []
    for sd in seeds:
        p = bench_plant(plant, sd)
        for surf in surfaces:
            jobs = [(m, m, True) for m in manoeuvres]
            if no_esc_extra:
                jobs.append(("sine_with_dwell_no_esc", "sine_with_dwell", False))
            tasks += [(name, m, surf, sd, p, with_esc) for name, m, with_esc in jobs]
    for (name, m, surf, sd, p, _), row in zip(tasks, map_cases(_population_run, tasks,
                                                               workers=check_workers(workers))):
        e = runs.setdefault(f"{name}/{surf}", {"surface": surf, "manoeuvre": m, "per_seed": []})
        e["per_seed"].append({"seed": sd, "plant": p.label, **row})
    checks: dict[str, float] = {}
    for key, e in runs.items():
        e["summary"] = {k: summarize([r[k] for r in e["per_seed"]]) for k, _ in _SUMMARY_METRICS}
        for k, _ in _SUMMARY_METRICS:
            tgt = _target_of(k, e["manoeuvre"], e["surface"])
            if tgt is not None:
                checks[f"{key} {k} <= {tgt:g}"] = float(np.mean([r[k] <= tgt for r in e["per_seed"]]))
    return {"runs": runs, "checks": checks, "targets": TARGETS, "seeds": list(seeds),
            "plant": plant if isinstance(plant, str) else plant.describe(),
            "runtime_s": time.perf_counter() - t0}


def format_observer_population(res: dict) -> str:
    """Markdown table of :func:`run_observer_population`: median [90 % CI] (worst)."""
    lines = ["| run | " + " | ".join(c[1] for c in _SUMMARY_METRICS) + " |",
             "|" + "---|" * (len(_SUMMARY_METRICS) + 1)]
    for key, e in res["runs"].items():
        cells = [f"{s['median']:.3g} [{s['ci_lo']:.3g}, {s['ci_hi']:.3g}] ({s['worst']:.3g})"
                 for s in (e["summary"][k] for k, _ in _SUMMARY_METRICS)]
        lines.append(f"| {key} | " + " | ".join(cells) + " |")
    lines += ["", "Cells: median [bootstrap 90 % interval] (worst) over the seeds. Share of seeds "
              "meeting each target:", ""]
    lines += [f"- {k}: {100 * v:.0f} %" for k, v in res["checks"].items()]
    lines.append(f"\n{len(res['seeds'])} seeds, {res['runtime_s']:.0f} s.")
    return "\n".join(lines)


def _checks(res: dict) -> dict[str, bool]:
    c = {}
    for key, e in res["runs"].items():
        m, s = e["manoeuvre"], e["surface"]
        mt = e["metrics"]
        if m == "sine_with_dwell":
            c[f"{key} sideslip"] = mt["sideslip_rms_deg"] <= TARGETS["sideslip_rms_deg"].get(s, 1.0)
        if m == "abs_stop":
            c[f"{key} speed"] = mt["speed_err_rms_pct"] <= TARGETS["speed_err_pct"]
        if m in ("abs_stop", "sine_with_dwell", "lane_change"):
            # braking and cornering: both force components of every wheel
            c[f"{key} Fx"] = mt["fx_rms_pct_fz"] <= TARGETS["force_rms_pct_fz"]
            c[f"{key} Fy"] = mt["fy_rms_pct_fz"] <= TARGETS["force_rms_pct_fz"]
        c[f"{key} load"] = mt["load_err_rms_pct"] <= TARGETS["load_err_pct"]
        # a timing, not physics: the median wall time of one estimator update (key kept
        # as "cost" for the report comparison, which leaves timings out)
        c[f"{key} cost"] = mt["update_us_median"] <= TARGETS["update_us"]
    return c


OBSERVER_COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("sideslip_rms_deg", "beta RMS [deg]", "RMS error of the estimated vehicle sideslip angle"),
    ("sideslip_max_true_deg", "|beta| max [deg]", "largest true sideslip angle of the run (how hard it was)"),
    ("speed_err_rms_pct", "v RMS [%]", "RMS relative error of the estimated speed (above 1 m/s)"),
    ("speed_err_max_pct", "v max [%]", "largest relative speed error (above 5 m/s)"),
    ("speed_err_rms_v3_pct", "v RMS v>3 [%]", "RMS relative speed error above 3 m/s"),
    ("fx_rms_pct_fz", "Fx RMS [%Fz]", "RMS error of the longitudinal tire forces, every wheel, in % of its load"),
    ("fy_rms_pct_fz", "Fy RMS [%Fz]", "RMS error of the lateral tire forces, every wheel, in % of its load"),
    ("fy_axle_rms_pct_fz", "Fy axle RMS [%Fz]", "RMS error of each axle's lateral force, in % of the axle load"),
    ("load_err_rms_pct", "Fz RMS [%]", "RMS relative error of the wheel loads"),
    ("kappa_rms", "kappa RMS [-]", "RMS error of the wheel slip ratios"),
    ("alpha_rms_deg", "alpha RMS [deg]", "RMS error of the wheel slip angles"),
    ("grade_rms_deg", "grade RMS [deg]", "RMS error of the estimated road grade"),
    ("bank_rms_deg", "bank RMS [deg]", "RMS error of the estimated road bank angle"),
    ("mu_final", "mu end [-]", "the EKF's friction estimate at the end of the run (held at its prior, "
     "1.0, where the run does not excite it)"),
    ("mu_true", "mu true [-]", "the road's true peak friction"),
    ("update_us_median", "update [us] med", "median wall time of one estimator update (a timing)"),
    ("update_us_p99", "update [us] p99", "99th percentile of the same"),
)
"""(metric key, column header, what it is) of :func:`format_observers`' table."""


def format_observers(res: dict) -> str:
    """Markdown table of the metrics against the targets, the physics checks and, apart
    from them, the update-time check with the machine load it was measured at."""
    from tirenet.bench.results import load_note

    cols = OBSERVER_COLUMNS
    lines = ["| run | " + " | ".join(c[1] for c in cols) + " |",
             "|" + "---|" * (len(cols) + 1)]
    for key, e in res["runs"].items():
        mt = e["metrics"]
        lines.append(f"| {key} | " + " | ".join(f"{mt[c[0]]:.3g}" for c in cols) + " |")
    lines.append("")
    lines.append("Targets: beta RMS <= 0.5 deg dry / 1 deg snow (sine with dwell); v RMS <= 2 % "
                 "(ABS stop); force RMS <= 5 % of Fz (braking, cornering); load <= 5 %; "
                 f"one update <= {TARGETS['update_us']:.0f} us (median).")
    lines.append("")
    phys = {k: ok for k, ok in res["checks"].items() if not k.endswith(" cost")}
    fails = [k for k, ok in phys.items() if not ok]
    lines.append(f"Estimation checks (errors against the simulator's truth): all {len(phys)} pass."
                 if not fails else f"Estimation checks failing ({len(fails)} of {len(phys)}): "
                 + ", ".join(fails) + ".")
    lines.append("")
    slow = [k[:-len(" cost")] for k, ok in res["checks"].items() if k.endswith(" cost") and not ok]
    meds = [e["metrics"]["update_us_median"] for e in res["runs"].values()]
    where = load_note(res["load"]) if "load" in res else "machine load not recorded"
    timing = (f"Update-time check (a timing, not an estimation result): the median wall time of one "
              f"`VehicleStateEstimator` update, {min(meds):.0f}-{max(meds):.0f} us over the runs, "
              f"measured at {where}; target <= {TARGETS['update_us']:.0f} us. ")
    lines.append(timing + ("Met on every run." if not slow else
                           "Over the target on " + ", ".join(slow) + " (on a loaded machine "
                           "this can be the other jobs, not the code)."))
    return "\n".join(lines)


def plot_observers(res: dict, out_dir: str | Path) -> list[Path]:
    """Estimate-vs-truth PNGs, one per run (speed, sideslip, Fx/Fy of FL, loads, road angles)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from tirenet.bench.figures import readable, save_figure
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for key, e in res["runs"].items():
        tr = e.get("trace")
        if tr is None:
            continue
        tr = {**tr, **truth_of(tr)}
        t = tr["t"]
        fig, ax = plt.subplots(5, 1, figsize=(9, 12.5), sharex=True)
        ax[0].plot(t, tr["true_vx"], "k", label="true")
        ax[0].plot(t, tr["est_vx"], "r--", label="estimated")
        ax[0].set_ylabel("speed vx [m/s]")
        ax[1].plot(t, np.degrees(tr["true_beta"]), "k", label="true")
        ax[1].plot(t, np.degrees(tr["est_beta"]), "r--", label="estimated")
        ax[1].set_ylabel("sideslip [deg]")
        ax[2].plot(t, tr["true_fx"][:, 0], "k", label="Fx true")
        ax[2].plot(t, tr["est_fx"][:, 0], "r--", label="Fx estimated")
        ax[2].plot(t, tr["true_fy"][:, 0], "b", label="Fy true")
        ax[2].plot(t, tr["est_fy"][:, 0], "m--", label="Fy estimated")
        ax[2].set_ylabel("front-left force [N]")
        fz_t, fz_e = np.atleast_2d(np.asarray(tr["true_fz"]).T), np.atleast_2d(np.asarray(tr["est_fz"]).T)
        for k, (yt, ye) in enumerate(zip(fz_t, fz_e)):
            ax[3].plot(t, yt, "k", label="true" if k == 0 else None)
            ax[3].plot(t, ye, "r--", label="estimated" if k == 0 else None)
        ax[3].set_ylabel("wheel loads Fz [N]")
        ax[4].plot(t, np.degrees(tr["true_grade"]), "k", label="grade true")
        ax[4].plot(t, np.degrees(tr["est_grade"]), "r--", label="grade estimated")
        ax[4].plot(t, np.degrees(tr["true_bank"]), "b", label="bank true")
        ax[4].plot(t, np.degrees(tr["est_bank"]), "m--", label="bank estimated")
        ax[4].set_ylabel("road angle [deg]")
        ax[4].set_xlabel("time [s]")
        for a in ax:
            a.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
            a.grid(alpha=0.3)
        m, s = key.split("/")
        fig.suptitle(f"Observers: {readable(m)} on {readable(s)}, estimate against truth")
        fig.tight_layout()
        paths.append(save_figure(fig, out / f"observers_{key.replace('/', '_')}.png", dpi=80))
    return paths
