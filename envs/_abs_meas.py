"""Compiled measurement stage of ABS-v0 and ABSVecEnv: car sensors, speed observer
and the real-time friction estimator's feed, for ``n`` cars in one call.

:func:`measure_kernel` runs after :func:`envs.abs.step_kernel` (physics and the ideal
measurement) and replaces, per selected car, what the options ask for:

- car sensors (``sensors="car"``): the wheel speeds of :class:`tirenet.vehicle.sensors.
  CanWheelSpeeds` (CAN frames with gamma-distributed intervals, 0.03 m/s noise, 0.01 km/h
  quantisation) and the pressures of :class:`~tirenet.vehicle.sensors.PressureSensors`,
  drawn from each car's own ``numpy.random.Generator`` in the order those classes draw (so
  a car's stream is the scalar env's for the same seed, bit for bit);
- the speed observer (``speed_signal="observer"``):
  :func:`tirenet.estimation.observers.speed.speed_observer_update`;
- the estimated friction (``friction_info="estimated"``): the feed of ABS-v0's class doc
  (wheel moment balance, load transfer from the measured deceleration, slip from the speed
  signal) into :func:`tirenet.estimation._kernels.realtime_update`, once per new wheel-speed
  frame.

Everything here reads measurements and the car's nominal data only (``feed_p``: nominal
brake gains, wheel inertia, static axle loads, mass, CoG height, wheelbase; ``re``: the
nominal rolling radius), never the simulator's state beyond what its sensors report.
No gymnasium import (the firewall test reads this module's imports).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit
from numba.typed import List

from tirenet.estimation import _kernels as EK
from tirenet.estimation.observers.speed import speed_observer_update

__all__ = ["measure_kernel", "measure_kernel_car", "make_generators", "set_generator",
           "CAR_W", "CAR_T", "CAR_NEXT", "CAR_SCALE", "N_CAR",
           "FD_PREV_W", "FD_PREV_T", "FD_UTIL", "FD_LAST_MU", "FD_HAS_PREV", "N_FD", "N_FP"]

# row indices of out (envs.abs.O_*; repeated here to keep this module free of gymnasium)
_O_T, _O_MU, _O_VMEAS, _O_AMEAS, _O_W, _O_P, _N_OUT = 3, 9, 12, 13, 14, 16, 19

# Per-car state (CAR_*, FD_*) and the feed's car data (N_FP) are rows of (n, ...) arrays laid
# out by offsets: one row per car of the batch, the state updated in place by the kernels.
CAR_W, CAR_T, CAR_NEXT, CAR_SCALE = 0, 2, 3, 4
N_CAR = 6
"""Car-sensor state per car: latest frame's wheel spin (2) [rad/s], its time [s], the next
frame's time [s], pressure-sensor scale factors (2)."""


class CarSensorConfig(NamedTuple):
    """Car-sensor settings (shared by every car; built by keyword in
    ``envs.abs._MeasArrays.start_car``, read by field name): gamma shape ``interval_shape``
    [-] and scale ``interval_scale_s`` [s] of the wheel-speed frame interval (scale 0: a
    fixed interval), ``wheel_noise_mps`` and resolution ``wheel_lsb_mps`` of the wheel
    speed [m/s], the mean frame interval ``interval_mean_s`` [s], the pressure noise
    ``pressure_noise_pa`` [Pa]."""

    interval_shape: float
    interval_scale_s: float
    wheel_noise_mps: float
    wheel_lsb_mps: float
    interval_mean_s: float
    pressure_noise_pa: float

FD_PREV_W, FD_PREV_T, FD_UTIL, FD_LAST_MU, FD_HAS_PREV = 0, 2, 3, 4, 5
N_FD = 6
"""Estimator-feed state per car: previous wheel spin (2), its time [s], the smoothed
friction used ``|Fx|/Fz`` [-], the latest friction given [-], previous sample present."""
N_FP = 8
"""Nominal car data of the feed: brake gains (2) [N m/Pa], wheel inertia [kg m^2], static
axle loads (2) [N], mass [kg], CoG height [m], wheelbase [m]."""


@njit(cache=True)
def _interval(gen, cc):  # pragma: no cover
    if cc.interval_scale_s == 0.0:
        return cc.interval_mean_s
    return gen.gamma(cc.interval_shape, cc.interval_scale_s)


@njit(cache=True)
def _frame(gen, cc, car, i, om0, om1, re):  # pragma: no cover
    """CanWheelSpeeds._frame: noise, quantisation, clip at 0, back to spin."""
    q = cc.wheel_lsb_mps
    for a in range(2):
        om = om0 if a == 0 else om1
        v = om * re + cc.wheel_noise_mps * gen.standard_normal()
        if q > 0:
            v = np.rint(v / q) * q
        car[i, CAR_W + a] = max(v, 0.0) / re


@njit(cache=True)
def measure_kernel(n_steps, phys_dt, dt_ctrl, v_stop, p_max, speed_rng, mu_rng, use_obs,
                   use_est, sel, out, obs, w_hist, v0, re, car, cc, obs_cfg, obs_st, obs_x,
                   obs_p, est_cfg, est_buf, est_slip, est_st, est_ef, feed_p,
                   feed):  # pragma: no cover
    """The measurement stage of one control step for the cars with ``sel[i]``, in place,
    without car sensors (see :func:`measure_kernel_car`)."""
    for i in range(sel.shape[0]):
        if sel[i]:
            _observe(i, True, False, dt_ctrl, v_stop, speed_rng, mu_rng, use_obs, use_est, out,
                     obs, v0, re, car, obs_cfg, obs_st, obs_x, obs_p, est_cfg, est_buf, est_slip,
                     est_st, est_ef, feed_p, feed)


@njit(cache=True)
def measure_kernel_car(n_steps, phys_dt, dt_ctrl, v_stop, p_max, speed_rng, mu_rng, use_obs,
                       use_est, sel, out, obs, w_hist, v0, re, gens, car, cc, obs_cfg, obs_st,
                       obs_x, obs_p, est_cfg, est_buf, est_slip, est_st, est_ef, feed_p,
                       feed):  # pragma: no cover
    """The measurement stage of one control step for the cars with ``sel[i]``, in place.

    Parameters
    ----------
    n_steps : int
        Physics steps of this control step (0: the reset measurement).
    phys_dt, dt_ctrl : float
        Physics and control periods [s]; ``v_stop`` [m/s] the low-speed guard; ``p_max``
        [Pa] the pressure range; ``speed_rng``, ``mu_rng`` the observation bounds.
    use_obs, use_est : bool
        Speed observer, estimated friction.
    sel : ndarray (n,) bool
        Cars measured now (others untouched).
    out, obs : ndarray
        :func:`envs.abs.step_kernel`'s outputs (N_OUT*n float64, 10*n float32), rewritten.
    w_hist : ndarray (n, h, 2)
        Wheel spin after each physics step of this call [rad/s] (the sensors' input).
    v0, re : ndarray (n,)
        Initial speed [m/s]; the car's nominal rolling radius [m].
    gens : numba.typed.List of numpy.random.Generator
        Each car's sensor generator.
    car, cc : ndarray
        Car-sensor state (n, N_CAR) and settings (:class:`CarSensorConfig`).
    obs_cfg, obs_st, obs_x, obs_p : ndarray
        Speed observer per car: settings (n, N_OC), state, ``x`` (n, 2), ``P`` (n, 2, 2).
    est_cfg : tirenet.estimation._kernels.RealtimeConfig
        The real-time estimator's settings (shared by every car).
    est_buf, est_slip, est_st, est_ef : ndarray
        Real-time estimator per car: see
        :func:`tirenet.estimation._kernels.realtime_update`.
    feed_p, feed : ndarray
        Nominal car data (n, N_FP) and feed state (n, N_FD).

    :func:`measure_kernel` is the same without car sensors (and without ``gens``).
    """
    for i in range(sel.shape[0]):
        if not sel[i]:
            continue
        o = _N_OUT * i
        v0i = v0[i]
        rei = re[i]
        gen = gens[i]
        t_prev = car[i, CAR_T]
        t_end = out[o + _O_T]
        for j in range(n_steps):
            tj = t_end - phys_dt * float(n_steps - 1 - j)
            if tj >= car[i, CAR_NEXT] - 1e-12:
                _frame(gen, cc, car, i, w_hist[i, j, 0], w_hist[i, j, 1], rei)
                car[i, CAR_T] = tj
                car[i, CAR_NEXT] += _interval(gen, cc)
                while car[i, CAR_NEXT] <= tj:
                    car[i, CAR_NEXT] += _interval(gen, cc)
        for a in range(2):
            pa = car[i, CAR_SCALE + a] * out[o + _O_P + a] + cc.pressure_noise_pa * gen.standard_normal()
            pa = min(max(pa, 0.0), p_max)
            wa = car[i, CAR_W + a]
            out[o + _O_W + a] = wa
            out[o + _O_P + a] = pa
            obs[10 * i + a] = min(max(wa * rei / v0i, 0.0), speed_rng)
            obs[10 * i + 4 + a] = pa / p_max
        new_frame = n_steps == 0 or car[i, CAR_T] > t_prev
        _observe(i, new_frame, True, dt_ctrl, v_stop, speed_rng, mu_rng, use_obs, use_est, out,
                 obs, v0, re, car, obs_cfg, obs_st, obs_x, obs_p, est_cfg, est_buf, est_slip,
                 est_st, est_ef, feed_p, feed)


@njit(cache=True)
def _observe(i, new_frame, use_car, dt_ctrl, v_stop, speed_rng, mu_rng, use_obs, use_est, out,
             obs, v0, re, car, obs_cfg, obs_st, obs_x, obs_p, est_cfg, est_buf, est_slip,
             est_st, est_ef, feed_p, feed):  # pragma: no cover
    """Speed observer and estimator feed of car ``i`` (after its sensors)."""
    o = _N_OUT * i
    if use_obs:
        w2 = np.empty(2)
        p2 = np.empty(2)
        for a in range(2):
            w2[a] = out[o + _O_W + a]
            p2[a] = out[o + _O_P + a]
        v_hat = speed_observer_update(obs_cfg[i], obs_st[i], obs_x[i], obs_p[i], w2,
                                      out[o + _O_AMEAS], p2)
        out[o + _O_VMEAS] = v_hat
        obs[10 * i + 2] = min(v_hat / v0[i], speed_rng)
    if use_est:
        mu = feed[i, FD_LAST_MU]
        if new_frame:
            mu = _feed(i, o, use_car, dt_ctrl, v_stop, out, re[i], car, est_cfg, est_buf[i],
                       est_slip[i], est_st[i], est_ef[i], feed_p[i], feed)
        out[o + _O_MU] = mu
        obs[10 * i + 6] = min(mu, mu_rng)


@njit(cache=True)
def make_generators(gen, n):  # pragma: no cover
    """A typed list of ``n`` references to ``gen`` (compiled and cached: a typed list built
    from Python compiles its methods anew in every process, seconds)."""
    lst = List()
    for _ in range(n):
        lst.append(gen)
    return lst


@njit(cache=True)
def set_generator(lst, i, gen):  # pragma: no cover
    """``lst[i] = gen`` (compiled, see :func:`make_generators`)."""
    lst[i] = gen


@njit(cache=True)
def _feed(i, o, use_car, dt_ctrl, v_stop, out, re, car, cfg, buf, slip_raw, st, ef, fp,
          feed):  # pragma: no cover
    """ABS-v0's estimator feed (its class doc) for car ``i``; returns the friction given."""
    w0, w1 = out[o + _O_W], out[o + _O_W + 1]
    v_meas, a_meas = out[o + _O_VMEAS], out[o + _O_AMEAS]
    t_now = car[i, CAR_T] if use_car else out[o + _O_T]
    had_prev = feed[i, FD_HAS_PREV] > 0.0
    pw0, pw1, prev_t = feed[i, FD_PREV_W], feed[i, FD_PREV_W + 1], feed[i, FD_PREV_T]
    feed[i, FD_PREV_W], feed[i, FD_PREV_W + 1], feed[i, FD_PREV_T] = w0, w1, t_now
    feed[i, FD_HAS_PREV] = 1.0
    mu = feed[i, FD_LAST_MU]
    if had_prev and v_meas > v_stop and t_now > prev_t:
        den = (t_now - prev_t) if use_car else dt_ctrl
        ax = min(a_meas, 0.0)
        dfz = fp[5] * ax * fp[6] / fp[7]
        util = 0.0
        for a in range(2):
            wa = w0 if a == 0 else w1
            pwa = pw0 if a == 0 else pw1
            domega = (wa - pwa) / den
            fx = -(fp[a] * out[o + _O_P + a] + fp[2] * domega) / re
            load = fp[3] - dfz if a == 0 else fp[4] + dfz
            fz = max(load, 0.0) / 2.0
            slip = (wa * re - v_meas) / v_meas
            if wa * re > 0.1 * v_meas and fz > 0:
                EK.realtime_update(cfg, buf, slip_raw, st, ef, slip, fx, fz, 1.0)
                mu = ef[EK.EF_MU]
                util = max(util, abs(fx) / fz)
        feed[i, FD_UTIL] += 0.3 * (util - feed[i, FD_UTIL])
        mu = max(mu, feed[i, FD_UTIL])
    feed[i, FD_LAST_MU] = mu
    return mu
