"""Classifiers over real-world spread: the tire-size family, the 3-revolution decision,
the spread bench's held-out sets."""

import json

import numpy as np
import pytest

from tirenet.bench.classifier import training_ranges
from tirenet.bench.classifier_spread import SPREAD_SETS, check_spread_card, held_out_axes, rig_seed
from tirenet.checkpoint import SPREAD5_SURFACE_CNN, SPREAD_SURFACE_CNN
from tirenet.classify.dataset import SPREAD_TRAINING, DatasetSpec, simulate_runs
from tirenet.classify.decision import BlockDecider, block_decisions, combine_block
from tirenet.errors import InputError
from tirenet.sensing.rig import TIRES, RunConditions, simulate_run
from tirenet.sensing.tire_family import (HELD_OUT_SIZES, TIRE_FAMILY, TRAIN_SIZES, parse_size,
                                         tire_from_size)

# ---- tire family -----------------------------------------------------------------------


def test_reference_size_reproduces_the_shipped_rig_tire():
    fam, ref = tire_from_size("205/55R16"), TIRES["205/55R16"]
    assert fam.radius_m == pytest.approx(ref.radius_m, abs=1e-3)  # 0.31595 from the designation
    assert fam.section_height_m == pytest.approx(ref.section_height_m, abs=1e-3)
    for k in ("cz0_npm", "cx_n", "cy_npr"):
        assert getattr(fam, k) == pytest.approx(getattr(ref, k), rel=2e-3), k
    assert np.allclose(fam.belt_modes_hz, ref.belt_modes_hz, rtol=2e-3)
    assert ref.mode_pressure_share is None and ref.belt_modes_at(3e5) == ref.belt_modes_hz


def test_family_geometry_and_scalings_follow_the_designation():
    assert parse_size("225/45R17") == pytest.approx((0.225, 0.45, 17 * 0.0254))
    small, big = TIRE_FAMILY["175/65R14"], TIRE_FAMILY["245/40R19"]
    assert small.radius_m == pytest.approx(14 * 0.0254 / 2 + 0.175 * 0.65)
    assert big.cz0_npm > small.cz0_npm                  # ~ sqrt(W D)
    assert big.cx_n > small.cx_n                        # brush: ~ W a^2
    assert big.cavity_hz() < small.cavity_hz()          # larger cavity, lower mode
    lo, hi = (np.array(big.belt_modes_at(p)) for p in (1.6e5, 3.2e5))
    assert np.all(hi > lo)                              # ring model: stiffer when inflated
    assert np.allclose(big.belt_modes_at(big.nominal_pressure_pa), big.belt_modes_hz)
    # contact length from load and pressure
    assert big.contact_half_length(7000, 1.8e5) > big.contact_half_length(2500, 3.0e5)
    assert set(TRAIN_SIZES).isdisjoint(HELD_OUT_SIZES) and len(TRAIN_SIZES) >= 6


@pytest.mark.parametrize("bad", ["205/55-16", "20/55R16", "205/55R40", "P205/55R16"])
def test_bad_size_designations_are_refused(bad):
    with pytest.raises(InputError):
        parse_size(bad)


def test_noise_density_per_run_changes_only_the_noise():
    tire = TIRE_FAMILY["195/65R15"]
    c = dict(surface="smooth_asphalt", speed_mps=20.0, tire=tire)
    a, _ = simulate_run(RunConditions(**c), np.random.default_rng(1), n_rev=3)
    b, _ = simulate_run(RunConditions(**c, noise_density_mg=5.0), np.random.default_rng(1), n_rev=3)
    n, _ = simulate_run(RunConditions(**c, noise_density_mg=15.0), np.random.default_rng(1), n_rev=3)
    assert np.allclose(a.radial, b.radial, atol=1e-3)   # None = the rig's 5 mg/sqrt(Hz)
    d_small = np.std(b.radial - a.radial)
    d_big = np.std(n.radial - a.radial)
    assert d_big > 10 * max(d_small, 1e-6)


def test_spread_spec_draws_every_training_size_and_records_it():
    spec = DatasetSpec(classes=("wet_asphalt",), runs_per_class=30, n_rev=3, seed=4, **SPREAD_TRAINING)
    runs, _ = simulate_runs(spec)
    assert {r.meta.tire_id for r in runs} == set(TRAIN_SIZES)
    sp = np.array([r.meta.speed_mps * 3.6 for r in runs])
    assert sp.min() >= 20 and sp.max() <= 140
    with pytest.raises(InputError):
        DatasetSpec(tires=("999/99R99",))
    with pytest.raises(InputError):
        DatasetSpec(noise_mg=(10.0, 5.0))

# ---- decision per 3 revolutions --------------------------------------------------------


def test_block_decision_is_causal_and_matches_the_stream():
    rng = np.random.default_rng(0)
    p = rng.dirichlet(np.ones(4), size=11)
    rid = np.array(["a"] * 7 + ["b"] * 4, dtype=object)
    dec, last = block_decisions(p, rid, 3)
    assert list(last) == [2, 5, 9]                       # 7 -> 2 blocks, 4 -> 1 block
    d = BlockDecider(3)
    stream = [d.update(p[i]) for i in range(6)]
    assert stream[0] is None and stream[1] is None
    assert np.allclose(stream[2], dec[0]) and np.allclose(stream[5], dec[1])
    # the product rule: one wrong revolution is outvoted by two right ones, a confident one is not
    assert combine_block(np.array([[0.6, 0.4], [0.3, 0.7], [0.3, 0.7]])).argmax() == 1
    q = np.array([[0.9, 0.1], [0.4, 0.6], [0.3, 0.7]])
    assert combine_block(q).argmax() == 0   # 0.108 against 0.042
    assert np.isclose(combine_block(q).sum(), 1.0)
    # causal: changing a later revolution never changes an earlier decision
    p2 = p.copy()
    p2[5] = p2[5][::-1]
    dec2, _ = block_decisions(p2, rid, 3)
    assert np.allclose(dec2[0], dec[0]) and not np.allclose(dec2[1], dec[1])

# ---- held-out sets of the spread bench -------------------------------------------------


def _intended_axis(name: str) -> str:
    return {"size": "tire", "140-160": "speed_kmh"}.get(name.split()[0], "pressure_bar")


@pytest.mark.parametrize("ckpt", [SPREAD_SURFACE_CNN, SPREAD5_SURFACE_CNN], ids=lambda p: p.name)
def test_held_out_sets_are_disjoint_from_the_shipped_cards_training_ranges(ckpt):
    card = json.loads((ckpt / "card.json").read_text())
    ranges = training_ranges(card)
    assert ranges is not None and set(ranges["tires"]) == set(TRAIN_SIZES)
    for name, kw in SPREAD_SETS.items():
        axes = held_out_axes(kw, ranges)
        if name == "train-like":
            assert axes == []
        else:  # out on its own axis, inside on the others
            assert axes == [_intended_axis(name)], name
    check_spread_card(card)
    spec = card["data"]["spec"]
    assert spec["tires"] == list(TRAIN_SIZES) and spec["noise_mg"] == [5.0, 10.0]


def test_a_card_trained_on_a_held_out_condition_is_caught():
    ranges = {"speed_kmh": [20.0, 140.0], "fz_n": [2500.0, 7000.0], "pressure_bar": [1.8, 3.0],
              "tires": list(TRAIN_SIZES)}
    # touching at an end point counts as outside (the card's ranges are rounded)
    assert held_out_axes(SPREAD_SETS["3.0-3.2 bar"], ranges) == ["pressure_bar"]
    assert held_out_axes(SPREAD_SETS["140-160 km/h"], ranges) == ["speed_kmh"]
    ranges2 = {**ranges, "pressure_bar": [1.7, 3.05], "speed_kmh": [20.0, 141.0]}
    assert held_out_axes(SPREAD_SETS["3.0-3.2 bar"], ranges2) == []
    assert held_out_axes(SPREAD_SETS["1.6-1.8 bar"], ranges2) == []
    assert held_out_axes(SPREAD_SETS["140-160 km/h"], ranges2) == []
    wider = {**ranges, "tires": list(TRAIN_SIZES) + ["185/60R14"]}
    assert held_out_axes(SPREAD_SETS["size 185/60R14"], wider) == []
    with pytest.raises(InputError, match="not held out"):
        check_spread_card({"name": "x", "data": {"ranges": wider}})
    assert held_out_axes(SPREAD_SETS["1.6-1.8 bar"], None) is None


def test_rig_seeds_come_from_the_report_seed():
    a = {rig_seed(s, j, k) for s in (1000, 1001) for j in range(6) for k in (0, 1)}
    assert len(a) == 24                                  # one seed per (report seed, set, slip)
    from tirenet.seeds import TUNING_SEEDS

    assert not a & set(TUNING_SEEDS)                     # never a training data seed (0-99)


def test_default_rig_stream_is_pinned():
    """The rig's default stream is pinned: the signals of a small default-spec dataset hash
    to a recorded value. Recorded on main before the spread work (fbfb540,
    8adec4b75afce197...); re-recorded once, by the structure refactor's one deliberate change (the rig's
    gravity term 9.80665 -> the physics G_MPS2 = 9.81; nothing else in the stream changed).
    Re-recording it means the simulated training data of the shipped CNN checkpoints changed:
    retrain the four from the commands on their cards (their cards record the data's sha256)."""
    import hashlib

    from tirenet.classify.dataset import DatasetSpec, simulate_runs

    spec = DatasetSpec(classes=("smooth_asphalt", "packed_snow", "ice"), runs_per_class=2, n_rev=3, seed=7)
    runs, _ = simulate_runs(spec)
    h = hashlib.sha256()
    for r in runs:
        for k, v in sorted(vars(r).items()):
            if isinstance(v, np.ndarray):
                h.update(k.encode())
                h.update(np.ascontiguousarray(v).tobytes())
            elif isinstance(v, (int, float, str)):
                h.update(f"{k}={v!r}".encode())
    assert h.hexdigest() == "7e5bec6087701c32d3a120c0d3d6aaa9bcdf07a6ef26de85e8a5b59a46ee417b"
