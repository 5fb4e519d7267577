"""Fusion of classifier probabilities and model-based estimates."""

import math

import numpy as np
import pytest

from tirenet.estimation import Estimate
from tirenet.estimation.fusion import FrictionFusion, FusionParams, class_friction_map
from tirenet.tire import SAMPLE_TIR_61, MagicFormula, get_surface

CLASSES = ["dry_asphalt", "wet_asphalt", "gravel", "packed_snow"]


def onehot(name, conf=0.9):
    p = np.full(len(CLASSES), (1 - conf) / (len(CLASSES) - 1))
    p[CLASSES.index(name)] = conf
    return p


def test_free_rolling_follows_the_classifier():
    f = FrictionFusion(CLASSES)
    for i in range(30):
        out = f.update(0.07 * i, class_proba=onehot("wet_asphalt"), slip_ratio=0.002)
    assert out.dominant == "classifier" and out.surface == "wet_asphalt"
    assert out.mu == pytest.approx(get_surface("wet_asphalt").mu_peak, abs=0.03)
    assert out.sigma < 0.15


def test_saturated_force_follows_the_estimator_and_gates_the_classifier():
    f = FrictionFusion(CLASSES)
    for i in range(30):  # free rolling: classifier says dry
        f.update(0.07 * i, class_proba=onehot("dry_asphalt"))
    t0 = 30 * 0.07
    # hard braking: the classifier (spoilt by stick-slip) now says gravel, the LM says 0.62
    for i in range(30):
        est = Estimate(0.62, 0.01, True, True, 1e5, 50.0, 200, 0.98)  # at the peak
        out = f.update(t0 + 0.01 * i, class_proba=onehot("gravel"), slip_ratio=-0.12,
                       estimates={"fx": est})
    assert out.dominant == "fx"
    assert out.mu == pytest.approx(0.62, abs=0.02)
    assert out.surface == "dry_asphalt"  # gated: the high-slip revolutions were ignored


def test_step_change_is_followed_and_stale_estimates_are_dropped():
    """dry with an LM estimate, then packed snow under free rolling: no lock on 1.0."""
    f = FrictionFusion(CLASSES)
    t = 0.0
    for _ in range(50):
        t += 0.05
        f.update(t, class_proba=onehot("dry_asphalt"), estimates={"fx": (1.0, 0.02)})
    t_change = t
    held = Estimate(1.0, 0.02, True, False, 1e5, 1.0, 200)  # the LM holds its old value
    history = []
    for _ in range(60):
        t += 0.07  # one revolution at ~100 km/h
        history.append((t, f.update(t, class_proba=onehot("packed_snow"), estimates={"fx": held})))
    mu_snow = get_surface("packed_snow").mu_peak
    settled = [tt for tt, o in history if abs(o.mu / mu_snow - 1) <= 0.1]
    assert settled, "never reached the snow friction"
    assert settled[0] - t_change <= 1.0
    assert all(abs(o.mu / mu_snow - 1) <= 0.1 for tt, o in history if tt >= settled[0])
    assert "fx" not in history[-1][1].weights


def test_missing_sources():
    f = FrictionFusion(CLASSES)
    out = f.update(0.0)  # nothing at all: the prior
    assert out.dominant == "prior" and out.surface is None
    assert out.mu == pytest.approx(FusionParams().prior_mu)
    out = f.update(0.1, estimates={"fy": (0.5, 0.02)})  # no classifier
    assert out.dominant == "fy" and out.mu < 0.6
    g = FrictionFusion(CLASSES)
    out = g.update(0.1, class_proba=onehot("gravel"))  # no force data
    assert out.dominant == "classifier"


def test_held_estimate_loses_weight_with_age():
    f = FrictionFusion(CLASSES)
    f.update(0.0, class_proba=onehot("dry_asphalt"), estimates={"fx": (0.9, 0.02)})
    w0 = f.update(0.01).weights["fx"]
    w1 = f.update(2.0).weights["fx"]
    assert w1 < 0.5 * w0


def test_class_map_scaled_to_the_tire():
    mf = MagicFormula.from_tir(SAMPLE_TIR_61)
    mean, var = class_friction_map(["dry_asphalt", "packed_snow"], tire=mf)
    mu_x = float(mf.peak_friction(mf.fnomin_n, direction="x"))
    assert mean[0] == pytest.approx(mu_x)
    assert mean[1] == pytest.approx(get_surface("packed_snow").mf_mu_scale * mu_x)
    assert np.all(var > 0)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(class_proba=[0.5, 0.5, math.nan, 0.0]), "finite"),
        (dict(class_proba=[0.5, 0.2, 0.1, 0.1]), "sum to 1"),
        (dict(class_proba=[0.5, 0.5]), "4 values"),
        (dict(class_proba=[1.2, -0.2, 0.0, 0.0]), ">= 0"),
        (dict(estimates={"torque": (0.5, 0.1)}), "unknown estimate source"),
        (dict(estimates={"fx": (math.nan, 0.1)}), "bad estimate"),
        (dict(slip_ratio=math.inf), "finite"),
    ],
)
def test_bad_values_raise(kwargs, match):
    f = FrictionFusion(CLASSES)
    with pytest.raises(ValueError, match=match):
        f.update(0.1, **kwargs)


def test_time_must_not_go_back():
    f = FrictionFusion(CLASSES)
    f.update(1.0)
    with pytest.raises(ValueError, match="non-decreasing"):
        f.update(0.5)


def test_default_classifier_classes_include_winter_surfaces():
    """The shipped classifier's class list (snow and ice included) maps to friction."""
    from tirenet.classify.dataset import DEFAULT_CLASSES

    mean, var = class_friction_map(DEFAULT_CLASSES, tire=MagicFormula.from_tir(SAMPLE_TIR_61))
    mu = dict(zip(DEFAULT_CLASSES, mean))
    assert mu["ice"] < mu["packed_snow"] < mu["wet_asphalt"] < mu["regular_asphalt"]
    assert np.all(var > 0)
    f = FrictionFusion(DEFAULT_CLASSES)
    p = np.full(len(DEFAULT_CLASSES), 0.02)
    p[list(DEFAULT_CLASSES).index("ice")] = 1 - 0.02 * (len(DEFAULT_CLASSES) - 1)
    for i in range(30):
        out = f.update(0.07 * i, class_proba=p, slip_ratio=0.002)
    assert out.surface == "ice"
    assert out.mu == pytest.approx(get_surface("ice").mu_peak, abs=0.05)


# ---- the drive-cycle bench (tirenet bench fusion) ---------------------------------------
def test_cycle_config_rejects_unknown_force_source():
    from tirenet.bench.fusion import CycleConfig

    with pytest.raises(ValueError, match="force_source"):
        CycleConfig(force_source="simulator")


def test_observer_streams_come_from_the_estimator_and_track_the_truth():
    """The fusion inputs are observer outputs on sensor readings."""
    from tirenet.bench.fusion import CycleConfig, _observer_streams

    cfg = CycleConfig(route=("regular_asphalt", "wet_asphalt"), segment_s=8.0)
    t = np.arange(1600) * 0.01
    seg = np.minimum((t // cfg.segment_s).astype(int), 1)
    st = _observer_streams(cfg, np.random.default_rng(0), t, seg, np.array([1.1, 0.8]))
    for k in ("sr", "sa", "fx", "fy", "fz"):
        assert np.all(np.isfinite(st[k + "_m"]))
        assert not np.array_equal(st[k + "_m"], st[k])          # estimates, not the truth
    fz = st["fz"]
    assert np.sqrt(np.mean(((st["fx_m"] - st["fx"]) / fz) ** 2)) < 0.05
    assert np.sqrt(np.mean(((st["fy_m"] - st["fy"]) / fz) ** 2)) < 0.06
    assert np.sqrt(np.mean((st["sr_m"] - st["sr"]) ** 2)) < 0.01
    assert np.sqrt(np.mean((st["fz_m"] - fz) ** 2)) < 0.03 * np.mean(fz)
    # the cycle excites the tire: hard braking past 50 % and cornering to ~90 % of the peak
    assert np.min(st["fx"] / fz) < -0.5 and np.max(np.abs(st["fy"] / fz)) > 0.6


def test_fusion_bench_smoke_uses_the_card_classes():
    from pathlib import Path

    from tirenet.bench.fusion import CycleConfig, run_fusion_bench
    from tirenet.checkpoint import DEFAULT_SURFACE_CNN as DEFAULT_CNN
    from tirenet.classify.onnx_cnn import OnnxSurfaceClassifier

    if not Path(DEFAULT_CNN).is_dir():
        pytest.skip("no shipped CNN checkpoint")
    classes = OnnxSurfaceClassifier(DEFAULT_CNN).classes
    cfg = CycleConfig(route=("regular_asphalt", "gravel"), segment_s=4.0)
    res = run_fusion_bench(DEFAULT_CNN, cfg)
    assert res["classes"] == classes
    assert set(res["scores"]) == {"fx", "fy", "classifier", "fused"}   # no Mz observer
    assert 0.0 <= res["scores"]["fused"]["within_frac"] <= 1.0
    assert res["revolutions"] > 0


def test_observer_cycle_stops_loudly_when_its_driver_spins_the_car():
    """10 s segments make the first bend too abrupt: a clear error, not a silent spin."""
    from tirenet.bench.fusion import CycleConfig, _observer_streams

    cfg = CycleConfig(route=("regular_asphalt", "wet_asphalt"), segment_s=10.0)
    t = np.arange(1300) * 0.01
    seg = np.minimum((t // cfg.segment_s).astype(int), 1)
    from tirenet.errors import ConfigError

    with pytest.raises(ConfigError, match="spun the car.*speed_kmh = 80"):
        _observer_streams(cfg, np.random.default_rng(0), t, seg, np.array([1.14, 0.8]))


# ---- the observers' speed for the DSP, plants, the truth firewall -------------------------

def test_fusion_bench_firewall_plant_and_observer_speed_for_the_dsp(monkeypatch):
    """On a population plant the cycle runs with the truth strict (no
    read outside scoring), the truth is the plant tire's, and the signal processing is
    given the observers' speed (offset here by 1 m/s to see it), not the true one."""
    from pathlib import Path

    import tirenet.bench.fusion as fusion
    from tirenet.checkpoint import DEFAULT_SURFACE_CNN
    from tirenet.classify.onnx_cnn import OnnxSurfaceClassifier
    from tirenet.truth import reads_outside_scoring
    from tirenet.vehicle.plants import plant_for_seed

    if not Path(DEFAULT_SURFACE_CNN).is_dir():
        pytest.skip("no shipped CNN checkpoint")
    streams, speeds = {}, []
    orig_streams = fusion._observer_streams

    def offset_streams(*a, **kw):
        st = orig_streams(*a, **kw)
        st["v_m"] = st["v"] + 1.0
        streams.update(st)
        return st

    orig_inputs = OnnxSurfaceClassifier.inputs_from_run

    def spy(self, *a, speed_mps, **kw):
        speeds.append(speed_mps)
        return orig_inputs(self, *a, speed_mps=speed_mps, **kw)

    monkeypatch.setattr(fusion, "_observer_streams", offset_streams)
    monkeypatch.setattr(OnnxSurfaceClassifier, "inputs_from_run", spy)
    reads_outside_scoring()
    p = plant_for_seed(1002)
    cfg = fusion.CycleConfig(route=("regular_asphalt",), segment_s=20.0, seed=1002)
    res = fusion.run_fusion_bench(DEFAULT_SURFACE_CNN, cfg, plant=p)
    assert reads_outside_scoring() == []
    assert res["plant"]["label"] == "population seed 1002"
    v_true = float(np.median(streams["v"]))
    assert np.median(speeds) == pytest.approx(v_true + 1.0, abs=0.3)
    # the truth is the plant tire's peak, not the nominal tire's
    from tirenet.tire.magic_formula import MagicFormula
    from tirenet.tire.surfaces import get_surface
    from tirenet.vehicle.two_track import PlanarParams
    fz = float(PlanarParams().static_wheel_loads_n[0])
    k = np.linspace(0, 0.5, 5001)
    mu_nom = float(np.max(np.abs(MagicFormula.from_tir(cfg.tir_path).pure_fx(
        -k, fz, mu_scale=get_surface("regular_asphalt").mf_mu_scale)))) / fz
    assert abs(res["mu_true_segments"][0] - mu_nom) > 0.01


# ---- the class map as a prior, change detection on the class friction ---------------------

def test_class_map_extra_spread_is_added_in_quadrature():
    mean0, var0 = class_friction_map(CLASSES)
    mean, var = class_friction_map(CLASSES, extra_rel_std=0.14)
    assert np.array_equal(mean, mean0)
    assert np.allclose(var, var0 + (0.14 * mean0) ** 2)
    with pytest.raises(ValueError, match="extra_rel_std"):
        class_friction_map(CLASSES, extra_rel_std=-0.1)


def _held_then_change(params):
    """An fx estimate on dry (0.8, 20 % under the class friction), held; then the
    classifier hears wet asphalt. Returns the output before and after the change."""
    f = FrictionFusion(CLASSES, params=params)
    t = 0.0
    for _ in range(40):
        t += 0.07
        f.update(t, class_proba=onehot("dry_asphalt"), slip_ratio=0.001)
    for _ in range(20):
        t += 0.01
        f.update(t, slip_ratio=-0.1, estimates={"fx": (0.8, 0.03)})
    before = f.update(t + 0.5, class_proba=onehot("dry_asphalt"), slip_ratio=0.001)
    t += 0.5
    for _ in range(15):
        t += 0.07
        after = f.update(t, class_proba=onehot("wet_asphalt"), slip_ratio=0.001)
    return before, after


def test_change_detection_on_the_class_friction_drops_a_held_estimate():
    p = FusionParams(drift_rate=1e-4, change_rel=0.15)
    before, after = _held_then_change(p)
    assert before.dominant == "fx" and before.mu == pytest.approx(0.8, abs=0.03)
    assert "fx" not in after.weights          # the surface changed: the held value is gone
    assert after.mu == pytest.approx(get_surface("wet_asphalt").mu_peak, abs=0.05)
    # off (the default): the held value survives the same change (0.8 is within 3 sigma of wet)
    _, kept = _held_then_change(FusionParams(drift_rate=1e-4))
    assert "fx" in kept.weights


def test_sigma_scale_scales_the_output_sigma():
    a = FrictionFusion(CLASSES).update(0.1, class_proba=onehot("gravel"))
    b = FrictionFusion(CLASSES, params=FusionParams(sigma_scale=2.0)).update(0.1, class_proba=onehot("gravel"))
    assert b.mu == a.mu and b.sigma == pytest.approx(2 * a.sigma)
    with pytest.raises(ValueError, match="change_rel"):
        FusionParams(change_rel=0.0)
