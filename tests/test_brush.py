"""Property tests of the brush tire model (paper eqs. 1-4)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tirenet.estimation import _kernels as K
from tirenet.tire import brush

loads = st.floats(500.0, 12000.0)
stiff = st.floats(2e4, 3e5)
mus = st.floats(0.05, 1.5)
angles = st.floats(-1.2, 1.2)
ratios = st.floats(-0.45, 2.0)  # the mirror slip -s/(1+s) stays >= -1


@settings(max_examples=200, deadline=None)
@given(alpha=angles, fz=loads, c=stiff, mu=mus)
def test_lateral_odd_and_opposes_slip(alpha, fz, c, mu):
    f = brush.fy(alpha, fz, c, mu)
    assert brush.fy(-alpha, fz, c, mu) == pytest.approx(-f, abs=1e-9)
    assert f * alpha <= 0.0  # Fy opposes the slip angle
    m = brush.mz(alpha, fz, c, mu, 0.07)
    assert brush.mz(-alpha, fz, c, mu, 0.07) == pytest.approx(-m, abs=1e-9)
    assert m * alpha >= 0.0  # Mz has the sign of the slip angle


@settings(max_examples=200, deadline=None)
@given(lam=ratios, fz=loads, c=stiff, mu=mus)
def test_longitudinal_odd_in_theoretical_slip_and_bounded(lam, fz, c, mu):
    f = brush.fx(lam, fz, c, mu)
    assert abs(f) <= mu * fz * (1 + 1e-12)
    s = lam / (1 + lam)
    lam_mirror = -s / (1 + s)  # theoretical slip -s
    assert brush.fx(lam_mirror, fz, c, mu) == pytest.approx(-f, rel=1e-9, abs=1e-9)
    assert f * lam >= 0.0


@settings(max_examples=200, deadline=None)
@given(alpha=angles, fz=loads, c=stiff, mu=mus)
def test_lateral_bounded_by_friction(alpha, fz, c, mu):
    assert abs(brush.fy(alpha, fz, c, mu)) <= mu * fz * (1 + 1e-12)


@settings(max_examples=100, deadline=None)
@given(fz=loads, c=stiff, mu=mus)
def test_continuity_at_full_sliding(fz, c, mu):
    s_sl = 3 * mu * fz / c  # theta*|s| = 1
    if s_sl > 5:  # tan(alpha) cannot reach it inside the valid slip angles
        return
    alpha_sl = np.arctan(s_sl)
    for eps in (1e-6, 1e-8):
        below = brush.fy(alpha_sl * (1 - eps), fz, c, mu)
        above = brush.fy(alpha_sl * (1 + eps), fz, c, mu)
        assert below == pytest.approx(-mu * fz, rel=1e-6)
        assert above == pytest.approx(-mu * fz, rel=1e-12)
        # Mz falls continuously to zero at full sliding and stays there
        assert abs(brush.mz(alpha_sl * (1 - eps), fz, c, mu, 0.07)) < 1e-6 * c * 0.07
        assert brush.mz(alpha_sl * (1 + eps), fz, c, mu, 0.07) == 0.0


@settings(max_examples=100, deadline=None)
@given(fz=loads, c=stiff, mu=mus)
def test_small_slip_slope_is_the_stiffness(fz, c, mu):
    h = 1e-7 * mu * fz / c
    slope_x = (brush.fx(h, fz, c, mu) - brush.fx(-h, fz, c, mu)) / (2 * h)
    assert slope_x == pytest.approx(c, rel=1e-5)
    slope_y = -(brush.fy(h, fz, c, mu) - brush.fy(-h, fz, c, mu)) / (2 * h)
    assert slope_y == pytest.approx(c, rel=1e-5)
    a = 0.06
    slope_m = (brush.mz(h, fz, c, mu, a) - brush.mz(-h, fz, c, mu, a)) / (2 * h)
    assert slope_m == pytest.approx(c * a / 3, rel=1e-5)  # t0 = a/3


def test_cubic_sign_is_the_brush_result():
    """F = C s - C^2|s|s/(3m) + C^3 s^3/(27 m^2): the PDF's minus on the cubic is wrong."""
    fz, c, mu = 4000.0, 80000.0, 0.9
    m = mu * fz
    s = np.linspace(-0.1, 0.1, 11)
    cubic = c * s - c**2 * np.abs(s) * s / (3 * m) + c**3 * s**3 / (27 * m**2)
    assert np.allclose(brush.fy(np.arctan(s), fz, c, mu), -cubic, rtol=1e-12, atol=1e-9)


@settings(max_examples=100, deadline=None)
@given(lam=st.floats(-0.9, 0.9), alpha=st.floats(-0.6, 0.6), fz=loads, c=stiff, mu=mus)
def test_combined_reduces_to_pure_and_respects_friction_circle(lam, alpha, fz, c, mu):
    a = 0.07
    fx0, fy0, mz0 = brush.combined(lam, 0.0, fz, c, c, mu, a)
    assert fx0 == pytest.approx(brush.fx(lam, fz, c, mu), rel=1e-9, abs=1e-9)
    assert fy0 == pytest.approx(0.0, abs=1e-9)
    fx1, fy1, mz1 = brush.combined(0.0, alpha, fz, c, c, mu, a)
    assert fy1 == pytest.approx(brush.fy(alpha, fz, c, mu), rel=1e-9, abs=1e-9)
    assert mz1 == pytest.approx(brush.mz(alpha, fz, c, mu, a), rel=1e-9, abs=1e-9)
    fx2, fy2, _ = brush.combined(lam, alpha, fz, c, 0.8 * c, mu, a)
    assert np.hypot(fx2, fy2) <= mu * fz * (1 + 1e-12)


def test_load_dependent_contact_length():
    tire = brush.BrushTire(cpx_n_per_m2=8e6, cpy_n_per_m2=6e6, a0_m=0.07, fz0_n=4000.0)
    assert tire.half_length(4000.0) == pytest.approx(0.07)
    assert tire.half_length(16000.0) == pytest.approx(0.14)
    # C = 2 cp a^2 grows linearly with the load
    assert tire.cy(8000.0) == pytest.approx(2 * tire.cy(4000.0))
    fx, fy, mz = tire.forces(-0.05, 0.03, 4000.0, 0.9)
    assert fx < 0 and fy < 0 and mz > 0


@pytest.mark.parametrize("kind", [K.KIND_FORCE, K.KIND_MOMENT])
def test_analytic_jacobian_matches_finite_differences(kind):
    s = np.linspace(-0.2, 0.25, 41)
    fz = np.full_like(s, 4500.0)
    a = np.full_like(s, 0.07)
    p = np.log([0.8, 70000.0])
    f = np.empty_like(s)
    j = np.empty((s.size, 2))
    K.model_and_jacobian(kind, s, fz, a, p, f, j)
    h = 1e-6
    for col in range(2):
        dp = np.zeros(2)
        dp[col] = h
        fp, fm = np.empty_like(s), np.empty_like(s)
        K.model_and_jacobian(kind, s, fz, a, p + dp, fp, np.empty_like(j))
        K.model_and_jacobian(kind, s, fz, a, p - dp, fm, np.empty_like(j))
        assert np.allclose(j[:, col], (fp - fm) / (2 * h), rtol=1e-5, atol=1e-6 * np.abs(f).max())


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: brush.fx(np.nan, 4000, 8e4, 0.9), "NaN"),
        (lambda: brush.fx(-0.1, 0.0, 8e4, 0.9), "fz must be > 0"),
        (lambda: brush.fx(-0.1, -5.0, 8e4, 0.9), "fz must be > 0"),
        (lambda: brush.fx(-1.5, 4000, 8e4, 0.9), "slip_ratio must be >= -1"),
        (lambda: brush.fy(0.1, 4000, -1.0, 0.9), "cy must be > 0"),
        (lambda: brush.fy(2.0, 4000, 8e4, 0.9), "slip_angle"),
        (lambda: brush.fy(np.zeros(3), np.ones(4) * 4000, 8e4, 0.9), "do not broadcast"),
        (lambda: brush.mz(0.1, 4000, 8e4, 0.9, 0.0), "a must be > 0"),
        (lambda: brush.fx(0.1, 4000, 8e4, 0.0), "mu must be > 0"),
    ],
)
def test_bad_input_raises_clear_error(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_locked_wheel_is_full_sliding():
    assert brush.fx(-1.0, 4000.0, 8e4, 0.9) == pytest.approx(-0.9 * 4000.0)
