"""Estimates never claim certainty the data cannot give; bad input gets a clear error.

Identifiability, residual degrees of freedom, physical bounds, and bad inputs (each bad
value a ``ValueError`` subclass naming it).
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tirenet.estimation import (
    FrictionFusion,
    FusionParams,
    RealtimeEstimator,
    fit_brush,
    fusion_init,
)
from tirenet.estimation._validate import EstimationInputError
from tirenet.tire import SAMPLE_TIR_61, MagicFormula


# --- fit_brush: unidentifiable data ------------------------------------------------------
@pytest.mark.parametrize("slip, fx", [
    ([-0.05, -0.05, -0.05], [-3000.0, -3000.0, -3000.0]),        # constant data
    ([-0.02, -0.05], [-2000.0, -3000.0]),                         # two points: exact fit
    ([-0.02, -0.05] * 5, [-2000.0, -3000.0] * 5),                 # two slips, repeated
])
def test_fit_unidentifiable_is_infinite_sigma_and_not_valid(slip, fx):
    r = fit_brush("fx", slip, fx, 4000.0)
    assert r.mu_std == math.inf and not r.identifiable and not r.valid


def test_fit_on_curve_is_valid_and_finite():
    mf = MagicFormula.from_tir(SAMPLE_TIR_61)
    lam = np.linspace(0.0, -0.15, 60)
    r = fit_brush("fx", lam, mf.pure_fx(lam, 4000.0), 4000.0)
    assert r.valid and r.identifiable and 0 < r.mu_std < 0.1 and r.utilization <= 1.1


def test_fit_that_cannot_carry_the_force_is_not_valid():
    # forces far above what any fitted mu on the linear part carries: utilisation > 1.1
    lam = np.array([-0.01, -0.02, -0.03, -0.2])
    fx = np.array([-1000.0, -2000.0, -3000.0, -400.0]) * 3
    r = fit_brush("fx", lam, fx, 4000.0)
    assert not r.valid or r.utilization <= 1.1


# --- RealtimeEstimator ------------------------------------------------------------------
def test_realtime_two_slips_never_valid():
    est = RealtimeEstimator.paper("fx")
    for i in range(60):
        e = est.update([0.12, 0.2][i % 2], [3000.0, 3300.0][i % 2], 4000.0)
    assert not e.valid and e.mu_std == math.inf


def _brush_stream(glitch: bool, max_utilization: float):
    from tirenet.tire.brush import fy as brush_fy

    rng = np.random.default_rng(0)
    est = RealtimeEstimator("fy", window=100, max_utilization=max_utilization)
    n_valid = n_over = 0
    for i in range(300):
        a = rng.uniform(-0.15, 0.15)
        fy = float(brush_fy(a, 4000.0, 60000.0, 0.5)) + rng.normal(0.0, 20.0)
        if glitch and i % 25 == 0:
            fy *= 2.5  # a force-estimator glitch: 2.5 times what the road can carry
        e = est.update(a, fy, 4000.0)
        n_valid += e.valid
        n_over += e.valid and e.utilization > 1.1
    return n_valid, n_over


def test_realtime_rejects_fit_with_utilisation_above_bound():
    # without the bound the glitches leave a valid mu at utilisation ~2.4 (as on the real
    # comma2k19 data); with it no such fit is accepted, clean data still are
    assert _brush_stream(True, 10.0)[1] > 100
    assert _brush_stream(True, 1.1)[1] == 0
    n_valid, n_over = _brush_stream(False, 1.1)
    assert n_valid > 200 and n_over == 0


def test_realtime_tiny_slip_no_error():
    est = RealtimeEstimator("fx")
    for _ in range(30):
        e = est.update(1e-200, 0.0, 4000.0)
    assert not e.valid and math.isfinite(e.mu)


# --- bad input: a ValueError subclass naming the argument --------------------------------
_bad_float = st.sampled_from([math.nan, math.inf, -math.inf, 1e300, -1e300, -1.0, 0.0])


@settings(max_examples=40, deadline=None)
@given(name=st.sampled_from(["window", "mu0", "c0", "weight_power", "nonlinearity_ratio",
                             "min_points", "a", "max_utilization"]), value=_bad_float)
def test_realtime_constructor_bad_values(name, value):
    legit = {"weight_power": lambda v: 0.0 <= v <= 16.0,
             "nonlinearity_ratio": lambda v: 1.0 <= v < 1e301}
    try:
        RealtimeEstimator("fx", **{name: value})
    except EstimationInputError as e:
        assert name in str(e)
        assert not legit.get(name, lambda v: False)(value)
    else:  # accepted only where the value is legitimately in range
        assert legit.get(name, lambda v: False)(value)


@settings(max_examples=30, deadline=None)
@given(slip=st.sampled_from([math.nan, math.inf, 3.0, -2.0, 1e160]),
       mode=st.sampled_from(["fy", "mz"]))
def test_realtime_update_bad_slip_angle(slip, mode):
    est = RealtimeEstimator(mode, a=0.07)
    with pytest.raises(EstimationInputError, match="slip"):
        est.update(slip, 100.0, 4000.0)


@pytest.mark.parametrize("kwargs, name", [
    (dict(mu0=1e300), "mu0"), (dict(c0=math.inf), "c0"), (dict(mu0=-1.0), "mu0"),
    (dict(weights=[1.0, math.nan, 1.0]), "weights"),
])
def test_fit_bad_start_values_named(kwargs, name):
    with pytest.raises(EstimationInputError, match=name):
        fit_brush("fx", [0.0, -0.05, -0.1], [0.0, -2000.0, -3000.0], 4000.0, **kwargs)


def test_fit_huge_weights_and_contact_length():
    r = fit_brush("fx", [-0.02, -0.05, -0.1], [-2000.0, -3000.0, -3300.0], 4000.0,
                  weights=[1e308, 1e308, 1e308])
    assert math.isfinite(r.mu) and math.isfinite(r.mu_std)
    with pytest.raises(EstimationInputError, match="a must be"):
        fit_brush("mz", [0.01, 0.02, 0.03], [10.0, 20.0, 25.0], 4000.0, a=1e300)


def test_fusion_bad_inputs():
    f = FrictionFusion(["dry_asphalt", "wet_asphalt"])
    out = f.update(0.0, slip_ratio=1e160, class_proba=[0.5, 0.5])
    assert math.isfinite(out.mu) and math.isfinite(out.sigma)
    for est, match in [({"fx": (0.8,)}, "pair"), ({"fx": (1e300, 0.0)}, "mu=1e"),
                       ({"fx": ("a", 0.1)}, "numbers")]:
        with pytest.raises(EstimationInputError, match=match):
            f.update(0.1, estimates=est)
    with pytest.raises(EstimationInputError, match="slip_angle"):
        f.update(0.1, slip_angle=3.0)
    for cm, cv, match in [([math.nan, 0.5], [0.01, 0.01], "class_mu"),
                          ([0.8, 0.5], [math.inf, 0.01], "class_var")]:
        with pytest.raises(EstimationInputError, match=match):
            fusion_init(["a", "b"], cm, cv)


@pytest.mark.parametrize("name, value", [("slip_ratio_gate", 0.0), ("prior_std", 0.0),
                                         ("switch_rate_hz", math.nan), ("drift_rate", -1.0),
                                         ("rate_smoothing", 2.0)])
def test_fusion_params_validated(name, value):
    with pytest.raises(EstimationInputError, match=name):
        FusionParams(**{name: value})


def test_fusion_without_information_is_not_valid():
    f = FrictionFusion(["dry_asphalt", "wet_asphalt"])
    out = f.update(0.0)
    assert not out.valid and out.dominant == "prior"
    out = f.update(0.1, estimates={"fx": (0.9, 0.02)})
    assert out.valid


def test_ekf_friction_flag_follows_excitation():
    """ESC-v0 on packed snow with the state estimator: the EKF's friction scale becomes
    valid only once the sine with dwell has excited it, and then near the snow's 0.3."""
    from envs.esc import ESCEnv, run_esc_episode
    from tirenet.control.esc import make_controller

    env = ESCEnv(surface="packed_snow", friction_info="estimated", amplitude_factor=4.0)
    ctl = make_controller("aware", env.reference, p_max_pa=env.p_max)
    env.reset(seed=3)
    rec = []
    step = env._vse.step

    def recording(frame):
        e = step(frame)
        rec.append((abs(e.ay_mps2), e.mu_scale, e.mu_scale_std, e.mu_scale_valid))
        return e

    env._vse.step = recording
    run_esc_episode(env, ctl, seed=3)
    ay, mu, sd, ok = (np.array(c) for c in zip(*rec))
    assert ok.any() and not ok[0]
    first = int(np.argmax(ok))
    assert np.max(ay[:first + 1]) > 1.0  # no validity before a lateral excitation
    assert np.all(sd[ok] < 0.1) and np.all(np.abs(mu[ok] - 0.3) < 0.15)
