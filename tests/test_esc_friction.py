"""ESC-v0 on estimated friction: the estimated friction never claims a certainty it does not have
on a plant whose tire is not the estimator's, and the ESC falls back when it is not valid."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tirenet.control.esc import (CARRIED_HOLD_S, FALLBACK_MU, FRICTION_HOLD_S, MU_RAISE_FROM,
                                 MU_RAISE_FULL, MU_SIGMA_K, ESCMeasurements, make_controller,
                                 nominal_reference)
from tirenet.errors import InputError
from tirenet.estimation.vehicle_state import MU_CARRIED_MARGIN_G, MU_CARRIED_SCALE_MARGIN
from tirenet.vehicle.longitudinal import G_MPS2

TUNING_SEED = 5
"""Tuning seed whose plant (Chrono mf_185_80R14, cornering stiffness 0.47 of the nominal
tire's at 4 kN) drove the old EKF friction scale to its 0.08 bound, valid with sigma 0.008."""


def _meas(mu, valid, ay=0.0):
    return ESCMeasurements(yaw_rate_radps=0.0, ay_mps2=ay, steering_wheel_rad=0.0,
                           speed_mps=22.0, wheel_speeds_mps=np.full(4, 22.0),
                           pressures_pa=np.zeros(4), mu=mu, mu_valid=valid)


def _aware():
    return make_controller("aware", nominal_reference())


def test_esc_uses_a_valid_estimate():
    ctl = _aware()
    ctl.reset()
    ctl(_meas(0.3, True), 0.01)
    assert ctl.last_mu == pytest.approx(0.3) and not ctl.used_fallback


def test_esc_falls_back_when_the_estimate_is_not_valid():
    ctl = _aware()
    ctl.reset()
    ctl(_meas(0.09, False), 0.01)
    assert ctl.used_fallback and ctl.last_mu == pytest.approx(FALLBACK_MU)
    # the yaw-rate reference is bounded by the fallback, not by the invalid 0.09
    delta = math.radians(90.0) / ctl.ref.params.steering_ratio
    assert ctl.last_r_ref == pytest.approx(ctl.ref.yaw_rate(delta * 0.0, 22.0, FALLBACK_MU))
    big = ctl.ref.yaw_rate(delta, 22.0, ctl.last_mu)
    assert big > ctl.ref.yaw_rate(delta, 22.0, 0.09) * 5


def test_fallback_bounded_below_by_the_carried_acceleration_and_released_after_the_hold():
    ctl = make_controller("aware", nominal_reference(), fallback_mu=0.5)
    ctl.reset()
    # a single 0.9 g sample is noise to the low-pass: it does not lift the floor
    ctl(_meas(0.09, False, ay=0.9 * G_MPS2), 0.01)
    assert ctl.last_mu == pytest.approx(0.5)
    for _ in range(300):                       # 3 s at 0.9 g: low-passed, less the margins
        ctl(_meas(0.09, False, ay=0.9 * G_MPS2), 0.01)
    floor = 0.9 * (1.0 - MU_CARRIED_SCALE_MARGIN) - MU_CARRIED_MARGIN_G
    assert ctl.last_mu == pytest.approx(floor, abs=1e-6)
    assert ctl.last_mu < 0.9
    n = int(CARRIED_HOLD_S / 0.01) - 5
    for _ in range(n):                         # still held
        ctl(_meas(0.09, False, ay=0.0), 0.01)
    assert ctl.last_mu == pytest.approx(floor, abs=1e-6)
    for _ in range(20):                        # released
        ctl(_meas(0.09, False, ay=0.0), 0.01)
    assert ctl.last_mu == pytest.approx(0.5)


def test_estimator_carried_friction_replaces_the_raw_acceleration():
    ctl = make_controller("aware", nominal_reference(), fallback_mu=0.5)
    ctl.reset()
    m = ESCMeasurements(yaw_rate_radps=0.0, ay_mps2=0.9 * G_MPS2, steering_wheel_rad=0.0,
                        speed_mps=22.0, wheel_speeds_mps=np.full(4, 22.0),
                        pressures_pa=np.zeros(4), mu=0.09, mu_valid=False, carried_g=0.3)
    for _ in range(100):
        ctl(m, 0.01)
    assert ctl.last_mu == pytest.approx(0.5)   # the estimator's 0.3 g, not the raw 0.9 g


def test_last_valid_friction_kept_for_the_hold_then_the_fallback():
    ctl = _aware()
    ctl.reset()
    ctl(_meas(0.3, True), 0.01)
    n = int(FRICTION_HOLD_S / 0.01) - 5
    for _ in range(n):
        ctl(_meas(0.9, False), 0.01)
    assert ctl.used_fallback and ctl.last_mu == pytest.approx(0.3)
    for _ in range(20):
        ctl(_meas(0.9, False), 0.01)
    assert ctl.last_mu == pytest.approx(FALLBACK_MU)


def test_fixed_mu_controllers_ignore_the_flag_and_bad_fallback_refused():
    ctl = make_controller("unaware", nominal_reference())
    ctl.reset()
    ctl(_meas(0.09, False), 0.01)
    assert ctl.last_mu == pytest.approx(0.8) and not ctl.used_fallback
    with pytest.raises(InputError, match="fallback_mu"):
        make_controller("aware", nominal_reference(), fallback_mu=0.0)


def _episode(amplitude_factor=5.0, lobe="left", surface="dry_asphalt", seed=TUNING_SEED):
    from tirenet.bench.envs import make_env
    from tirenet.truth import scoring
    from tirenet.vehicle.plants import plant_for_seed

    env = make_env("ESC", surface=surface, amplitude_factor=amplitude_factor,
                   friction_info="estimated", first_lobe=lobe, plant=plant_for_seed(seed),
                   sensors="production")
    ctl = make_controller("aware", env.reference, p_max_pa=env.p_max,
                          rolling_radius_m=env.nominal_rolling_radius_m)
    vse = env._vse
    step = vse.step
    rec = []

    def recording(frame):
        e = step(frame)
        rec.append((e.mu_scale, e.mu_scale_std, e.mu_scale_valid))
        return e

    vse.step = recording
    info = env.run_controller(ctl, seed=seed)
    with scoring():
        mu_true = env.mu_true
    scale = env._mu_y_file
    mu = np.array([r[0] for r in rec]) * scale
    sd = np.array([r[1] for r in rec]) * scale
    ok = np.array([r[2] for r in rec])
    return info, mu_true, mu, sd, ok


def test_mismatched_plant_friction_never_valid_while_far_from_the_truth():
    """Tuning seed 5 (a tire with about half the nominal cornering stiffness), FMVSS 126
    5A on dry asphalt: every friction sample flagged valid is within 3 of its own sigmas
    (plus 0.05) of the plant's true lateral peak friction, and the friction never falls
    below half the truth (the old estimator: mu 0.09 valid with sigma 0.008 against a
    true 0.90), and the car passes."""
    info, mu_true, mu, sd, ok = _episode()
    assert np.all(np.isfinite(mu)) and np.all(sd > 0)
    err = np.abs(mu - mu_true)
    # not vacuous: the identified dry road is valid for part of the run
    assert ok.mean() > 0.05, float(ok.mean())
    assert np.all(err[ok] <= 3.0 * sd[ok] + 0.05), float(np.max(err[ok] / sd[ok]))
    assert mu.min() > 0.5 * mu_true, (mu.min(), mu_true)
    assert info["fmvss126"]["passed"], info["fmvss126"]


def _meas_std(mu, std, valid=True):
    return ESCMeasurements(yaw_rate_radps=0.0, ay_mps2=0.0, steering_wheel_rad=0.0,
                           speed_mps=22.0, wheel_speeds_mps=np.full(4, 22.0),
                           pressures_pa=np.zeros(4), mu=mu, mu_valid=valid, mu_std=std)


def test_valid_estimate_raised_by_its_sigma_only_where_it_under_reads():
    ctl = _aware()
    assert ctl.mu_sigma_k == MU_SIGMA_K
    assert FALLBACK_MU == 1.0 and MU_SIGMA_K == 1.0      # the literals below assume them
    assert (MU_RAISE_FROM, MU_RAISE_FULL) == (0.7, 0.8)
    ctl.reset()
    ctl(_meas_std(0.3, 0.05), 0.01)               # a low estimate is taken as it is
    assert ctl.last_mu == pytest.approx(0.3)
    ctl(_meas_std(0.7, 0.1), 0.01)
    assert ctl.last_mu == pytest.approx(0.7)
    ctl(_meas_std(0.75, 0.1), 0.01)               # half the raise half-way
    assert ctl.last_mu == pytest.approx(0.8)
    ctl(_meas_std(0.8, 0.1), 0.01)                # the whole sigma from MU_RAISE_FULL up
    assert ctl.last_mu == pytest.approx(0.9)
    # the hold keeps the raised value; an invalid estimate's sigma is not used
    ctl(_meas_std(0.2, 0.5, valid=False), 0.01)
    assert ctl.used_fallback and ctl.last_mu == pytest.approx(0.9)
    ctl(_meas_std(0.95, 0.15), 0.01)              # never above the fallback's dry assumption
    assert ctl.last_mu == pytest.approx(1.0)
    ctl(_meas_std(1.1, 0.15), 0.01)               # nor lowered to it
    assert ctl.last_mu == pytest.approx(1.1)
    plain = make_controller("aware", nominal_reference(), mu_sigma_k=0.0)
    plain.reset()
    plain(_meas_std(0.85, 0.05), 0.01)
    assert plain.last_mu == pytest.approx(0.85)
    with pytest.raises(InputError):
        make_controller("aware", nominal_reference(), mu_sigma_k=-1.0)


SNOW_TUNING_SEED = 7
"""Tuning seed whose packed-snow FMVSS 126 5A run (first lobe right; plant: Chrono's Sedan
Pac02 tire, cornering stiffness 0.71 of the nominal's at 4 kN) had its valid friction above
the plant's true peak on every valid step before session 10 (median 1.26 x the truth): the
slip-angle scale learned in the first lobe on the dry prior was kept once the friction had
come down."""


def test_valid_friction_on_packed_snow_does_not_over_read():
    """Tuning seed 7, packed snow, 5A, first lobe right: the valid estimate is not above the
    plant's true peak on most of its valid steps (before: on every one), its median over the
    valid steps is not above the truth, and every valid sample covers the truth within two
    sigmas."""
    info, mu_true, mu, sd, ok = _episode(surface="packed_snow", lobe="right",
                                         seed=SNOW_TUNING_SEED)
    assert ok.mean() > 0.05, float(ok.mean())
    ratio = mu[ok] / mu_true
    assert np.mean(ratio > 1.0) <= 0.25, (float(np.mean(ratio > 1.0)), float(np.median(ratio)))
    assert np.median(ratio) <= 1.0, float(np.median(ratio))
    assert np.all(mu[ok] - 2.0 * sd[ok] <= mu_true), float(np.max((mu[ok] - mu_true) / sd[ok]))
    # the yaw-rate criteria hold (the lateral one is out of reach at mu 0.3)
    f = info["fmvss126"]
    assert f["pass_yrr_1_0"] and f["pass_yrr_1_75"], f


def test_stiffness_rebase_ratio_validated():
    from tirenet.estimation.vehicle_state import EstimatorTuning, VehicleStateEstimator

    for bad in (-0.1, 1.0, float("nan")):
        with pytest.raises(InputError, match="cs_rebase_ratio"):
            VehicleStateEstimator(tuning=EstimatorTuning(cs_rebase_ratio=bad))
