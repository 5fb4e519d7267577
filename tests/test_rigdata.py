import json

import h5py
import numpy as np
import pytest

from tirenet.sensing.rig import RunConditions, simulate_run
from tirenet.sensing.rigdata import (RigFormatError, import_csv, import_mdf, read_rig,
                                     read_truth, rig_info, write_rig)

META = dict(surface="wet_asphalt", speed_mps=16.7, fz_n=4000.0, pressure_pa=2.3e5)


@pytest.fixture(scope="module")
def sim():
    return simulate_run(RunConditions("wet_asphalt", 15.0), np.random.default_rng(0), n_rev=2,
                        run_id="r0")


@pytest.fixture
def rigfile(tmp_path, sim):
    run, truth = sim
    return write_rig(tmp_path / "rig.h5", [run], truths={"r0": truth})


def test_round_trip(rigfile, sim):
    run, truth = sim
    (back,) = read_rig(rigfile)
    assert np.array_equal(back.radial, run.radial) and back.radial.dtype == np.float32
    assert np.array_equal(back.circumferential, run.circumferential)
    assert back.fs_hz == run.fs_hz and back.meta == run.meta
    assert read_truth(rigfile)["r0"]["contact_length_m"] == truth.contact_length_m
    assert "wet_asphalt" in rig_info(rigfile)


def _corrupt(path, fn):
    with h5py.File(path, "a") as f:
        fn(f)


@pytest.mark.parametrize("fn,match", [
    (lambda f: f["runs/r0"].__delitem__("circumferential"), "circumferential.*missing channel"),
    (lambda f: f["runs/r0"].attrs.__delitem__("fs_hz"), "fs_hz.*missing sample rate"),
    (lambda f: f["runs/r0"].attrs.__setitem__("fs_hz", 100.0), "fs_hz.*below"),
    (lambda f: f["runs/r0/radial"].__setitem__(5, np.nan), "radial.*NaN"),
    (lambda f: f["runs/r0"].attrs.__setitem__("surface", "mud"), "surface.*unknown label 'mud'"),
    (lambda f: f.attrs.__setitem__("schema_version", 99), "schema_version"),
])
def test_validation_errors_name_the_problem(rigfile, fn, match):
    _corrupt(rigfile, fn)
    with pytest.raises(RigFormatError, match=match) as exc:
        read_rig(rigfile)
    assert str(rigfile) in str(exc.value)


def test_wrong_dtype(rigfile):
    def fn(f):
        d = f["runs/r0/radial"][()]
        del f["runs/r0/radial"]
        f["runs/r0"].create_dataset("radial", data=d.astype(np.float64))
    _corrupt(rigfile, fn)
    with pytest.raises(RigFormatError, match="run 'r0', field 'radial'.*float32"):
        read_rig(rigfile)


def test_csv_import(tmp_path):
    fs = 20000.0
    t = np.arange(400) / fs
    data = np.column_stack([t, np.sin(t * 100), np.cos(t * 100)])
    p = tmp_path / "x.csv"
    np.savetxt(p, data, delimiter=",", header="t,AccZ,AccX", comments="")
    mp = tmp_path / "map.json"
    mp.write_text(json.dumps({"radial": "AccZ", "circumferential": "AccX", "time": "t",
                              "scale": 9.80665}))
    run = import_csv(p, mp, **META)
    assert run.fs_hz == pytest.approx(fs)
    assert np.allclose(run.radial, 9.80665 * data[:, 1], atol=1e-5)
    with pytest.raises(ValueError, match="column 'AccY'"):
        import_csv(p, {"radial": "AccY", "circumferential": "AccX", "fs_hz": fs}, **META)
    with pytest.raises(RigFormatError, match="unknown label"):
        import_csv(p, mp, **{**META, "surface": "moon"})


def test_mdf4_import(tmp_path):
    from asammdf import MDF, Signal

    fs = 25600.0
    t = np.arange(1000) / fs
    mdf = MDF(version="4.10")
    mdf.append([Signal(np.sin(t * 500), t, name="acc_rad", unit="m/s^2"),
                Signal(np.cos(t * 500), t, name="acc_circ", unit="m/s^2")])
    p = tmp_path / "x.mf4"
    mdf.save(p, overwrite=True)
    mdf.close()
    run = import_mdf(p, {"radial": "acc_rad", "circumferential": "acc_circ"}, **META)
    assert run.fs_hz == pytest.approx(fs, rel=1e-6)
    assert np.allclose(run.circumferential, np.cos(t * 500), atol=1e-6)
    out = write_rig(tmp_path / "imp.h5", [run])
    assert read_rig(out)[0].meta.surface == "wet_asphalt"
    with pytest.raises(ValueError, match="channel 'nope'"):
        import_mdf(p, {"radial": "nope", "circumferential": "acc_circ"}, **META)
