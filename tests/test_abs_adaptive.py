"""ABS: peak seeking, the untrusted-estimate fallback and the estimator's change
detection (the bench's FA_ADAPTIVE options)."""

import math

import numpy as np
import pytest

from envs.abs import ABSEnv
from tirenet.bench.abs_eval import ENV_DEFAULTS, FA_ADAPTIVE, PROBE
from tirenet.control.abs import FrictionAwareABS, Measurements
from tirenet.errors import ConfigError, InputError
from tirenet.estimation.realtime import RealtimeEstimator
from tirenet.tire.brush import _force
from tirenet.truth import reads_outside_scoring, scoring
from tirenet.vehicle.plants import plant_for_seed


def _stop(env, ctl, seed, plant):
    _, info = env.reset(seed=seed, options={"plant": plant})
    ctl.reset()
    done = False
    while not done:
        p = ctl.act(env.measurements())
        _, _, te, tr, info = env.step(env.pressure_to_action(np.clip(p, 0, env.p_max)))
        done = te or tr
    assert te
    return info["stopping_distance_m"] / info["bound_m"]


def test_peak_seeking_finds_a_larger_peak_slip_and_stops_shorter():
    """Tuning plant 0 peaks at twice the nominal tire's slip on dry asphalt (-0.205 against
    -0.102): with the oracle friction, the nominal target stops at 1.057x the bound; peak
    seeking raises the slip factor (to 1.39) and stops at 1.024x."""
    env = ABSEnv(surface="dry_asphalt", friction_info="oracle", sensors="car", max_time_s=10.0)
    plant = plant_for_seed(0)
    base = FrictionAwareABS(env.params, re_m=env.re_m, tire=env.nominal_tire)
    seek = FrictionAwareABS(env.params, re_m=env.re_m, tire=env.nominal_tire, peak_seeking=True,
                            seek_mu_ref=0.4, seek_gain=0.3)
    r0 = _stop(env, base, 0, plant)
    r1 = _stop(env, seek, 0, plant)
    assert max(g for _, g in seek.slip_gain_trace) > 1.25      # measured 1.39
    assert r1 < r0 - 0.02


def _meas(slip_front, mu, valid, std, used, v=20.0):
    re = 0.3
    w = np.array([(1 + slip_front) * v / re, v / re])
    return Measurements(0.0, w, v, -5.0, np.array([5e6, 3e6]), mu, mu_valid=valid,
                        mu_std=std, mu_used=used)


def _ctl(**kw):
    return FrictionAwareABS(re_m=0.3, **{**{k: v for k, v in FA_ADAPTIVE.items()
                                           if k.startswith("untrusted")}, **kw})


def test_untrusted_estimate_is_kept_until_the_wheels_contradict_it():
    a, b = _ctl(), _ctl()
    # not valid, but the slip is still inside the target of mu 0.8: the value stands
    m = _meas(-0.02, 0.8, False, math.inf, 0.1)
    np.testing.assert_array_equal(a.act(m), b.act(_meas(-0.02, 0.8, None, None, None)))
    assert not a._contradicted


def test_contradicted_estimate_falls_back_to_the_used_friction():
    a = _ctl()
    used = 0.1
    out = a.act(_meas(-0.3, 0.8, False, math.inf, used))      # far beyond the target of 0.8
    assert a._contradicted
    ref = _ctl()
    mu_fb = max(FA_ADAPTIVE["untrusted_floor"], FA_ADAPTIVE["untrusted_margin"] * used)
    np.testing.assert_array_equal(out, ref.act(_meas(-0.3, mu_fb, None, None, None)))


def test_valid_precise_estimate_is_used_as_given():
    a = _ctl()
    out = a.act(_meas(-0.3, 0.8, True, 0.01, 0.1))
    assert not a._contradicted
    np.testing.assert_array_equal(out, _ctl().act(_meas(-0.3, 0.8, None, None, None)))


def test_uncertain_valid_estimate_is_not_trusted():
    a = _ctl()
    a.act(_meas(-0.3, 0.8, True, 0.2, 0.1))     # sigma/mu 0.25 > 0.1
    assert a._contradicted


def test_seek_options_are_checked():
    with pytest.raises(InputError):
        FrictionAwareABS(re_m=0.3, peak_seeking=True, seek_amplitude=0.7)


def _drop_run(change_points):
    est = RealtimeEstimator("fx", change_points=change_points)
    rng = np.random.default_rng(0)
    fz = 4000.0
    flags = []
    for i in range(600):
        mu = 1.0 if i < 300 else 0.3
        s = -min(0.15, 0.001 * (i % 300 + 1)) if i < 300 else -0.03 - 0.01 * np.sin(i / 7)
        e = est.update(s, _force(s / (1 + s), 1.2e5, mu * fz)[0] + rng.normal(0, 20), fz)
        flags.append((e.mu, e.valid))
    return est, flags


def test_change_detection_flags_a_friction_drop():
    """A ramp on mu 1.0, then constant-ish slip on mu 0.3: without change detection the
    window mixes both and the fit stays valid at mu > 1 (the old behaviour); with it the
    estimate is flagged not valid within 40 points (two axles at 100 Hz: 200 ms)."""
    old, f_old = _drop_run(None)
    assert all(v for _, v in f_old[330:]) and f_old[-1][0] > 0.9 and old.n_changes == 0
    new, f_new = _drop_run(20)
    assert f_new[299][1]                                  # valid on the first surface
    assert not any(v for _, v in f_new[340:])
    assert new.n_changes >= 1
    assert f_new[299] == f_old[299]                       # identical before the drop


def test_change_detection_options_are_checked():
    with pytest.raises(InputError):
        RealtimeEstimator("fx", change_points=2)
    with pytest.raises(InputError):
        RealtimeEstimator("fx", change_points=10, change_ratio=1.5)
    with pytest.raises(ConfigError):
        ABSEnv(estimator_change_points=1)


def test_env_gives_mu_used_only_in_estimated_mode():
    env = ABSEnv(friction_info="estimated", estimator_change_points=20, max_time_s=0.2)
    env.reset(seed=0)
    env.step(np.zeros(2))
    m = env.measurements()
    assert m.mu_used is not None and m.mu_used >= 0
    env2 = ABSEnv(friction_info="oracle", max_time_s=0.2)
    env2.reset(seed=0)
    assert env2.measurements().mu_used is None


def test_bench_controller_keeps_the_truth_firewall():
    """The bench's friction-aware ABS (peak seeking, fallback, change detection) on a
    population plant reads no truth outside scoring."""
    env = ABSEnv(surface="packed_snow", friction_info="estimated",
                 **{**ENV_DEFAULTS, "max_time_s": 2.0})
    ctl = FrictionAwareABS(env.params, re_m=env.re_m, tire=env.nominal_tire, **PROBE, **FA_ADAPTIVE)
    env.truth.set_strict(True)
    reads_outside_scoring()                    # clear
    env.reset(seed=3, options={"plant": plant_for_seed(3)})
    ctl.reset()
    done = False
    while not done:
        p = ctl.act(env.measurements())
        _, _, te, tr, _ = env.step(env.pressure_to_action(np.clip(p, 0, env.p_max)))
        done = te or tr
    assert reads_outside_scoring() == []
    with scoring():
        assert env.truth.plant == plant_for_seed(3)
