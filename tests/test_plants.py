"""The plant population and the declared seeds (tuning 0-99, report 1000-1019)."""

from pathlib import Path

import numpy as np
import pytest

from tirenet.errors import InputError
from tirenet.seeds import REPORT_SEEDS, TUNING_SEEDS, USED_BEFORE, check_report_seeds, report_seeds
from tirenet.tire import SAMPLE_TIR_52, SAMPLE_TIR_61
from tirenet.tire.tables import load_tire
from tirenet.vehicle import VehicleParams
from tirenet.vehicle.plants import (
    HELD_OUT_TIRES,
    NOMINAL_PLANT,
    POPULATION_TIRES,
    RANGES,
    Plant,
    TirePlant,
    draw_plant,
    plant_for_seed,
)


def test_report_seeds_are_twenty_and_disjoint_from_every_seed_used_before():
    assert len(REPORT_SEEDS) == 20 and len(set(REPORT_SEEDS)) == 20
    assert not any(s in r for s in REPORT_SEEDS for r in USED_BEFORE)
    assert not set(REPORT_SEEDS) & set(TUNING_SEEDS)
    assert check_report_seeds(REPORT_SEEDS) == REPORT_SEEDS
    assert report_seeds(3) == REPORT_SEEDS[:3]


@pytest.mark.parametrize("bad", [0, 4, 10_099, 12_345, -1, 1.5, True])
def test_a_design_seed_is_refused_as_a_report_seed(bad):
    with pytest.raises(InputError):
        check_report_seeds([bad])


def test_plant_for_seed_is_deterministic_and_seeds_differ():
    a, b = plant_for_seed(1000), plant_for_seed(1000)
    assert a == b and hash(a) == hash(b)
    plants = {plant_for_seed(s) for s in REPORT_SEEDS}
    assert len(plants) == len(REPORT_SEEDS)


def test_population_never_drives_the_nominal_file_and_stays_in_its_ranges(shared_data):
    rng = np.random.default_rng(7)
    for _ in range(60):
        p = draw_plant(rng)
        assert not p.is_nominal
        assert Path(p.tire.tir_path) != Path(SAMPLE_TIR_61)
        assert p.tire.tir_path in POPULATION_TIRES
        for name, f in p.tire.scaling:
            lo, hi = RANGES[name]
            assert lo <= f <= hi
        assert RANGES["wear"][0] <= p.tire.wear <= RANGES["wear"][1]
        assert RANGES["mass"][0] <= p.mass_factor <= RANGES["mass"][1]
        assert RANGES["rolling_radius"][0] <= p.rolling_radius_factor <= RANGES["rolling_radius"][1]
        if not p.tire_model().has_pressure_terms:
            assert p.tire.pressure_offset_pa == 0.0


def test_held_out_tires_are_split(shared_data):
    rng = np.random.default_rng(3)
    train = {draw_plant(rng, tires="train").tire.tir_path for _ in range(80)}
    held = {draw_plant(rng, tires="held_out").tire.tir_path for _ in range(20)}
    assert train and not train & set(HELD_OUT_TIRES)
    assert held <= set(HELD_OUT_TIRES)
    with pytest.raises(InputError):
        draw_plant(rng, tires="some")


def test_plant_changes_the_car_and_tire_it_says_it_does(shared_data):
    nom = VehicleParams()
    p = Plant(TirePlant(str(SAMPLE_TIR_52), (("LKX", 1.2),), wear=0.9), mass_factor=1.1,
              cg_height_factor=0.9, brake_gain_factors=(1.1, 0.9), rolling_radius_factor=1.02)
    vp = p.vehicle_params(nom)
    assert vp.mass_kg == pytest.approx(1.1 * nom.mass_kg)
    assert vp.cg_height_m == pytest.approx(0.9 * nom.cg_height_m)
    assert vp.brakes.gain_front_nm_per_pa == pytest.approx(1.1 * nom.brakes.gain_front_nm_per_pa)
    assert vp.brakes.gain_rear_nm_per_pa == pytest.approx(0.9 * nom.brakes.gain_rear_nm_per_pa)
    assert vp.effective_radius_m == pytest.approx(1.02 * nom.rolling_radius_m(load_tire(None)))
    base = load_tire(SAMPLE_TIR_52)
    mf = p.tire_model()
    assert float(mf.peak_friction(4000.0)) == pytest.approx(0.9 * float(base.peak_friction(4000.0)), rel=1e-9)
    assert float(mf.slip_stiffness(4000.0)) == pytest.approx(1.2 * float(base.slip_stiffness(4000.0)), rel=1e-9)
    assert NOMINAL_PLANT.vehicle_params(nom).mass_kg == nom.mass_kg
    from tirenet.vehicle.two_track import PlanarParams
    planar = p.planar_params(PlanarParams())
    assert planar.yaw_inertia_kgm2 == pytest.approx(1.1 * PlanarParams().yaw_inertia_kgm2)


def test_inflation_pressure_moves_an_mf6_tire_and_is_refused_without_pressure_terms():
    mf = load_tire(None)
    p0 = mf.coefficients["INFLPRES"]
    hi = mf.with_inflation_pressure(p0 + 0.3e5)
    assert float(hi.slip_stiffness(4000.0)) != float(mf.slip_stiffness(4000.0))
    assert float(hi.slip_stiffness(4000.0)) == pytest.approx(
        float(mf.slip_stiffness(4000.0, pressure_pa=p0 + 0.3e5)), rel=1e-12)
    with pytest.raises(InputError):
        load_tire(SAMPLE_TIR_52).with_inflation_pressure(2.0e5)
    with pytest.raises(InputError):
        mf.with_inflation_pressure(-1.0)


def test_summarize_median_worst_and_interval():
    from tirenet.bench.stats import summarize
    x = np.array([1.0, 1.02, 1.04, 1.01, 1.2])
    s = summarize(x)
    assert s["median"] == pytest.approx(1.02) and s["worst"] == 1.2 and s["best"] == 1.0
    assert s["ci_lo"] <= s["median"] <= s["ci_hi"]
    assert summarize(x, worse="low")["worst"] == 1.0
    assert summarize(x) == summarize(x)
    one = summarize([0.5])
    assert one["ci_lo"] == one["ci_hi"] == 0.5
    with pytest.raises(InputError):
        summarize([np.nan])
