"""The Magic Formula friction-scale estimator: kernels against MagicFormula and scipy,
mismatch (nominal tire != plant tire), identifiability and honesty, the API."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from tirenet.bench.table3 import Table3Config, make_sweep, score_utilization
from tirenet.estimation import EstimationInputError, MFEstimator, mf_init, mf_update
from tirenet.estimation import _mf_kernels as K
from tirenet.estimation.mf_estimator import mf_fit_scipy, pack_coefficients
from tirenet.tire import SAMPLE_TIR_52, SAMPLE_TIR_61, MagicFormula
from tirenet.tire.tables import load_tire

FZ = 5000.0


def _tires():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return {
            "mf61": load_tire(SAMPLE_TIR_61),
            "mf52": load_tire(SAMPLE_TIR_52),
            "mf61_amu": MagicFormula.from_tir(SAMPLE_TIR_61, a_mu=3.0),
        }


def test_coefficient_layout_matches_names():
    for i, name in enumerate(K.CF_NAMES):
        key = "C_" + ("R0" if name == "UNLOADED_RADIUS" else name)
        assert getattr(K, key) == i, name
    cf = pack_coefficients(load_tire(SAMPLE_TIR_61))
    assert cf.shape == (len(K.CF_NAMES),) and np.all(np.isfinite(cf))


@pytest.mark.parametrize("tname", ["mf61", "mf52", "mf61_amu"])
@pytest.mark.parametrize("mode", [K.MODE_FX, K.MODE_FY, K.MODE_MZ])
def test_kernel_model_and_jacobian_match_magic_formula(tname, mode):
    """Values to ~1e-14 of MagicFormula (an independent transcription of the same
    equations) with ``with_scaling``, Jacobians to finite differences of MagicFormula."""
    tire = _tires()[tname]
    cf = pack_coefficients(tire)
    slips = np.linspace(-0.3, 0.3, 37) if mode == K.MODE_FX else np.linspace(-0.25, 0.25, 37)
    buf = np.ones((K.N_ROWS, slips.size))
    for i, s in enumerate(slips):
        K.point_constants(cf, mode, s, FZ, buf[:, i])
    fric, stiff = ("LMUX", "LKX") if mode == K.MODE_FX else ("LMUY", "LKY")
    p3 = K.P3_TRAIL if mode == K.MODE_MZ else K.P3_SHIFT
    p = np.array([math.log(0.6), math.log(1.3), math.log(0.9) if p3 == K.P3_TRAIL else 0.004])

    def ref(q):
        if p3 == K.P3_SHIFT:
            t = tire.with_scaling(**{fric: math.exp(q[0]), stiff: math.exp(q[1])})
            f = t.pure_fx(slips + q[2], FZ) if mode == K.MODE_FX else t.pure_fy(slips + q[2], FZ)
            return f, None
        t = tire.with_scaling(LMUY=math.exp(q[0]), LKY=math.exp(q[1]), LTR=math.exp(q[2]))
        return t.pure_fy(slips, FZ), t.pure_mz(slips, FZ)

    out = np.zeros((2, 4))
    vals = np.zeros((2, slips.size, 4))
    ls0 = tire.coefficients[fric]
    for i in range(slips.size):
        K.model_point(buf, i, mode, p3, ls0, tire.a_mu, p, out)
        vals[:, i] = out
    f0, m0 = ref(p)
    scale = np.max(np.abs(f0))
    np.testing.assert_allclose(vals[0, :, 0], f0, rtol=0, atol=1e-12 * scale)
    if m0 is not None:
        np.testing.assert_allclose(vals[1, :, 0], m0, rtol=0, atol=1e-12 * np.max(np.abs(m0)))
    h = 1e-6
    for j in range(3):
        qp, qm = p.copy(), p.copy()
        qp[j] += h
        qm[j] -= h
        (fp, mp), (fm, mm) = ref(qp), ref(qm)
        if mode != K.MODE_MZ or j < 2:
            np.testing.assert_allclose(vals[0, :, 1 + j], (fp - fm) / (2 * h), rtol=0,
                                       atol=1e-6 * scale)
        if m0 is not None:
            np.testing.assert_allclose(vals[1, :, 1 + j], (mp - mm) / (2 * h), rtol=0,
                                       atol=1e-6 * np.max(np.abs(m0)))


def _window(tire, mode, slip, y, fz, yf=None, sigma_f=50.0, sigma_m=1.0):
    st = mf_init(tire, mode, window=slip.size, min_points=slip.size, sigma_force=sigma_f,
                 sigma_mz=sigma_m)
    for i in range(slip.size):
        mf_update(st, float(slip[i]), float(y[i]), fz, None if yf is None else float(yf[i]))
    return st


@pytest.mark.parametrize("mode", ["fx", "fy", "mz", "fy+mz"])
def test_kernel_lm_agrees_with_scipy_least_squares(mode):
    """The compiled bounded LM, iterated to convergence on one window, finds scipy's
    solution of the same weighted problem (model from MagicFormula, trf)."""
    model, plant = load_tire(SAMPLE_TIR_61), load_tire(SAMPLE_TIR_52)
    fz = plant.fnomin_n
    rng = np.random.default_rng(3)
    if mode == "fx":
        slip = -np.linspace(0.002, 0.12, 120)
        y = plant.pure_fx(slip, fz, lmux=0.8) + rng.normal(0, 50, slip.size)
        yf = None
    else:
        slip = np.linspace(0.002, 0.15, 120)
        fy = plant.pure_fy(slip, fz, lmuy=0.8) + rng.normal(0, 50, slip.size)
        mz = plant.pure_mz(slip, fz, lmuy=0.8) + rng.normal(0, 1.0, slip.size)
        y, yf = (fy, None) if mode == "fy" else (mz, fy if mode == "fy+mz" else None)
    st = _window(model, mode, slip, y, fz, yf)
    cfg = st.cfg
    ks = st.kstate
    ks[K.K_P:K.K_P + 3] = 0.0
    base = ks[K.K_BASE:K.K_BASE + K.N_SUMS]
    n = slip.size
    K.window_sums(st.buf, n, cfg.mode, cfg.n_params, cfg.p3, cfg.friction_scale0, cfg.a_mu,
                  ks[K.K_P:K.K_P + 3], base)
    K.lm_iterate(st.buf, n, cfg.mode, cfg.n_params, cfg.p3, cfg.friction_scale0, cfg.a_mu,
                 ks[K.K_P:K.K_P + 3], ks[K.K_LO:K.K_LO + 3], ks[K.K_HI:K.K_HI + 3], 500, 1e-12,
                 1e-3, base)
    p_ref, cost_ref = mf_fit_scipy(model, mode, slip, y, fz, yf, sigma_force=50.0,
                                   sigma_mz=1.0)
    npar = cfg.n_params
    # the kernels' cost uses the weights s^2, scipy's (s/max s)^2
    assert base[K.Q_COST] / np.max(np.abs(slip)) ** 2 == pytest.approx(cost_ref, rel=1e-6)
    np.testing.assert_allclose(ks[K.K_P:K.K_P + npar], p_ref, atol=2e-5)


def _stream(est, d, fz):
    mu = np.empty(d.slip.size)
    std = np.empty(d.slip.size)
    valid = np.zeros(d.slip.size, bool)
    for i, (s, y) in enumerate(zip(d.slip.tolist(), d.measured.tolist())):
        fy = float(d.aux_fy[i]) if est.mode == "fy+mz" else None
        e = est.update(s, y, fz, fy)
        mu[i], std[i], valid[i] = e.mu, e.mu_std, e.valid
    return mu, std, valid


@pytest.mark.parametrize("mode", ["fx", "fy"])
@pytest.mark.parametrize("level", [1.0, 0.3])
def test_mismatch_nominal_61_on_plant_52_has_bounded_bias(mode, level):
    """Nominal MF 6.1 tire, data from the MF 5.2 tire (other size, shape and shifts): the
    estimate settles within the +/-10 % band below 95 % utilisation and ends within 3 %
    of the plant's peak friction (tuning seed 0; measured: BENCHMARKS.md, "Table 3 under mismatch")."""
    model, plant = load_tire(SAMPLE_TIR_61), load_tire(SAMPLE_TIR_52)
    fz = plant.fnomin_n
    cfg = Table3Config()
    d = make_sweep(plant, mode, level, fz, np.random.default_rng(0), cfg)
    est = MFEstimator(mode, model, sigma_force=cfg.noise_force_frac * fz)
    mu, std, valid = _stream(est, d, fz)
    u = score_utilization(mu, valid, d.mu_true, d.utilization, 0.1)
    assert u is not None and u <= 0.95
    assert abs(mu[-1] / d.mu_true - 1.0) < 0.03
    assert valid[-1] and 0.0 < std[-1] < 0.05 * mu[-1]


def test_mismatch_is_worse_than_the_exact_model():
    """The same estimator on its own tire recovers the friction scaling exactly from
    noise-free data; on the other tire it is biased (the test can fail both ways)."""
    model, plant = load_tire(SAMPLE_TIR_61), load_tire(SAMPLE_TIR_52)
    alpha = np.linspace(0.0, 0.09, 150)
    fz = 5000.0
    own = MFEstimator("fy", model, window=150)
    for a, f in zip(alpha, model.pure_fy(alpha, fz, lmuy=0.5)):
        e = own.update(float(a), float(f), fz)
    assert e.valid and e.scale == pytest.approx(0.5, rel=1e-3)
    other = MFEstimator("fy", model, window=150)
    for a, f in zip(alpha[:90], plant.pure_fy(alpha[:90], fz, lmuy=0.5)):
        e2 = other.update(float(a), float(f), fz)
    mu_true = float(np.max(np.abs(plant.pure_fy(np.linspace(0, 0.4, 4001), fz, lmuy=0.5)))) / fz
    assert abs(e2.mu / mu_true - 1.0) > 1e-3   # not the truth: the shapes differ


def test_linear_data_give_large_sigma_and_no_valid_estimate():
    """Slip angles up to 0.3 deg: the curve is linear, the friction scaling is not
    determined. The covariance says so (relative spread far above the band) and the
    estimate never becomes valid."""
    model = load_tire(SAMPLE_TIR_61)
    fz = model.fnomin_n
    rng = np.random.default_rng(1)
    alpha = np.linspace(0.0, math.radians(0.3), 200)
    fy = model.pure_fy(alpha, fz, lmuy=0.8) + rng.normal(0, 0.01 * fz, alpha.size)
    est = MFEstimator("fy", model)
    rel = []
    for a, f in zip(alpha, fy):
        e = est.update(float(a), float(f), fz)
        assert not e.valid and e.mu_std == math.inf
        v = est.state.kstate[K.K_COV]
        rel.append(math.sqrt(v) if v >= 0 else math.inf)
    assert np.nanmin(rel[50:]) > 0.5   # var(log m): a relative spread above 50 %


def test_one_repeated_slip_is_not_identifiable():
    model = load_tire(SAMPLE_TIR_61)
    est = MFEstimator("fy", model)
    for _ in range(300):
        e = est.update(0.05, -4000.0, 5000.0)
        assert not e.valid and e.mu_std == math.inf
    assert est.state.res[K.S_DISTINCT] == 0.0


def test_fy_mz_joint_fit_on_its_own_tire_and_input_errors():
    model = load_tire(SAMPLE_TIR_61)
    fz = model.fnomin_n
    alpha = np.linspace(0.0, 0.06, 200)
    fy = model.pure_fy(alpha, fz, lmuy=0.6)
    mz = model.pure_mz(alpha, fz, lmuy=0.6)
    est = MFEstimator("fy+mz", model)
    for a, f, m in zip(alpha, fy, mz):
        e = est.update(float(a), float(m), fz, float(f))
    assert e.valid and e.scale == pytest.approx(0.6, rel=1e-3)
    assert e.nuisance == pytest.approx((1.0, 1.0), rel=1e-3)
    with pytest.raises(EstimationInputError, match="fy"):
        est.update(0.01, 1.0, fz)
    with pytest.raises(EstimationInputError, match="mode"):
        MFEstimator("brake")
    with pytest.raises(EstimationInputError, match="nuisance"):
        MFEstimator("mz", model, nuisance=("LKY", "LTR"))
    with pytest.raises(EstimationInputError, match="fz"):
        MFEstimator("fy").update(0.01, 1.0, -5.0)
    est.reset()
    assert not est.estimate.valid and est.estimate.n_points == 0


def test_mirrored_tire_keeps_the_sign_convention():
    """A mirrored nominal tire (side='left' of a right tire) fits its own mirrored data."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        tire = MagicFormula.from_tir(SAMPLE_TIR_61, side="left")
    if not tire.mirrored:
        tire = MagicFormula.from_tir(SAMPLE_TIR_61, side="right")
    assert tire.mirrored
    fz = 5000.0
    alpha = np.linspace(0.0, 0.12, 200)
    est = MFEstimator("fy", tire)
    for a, f in zip(alpha, tire.pure_fy(alpha, fz, lmuy=0.7)):
        e = est.update(float(a), float(f), fz)
    assert e.valid and e.scale == pytest.approx(0.7, rel=1e-3)

