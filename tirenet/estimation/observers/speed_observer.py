"""Block (c) alone as a stateful class for straight-line driving (the ABS env): :class:`SpeedObserver`."""

from __future__ import annotations

import math
from typing import Any, cast

import numpy as np

from tirenet.tire.magic_formula import MagicFormula
from tirenet.tire.tables import braking_peak_ratio


from tirenet.estimation.observers import speed as _S
from tirenet.estimation.observers.speed import (speed_predict, speed_update_held_bias,  # noqa: F401
                                               speed_update_wheels_chain)
from tirenet.errors import InputError


# ---------------------------------------------------------------------------------------
# thin stateful wrappers
# ---------------------------------------------------------------------------------------
class SpeedObserver:
    """Block (c) alone for ``n`` wheels on a straight road (e.g. the 2-axle ABS env).

    Parameters
    ----------
    re_m : float
        Rolling radius [m].
    dt : float
        Update period [s].
    sigma_w : float
        Wheel-speed measurement noise [m/s] (0.05).
    accel_noise_mps2 : float
        Accelerometer noise (drives the process noise) [m/s^2].
    brake_threshold_pa : float
        A wheel pressure above it means "braked".
    k_slip, gate : float
        Robust weighting factor and relative plausibility gate of the chain (2, 0.15).
    ref_accel_tol_mps2 : float
        A wheel is stable when its spin acceleration, raw and filtered, is within this
        of the car's (3 m/s^2) for ``ref_stable_steps`` samples in a row (3).
    release_hold_s : float
        The stop counts as going on for this long after the last braked sample (0.2 s):
        a wheel released by ABS reads below the car while it spins up.

    :meth:`update` ``(wheel_speed_radps, accel_mps2, pressure_pa) -> speed [m/s]``.

    Notes
    -----
    The plausibility rules of the four-wheel chain (:func:`speed_update_wheels_chain`),
    except that between releases a braked wheel is only a lower bound:

    - a wheel is a free-rolling reference when its own pressure is below the threshold
      and it is stable (see ``ref_accel_tol_mps2``; a wheel recovering from deep slip
      passes through the car's acceleration at its slowest point, where a filtered
      value alone makes it look free-rolling); references re-anchor the speed, with the
      offset ``b`` held while the stop goes on;
    - during a stop without a reference (every wheel braked, or released and still
      spinning up) the speed is the accelerometer integrated with ``b`` held, and a wheel
      only corrects it upwards (one-sided: a braked wheel turns slower than the car rolls).
      A down-weighted pull towards slower wheels, as the chain has, creeps: on ice under
      a continuous slip controller both axles stay 1-2 % slow for a long time, the
      estimate follows them and learns their slip as an offset, and the controller sees
      too little slip and brakes harder (BENCHMARKS.md, "ABS", the table "With the speed
      observer instead of the noisy true speed", ice, column "oracle, session 2").
    - not braking: as the chain.

    Offset during a stop: ``b`` is learnt by the filter only while no wheel is braked, so
    an accelerometer offset unknown at the start of the stop integrates into the speed
    until a wheel is released to free rolling (+0.1 m/s^2 over a 25 s ice stop: 2.5 m/s).
    Each such re-anchor is also offset evidence: the gap between the accelerometer
    integrated from the last anchor and the reference speed, over the time since the
    anchor, is folded into ``b`` by a scalar Kalman update (:meth:`_reanchor_step`;
    ``reanchor_*`` options). It matters together with the friction-aware ABS's
    speed-reference probe (figures in BENCHMARKS.md, "ABS", "Offset learnt at each
    re-anchor").

    **Upper bound from a lightly braked wheel** (when ``tire`` and ``brake_gain_nm_per_pa``
    are given; the car's nominal design data, never the simulator's state). During a
    stop without a reference, a braked wheel that is quasi-steady on the stable side of
    its tire curve also bounds the speed from above:

    - its braking force from the spin balance, ``F = (gain*p + Iw*a_w/Re)/Re`` (``a_w``
      the wheel's circumferential acceleration), and its nominal load
      ``Fz = static_load_n + load_transfer_kg * a_car`` give the largest slip it can
      have on the stable side on any road, ``s_max = |s_pk| * F / F_pk`` with ``F_pk``,
      ``s_pk`` the dry file's peak force and slip at ``Fz``. Reason: a catalogue road
      scales the file's friction (LMUX) and not its slip stiffness, so a road of
      friction scale ``mu`` has ``F_mu(s) = mu*F_dry(s/mu)`` (peak at ``mu*s_pk``), and a
      concave stable side lies above its chord: ``|s| <= mu*s_pk * F/(mu*F_pk)``, for
      every ``mu``. (It is not true that the slip at ``F`` is at most the dry slip at
      ``F``: a low-friction road needs more slip for the same force.) Checked on the
      sample tire for every catalogue surface, 1-6 kN: the chord holds within 0.0005
      (the file's shifts), covered by ``bound_slip_margin``;
    - hence ``v <= v_w / (1 - s_max)``, applied one-sided (only when the estimate is
      above it, ``b`` held); where several wheels qualify the largest bound is used;
    - a wheel qualifies when its spin acceleration is within ``bound_accel_tol_mps2``
      of the car's for ``ref_stable_steps`` samples, ``s_max <= bound_slip_cap`` (a
      lightly braked wheel: near the peak the bound says nothing), and it is known to
      be on the stable side: anchored at the start, as a reference, or settled after a
      spin-up (``a_w - a_car > bound_spinup_tol_mps2``; on the unstable side a
      spinning-up wheel only speeds up, so settling means it passed the peak; a
      spin-up followed by a fall behind the car before settling does not count); from
      the anchor its fall behind the car, ``int (a_car - a_w) dt``, is a lower bound of
      its slip speed, and once it exceeds ``s_max * v`` the wheel is past the peak and
      disqualified until its next spin-up;
    - the bound never pulls the speed below the best wheel speed of the last
      ``bound_window_s`` (1 s), propagated with the accelerometer (a lower bound up to
      the offset times at most that window). On ice a wheel can
      sit for tens of ms at 5 % slip on the flat part of the curve after a stalled
      spin-up and pass the tests above; this limits what such a wrong bound costs.
    """

    # per-wheel arrays created at the first update (None until then; reset() clears them)
    _w_prev: Any
    _aw: Any
    _n_stable: Any
    _drop: Any
    _spun: Any
    _n_qs: Any
    _p_prev: Any

    def __init__(self, re_m: float, dt: float, *, sigma_w: float = 0.05,
                 accel_noise_mps2: float = 0.15, bias_rate_mps2: float = 0.01,
                 brake_threshold_pa: float = 0.3e6, k_slip: float = 2.0, gate: float = 0.15,
                 v_min_mps: float = 0.5, ref_accel_tol_mps2: float = 3.0,
                 release_hold_s: float = 0.2, ref_stable_steps: int = 3,
                 tire: MagicFormula | str | None = None, brake_gain_nm_per_pa=None,
                 wheel_inertia_kgm2: float = 1.7, static_load_n=None, load_transfer_kg=None,
                 bound_force_margin: float = 1.1, bound_load_margin: float = 0.9,
                 bound_slip_margin: float = 0.003, bound_slip_cap: float = 0.05,
                 bound_accel_tol_mps2: float = 1.5, bound_spinup_tol_mps2: float = 2.0,
                 bound_sigma_mps: float = 0.05, bound_window_s: float = 1.0,
                 reanchor_min_s: float = 1.0, reanchor_sigma_mps: float = 0.05,
                 reanchor_bias_max_mps2: float = 0.5,
                 reanchor_spread_mps: float = 0.1) -> None:
        if not (re_m > 0 and dt > 0):
            raise InputError(f"re_m and dt must be > 0, got {re_m}, {dt}")
        self._bound_on = tire is not None and brake_gain_nm_per_pa is not None
        if (tire is None) != (brake_gain_nm_per_pa is None):
            raise InputError("the upper speed bound needs both tire and brake_gain_nm_per_pa")
        if self._bound_on:
            self._gain = np.atleast_1d(np.asarray(brake_gain_nm_per_pa, float))
            n = self._gain.size
            self._fz0 = (np.full(n, np.nan) if static_load_n is None
                         else np.broadcast_to(np.asarray(static_load_n, float), (n,)).copy())
            if not np.all(self._fz0 > 0):
                raise InputError("the upper speed bound needs static_load_n > 0 per wheel")
            self._fz_k = (np.zeros(n) if load_transfer_kg is None
                          else np.broadcast_to(np.asarray(load_transfer_kg, float), (n,)).copy())
            if not (wheel_inertia_kgm2 > 0 and bound_force_margin >= 1.0
                    and 0.0 < bound_load_margin <= 1.0 and bound_slip_margin >= 0.0
                    and 0.0 < bound_slip_cap < 0.5):
                raise InputError("bad upper-bound settings (wheel_inertia_kgm2 > 0, force margin "
                                 ">= 1, load margin in (0, 1], slip margin >= 0, cap in (0, 0.5))")
            self._iw = float(wheel_inertia_kgm2)
            # _bound_on: tire is a model or a path here
            mf = tire if isinstance(tire, MagicFormula) else MagicFormula.from_tir(cast(str, tire))
            # dry peak braking force and its slip on a load grid (the file as measured)
            fz_grid = np.linspace(250.0, 2.5 * float(np.max(self._fz0)), 48)
            self._fz_grid = fz_grid
            self._ratio = braking_peak_ratio(mf, fz_grid)   # |s_pk| / F_pk [1/N]
            self._f_margin, self._fz_margin = float(bound_force_margin), float(bound_load_margin)
            self._s_margin, self._s_cap = float(bound_slip_margin), float(bound_slip_cap)
            self._b_tol, self._b_up = float(bound_accel_tol_mps2), float(bound_spinup_tol_mps2)
            self._b_var = float(bound_sigma_mps) ** 2
            self._b_window = float(bound_window_s)
        self.re_m, self.dt = float(re_m), float(dt)
        self.sigma_w, self.k_slip, self.gate = float(sigma_w), float(k_slip), float(gate)
        self.q_v = float(accel_noise_mps2) ** 2 * self.dt * 4.0
        self.q_b = float(bias_rate_mps2) ** 2
        self.p_brake = float(brake_threshold_pa)
        self.v_min = float(v_min_mps)
        self.ref_tol = float(ref_accel_tol_mps2)
        self.release_hold_s = float(release_hold_s)
        self.ref_stable_steps = int(ref_stable_steps)
        self.ra_min_s = float(reanchor_min_s)
        self.ra_var = float(reanchor_sigma_mps) ** 2
        self.ra_b_max = float(reanchor_bias_max_mps2)
        self.ra_spread = float(reanchor_spread_mps)
        cfg = np.zeros(_S.N_OC)
        cfg[_S.OC_RE], cfg[_S.OC_DT], cfg[_S.OC_SIGMA_W] = self.re_m, self.dt, self.sigma_w
        cfg[_S.OC_K_SLIP], cfg[_S.OC_GATE] = self.k_slip, self.gate
        cfg[_S.OC_Q_V], cfg[_S.OC_Q_B], cfg[_S.OC_P_BRAKE] = self.q_v, self.q_b, self.p_brake
        cfg[_S.OC_REF_TOL], cfg[_S.OC_RELEASE_HOLD] = self.ref_tol, self.release_hold_s
        cfg[_S.OC_REF_STEPS], cfg[_S.OC_RA_MIN] = self.ref_stable_steps, self.ra_min_s
        cfg[_S.OC_RA_VAR], cfg[_S.OC_RA_BMAX] = self.ra_var, self.ra_b_max
        cfg[_S.OC_RA_SPREAD] = self.ra_spread
        self._cfg = cfg
        """Settings of the compiled update (:func:`.speed.speed_observer_update`)."""
        self._st: np.ndarray | None = None
        self.reset()

    def kernel_state(self, n_wheels: int) -> np.ndarray:
        """A fresh state vector of the compiled update for ``n_wheels`` (no upper bound)."""
        st = np.zeros(_S.speed_observer_state_size(n_wheels))
        st[_S.OS_SINCE_BRAKE] = math.inf
        st[_S.OS_VI] = math.nan
        return st

    def reset(self) -> None:
        self.x = np.zeros(2)
        self.P = np.diag([1.0, 0.05])
        self._init = False
        self.n_used = 0
        self._w_prev = None
        self._aw = None
        self._n_stable = None
        self._since_brake = math.inf
        self._drop = None        # per wheel: fall behind the car since its anchor [m/s]
        self._spun = None        # per wheel: spun up since the last disqualification
        self._n_qs = None        # per wheel: quasi-steady samples in a row (bound tolerance)
        self._p_prev = None
        self._v_low = 0.0        # best wheel speed, propagated with the accelerometer
        self.upper_bound = math.inf   # the latest upper bound used [m/s] (inf: none)
        self._vi = math.nan      # accelerometer alone, integrated since the last anchor [m/s]
        self._ti = 0.0           # time since the last anchor [s]
        self._ep_d = 0.0         # re-anchor episode: sum of (integrated - reference) [m/s]
        self._ep_t = 0.0         # ... sum of the times since the anchor [s]
        self._ep_n = 0           # ... samples
        self.n_reanchor = 0      # offset updates from re-anchors (diagnostics)
        self._st = None          # compiled update's state (no upper bound), at the first update

    def _slip_max(self, p, aw, a_car):
        """Largest stable-side slip per wheel for the pressures ``p`` and spin accelerations."""
        re = self.re_m
        f = (self._gain * p + self._iw * aw / re) / re * self._f_margin
        fz = np.maximum(self._fz0 + self._fz_k * a_car, 1.0) * self._fz_margin
        ratio = np.interp(fz, self._fz_grid, self._ratio)
        return np.where(f > 0.0, ratio * f, 0.0) + self._s_margin

    def update(self, wheel_speed_radps, accel_mps2: float, pressure_pa=None) -> float:
        """One sample: wheel spin [rad/s] (n,), acceleration [m/s^2], pressures [Pa] (n,)
        (None: unbraked) -> the speed estimate [m/s].

        Without the upper bound this is one compiled call
        (:func:`.speed.speed_observer_update`, which the ABS envs' step also runs)."""
        w = np.asarray(wheel_speed_radps, float)
        if not self._bound_on:
            if self._st is None:
                if not (np.isfinite(w) & (w >= 0)).any():
                    raise InputError("SpeedObserver: the first update needs a valid wheel speed")
                self._st = self.kernel_state(w.size)
            p = np.zeros(w.size) if pressure_pa is None else np.asarray(pressure_pa, float)
            v = _S.speed_observer_update(self._cfg, self._st, self.x, self.P, np.ascontiguousarray(w),
                                         float(accel_mps2), np.ascontiguousarray(p))
            self._init = True
            self.n_used = int(self._st[_S.OS_N_USED])
            self.n_reanchor = int(self._st[_S.OS_N_REANCHOR])
            return float(v)
        valid = np.isfinite(w) & (w >= 0)
        v_w = np.where(valid, w * self.re_m, 0.0)
        if not self._init:
            if not valid.any():
                raise InputError("SpeedObserver: the first update needs a valid wheel speed")
            self.x[0] = float(np.max(v_w[valid]))
            self._init = True
            self._w_prev = v_w
            self._aw = np.zeros(w.size)
            self._n_stable = np.zeros(w.size, dtype=int)
            self._drop = np.zeros(w.size)          # rolling freely at the start: anchored
            self._spun = np.zeros(w.size, dtype=bool)
            self._n_qs = np.zeros(w.size, dtype=int)
            self._p_prev = (np.zeros(w.size) if pressure_pa is None
                            else np.asarray(pressure_pa, float).copy())
            self._v_low = float(self.x[0])
            if self._bound_on:
                self._v_hist = np.full(max(int(round(self._b_window / self.dt)), 1), self._v_low)
                self._k_hist = 0
            return float(self.x[0])
        a = float(accel_mps2)
        a_car = a - self.x[1] if math.isfinite(a) else 0.0
        speed_predict(self.x, self.P, a if math.isfinite(a) else self.x[1], 0.0, 0.0, self.dt,
                      self.q_v if math.isfinite(a) else 25.0 * self.dt, self.q_b)
        if math.isfinite(self._vi):
            self._vi += self.dt * ((a if math.isfinite(a) else self.x[1]) - self.x[1])
            self._ti += self.dt
            if not math.isfinite(a):
                self._vi = math.nan          # no accelerometer: no offset evidence
        p = np.zeros(w.size) if pressure_pa is None else np.asarray(pressure_pa, float)
        braked = p > self.p_brake
        self._since_brake = 0.0 if braked.any() else self._since_brake + self.dt
        # a brake stop lasts beyond a short pressure release: a wheel released (ABS) is
        # spinning up towards free rolling and reads below the car until it is stable
        braking = self._since_brake <= self.release_hold_s
        # wheel spin acceleration [m/s^2], raw and filtered over ~3 samples; a wheel is
        # stable when both agree with the car's for ref_stable_steps samples in a row (a
        # wheel recovering from deep slip passes through the car's acceleration at its
        # slowest point, where the filtered value alone looks like free rolling)
        aw_raw = (v_w - self._w_prev) / self.dt
        self._aw += 0.3 * (aw_raw - self._aw)
        self._w_prev = v_w
        ok = (np.abs(self._aw - a_car) < self.ref_tol) & (np.abs(aw_raw - a_car) < self.ref_tol)
        self._n_stable = np.where(ok, self._n_stable + 1, 0)
        ref = valid & ~braked & (self._n_stable >= self.ref_stable_steps)
        ub_ok = None
        if self._bound_on:
            ub_ok, ub = self._bound_step(v_w, valid, ref, aw_raw, a_car, p)
        self.upper_bound = math.inf
        self._reanchor_step(v_w, ref, braking)
        if braking and not ref.any():
            # every wheel braked or recovering: a wheel is only a lower bound of the
            # car's speed (one-sided, b held)
            self.n_used = 0
            if valid.any():
                best = float(np.max(v_w[valid]))
                if best > self.x[0]:
                    speed_update_held_bias(self.x, self.P, best, self.sigma_w ** 2)
                    self.n_used = 1
            # ... and a lightly braked wheel on the stable side an upper bound
            if ub_ok is not None and ub_ok.any():
                # never below the best wheel speed propagated with the accelerometer
                # (a lower bound of the speed up to the offset over a short time)
                self.upper_bound = max(float(np.max(ub[ub_ok])), self._v_low)
                if self.x[0] > self.upper_bound:
                    speed_update_held_bias(self.x, self.P, self.upper_bound, self._b_var)
                    self.n_used += 1
            self.x[0] = max(self.x[0], 0.0)
            return float(self.x[0])
        self.n_used = speed_update_wheels_chain(self.x, self.P, v_w, valid, ref, braking,
                                                self.sigma_w, self.k_slip, self.gate,
                                                v_w, np.zeros(w.size))
        self.x[0] = max(self.x[0], 0.0)
        if not braking:
            # rolling freely: the filter learns b itself; the anchor follows it
            self._vi, self._ti = float(self.x[0]), 0.0
        return float(self.x[0])

    def _reanchor_step(self, v_w, ref, braking):
        """Offset evidence from a re-anchor during a stop (before the speed updates).

        ``_vi`` is the accelerometer alone (with ``b``) integrated from the last anchor
        (the estimate at the end of the previous free-rolling episode). While free-
        rolling references agree (spread within ``reanchor_spread_mps``) and the anchor
        is at least ``reanchor_min_s`` old, the gap ``_vi - median(ref)`` is collected;
        when the episode ends, ``mean(gap)/mean(time since anchor)`` is the offset left
        over and is folded into ``b`` by a scalar Kalman update with variance
        ``(sigma_w^2/n + reanchor_sigma^2 + accel noise integrated over T)/T^2``,
        ``b`` clipped to ``reanchor_bias_max_mps2``. The anchor then restarts at the
        re-anchored estimate.
        """
        if not braking:
            self._ep_n, self._ep_d, self._ep_t = 0, 0.0, 0.0
            return
        if ref.any():
            vr = v_w[ref]
            if (math.isfinite(self._vi) and self._ti >= self.ra_min_s
                    and float(np.max(vr) - np.min(vr)) <= self.ra_spread):
                self._ep_d += self._vi - float(np.median(vr))
                self._ep_t += self._ti
                self._ep_n += 1
            return
        # references gone: the episode (if any) ends
        if self._ep_n >= 2:
            n = self._ep_n
            t = self._ep_t / n
            e = (self._ep_d / n) / t
            r = (self.sigma_w ** 2 / n + self.ra_var + self.q_v * t / self.dt) / (t * t)
            p11 = self.P[1, 1]
            k = p11 / (p11 + r)
            self.x[1] = min(max(self.x[1] + k * e, -self.ra_b_max), self.ra_b_max)
            self.P[1, 1] = (1.0 - k) * p11
            self.P[0, 1] *= (1.0 - k)
            self.P[1, 0] = self.P[0, 1]
            self.n_reanchor += 1
        if self._ep_n > 0 or not math.isfinite(self._vi):
            # restart the anchor at the estimate the references left
            self._vi, self._ti = float(self.x[0]), 0.0
        self._ep_n, self._ep_d, self._ep_t = 0, 0.0, 0.0

    def _bound_step(self, v_w, valid, ref, aw_raw, a_car, p):
        """Per wheel: (qualifies for the upper bound, the bound [m/s]); updates the anchors."""
        dev = aw_raw - a_car
        n = v_w.size
        # best wheel speed of the last bound_window_s, propagated with the accelerometer
        self._v_hist += a_car * self.dt
        self._v_hist[self._k_hist] = float(np.max(v_w[valid])) if valid.any() else 0.0
        self._k_hist = (self._k_hist + 1) % self._v_hist.size
        self._v_low = float(np.max(self._v_hist))
        p_use = np.maximum(p, self._p_prev) if p.size == n else np.zeros(n)
        self._p_prev = p.copy() if p.size == n else np.zeros(n)
        qs = (np.abs(dev) < self._b_tol) & (np.abs(self._aw - a_car) < self._b_tol)
        self._n_qs = np.where(qs, self._n_qs + 1, 0)
        settled = self._n_qs >= self.ref_stable_steps
        # fall behind the car since the anchor (NaN: not anchored)
        self._drop = self._drop - dev * self.dt
        up = dev > self._b_up
        # a spin-up counts only if the wheel settles without first falling behind the
        # car again (a pressure rise during the spin-up can hold it on the unstable side)
        self._spun = (self._spun & ~(dev < -self._b_tol)) | up
        self._drop = np.where(up, np.nan, self._drop)
        anchor = (self._spun & settled) | ref
        self._drop = np.where(anchor, 0.0, self._drop)
        self._spun &= ~anchor
        s_max = self._slip_max(p_use, np.maximum(aw_raw, self._aw), a_car)
        v_hat = max(self.x[0], float(np.max(v_w[valid])) if valid.any() else 0.0)
        past = np.isfinite(self._drop) & (self._drop > s_max * v_hat)
        self._drop = np.where(past, np.nan, self._drop)
        ok = valid & settled & np.isfinite(self._drop) & (s_max <= self._s_cap) & (v_w > self.v_min)
        return ok, v_w / (1.0 - np.minimum(s_max, 0.5))

    @property
    def speed_mps(self) -> float:
        return float(self.x[0])
