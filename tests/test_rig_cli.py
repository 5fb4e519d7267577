import json

import numpy as np
import pytest

from tirenet.sensing.cli import main
from tirenet.sensing.rigdata import read_rig, read_truth


@pytest.fixture(scope="module")
def simfile(tmp_path_factory):
    out = tmp_path_factory.mktemp("rig") / "sim.h5"
    rc = main(["rig", "simulate", "--surfaces", "wet_asphalt,gravel", "--speeds", "50",
               "--revolutions", "3", "--seed", "3", "--quiet", "--out", str(out)])
    assert rc == 0
    return out


def test_simulate_writes_valid_file(simfile):
    runs = read_rig(simfile)
    assert [r.meta.surface for r in runs] == ["wet_asphalt", "gravel"]
    assert runs[0].meta.speed_mps == pytest.approx(50 / 3.6)
    assert set(read_truth(simfile)) == {r.run_id for r in runs}


def test_info(simfile, capsys):
    assert main(["rig", "info", str(simfile), "--process"]) == 0
    out = capsys.readouterr().out
    assert "2 run(s)" in out and "gravel" in out and "accepted" in out and "valid" in out


def test_import_csv(tmp_path, capsys):
    fs = 25600.0
    t = np.arange(2048) / fs
    csv = tmp_path / "rec.csv"
    rows = np.column_stack([t, 1 + 0.1 * np.sin(t * 500), 0.1 * np.cos(t * 500)])
    np.savetxt(csv, rows, delimiter=",", header="t,AccZ,AccX", comments="")
    mapping = tmp_path / "map.json"
    mapping.write_text(json.dumps({"radial": "AccZ", "circumferential": "AccX", "time": "t",
                                   "scale": 9.80665}))
    out = tmp_path / "imp.h5"
    rc = main(["rig", "import", "--csv", str(csv), "--mapping", str(mapping), "--surface",
               "regular_asphalt", "--speed-kmh", "60", "--fz", "4000", "--pressure-bar", "2.3",
               "--out", str(out)])
    assert rc == 0
    (run,) = read_rig(out)
    assert run.fs_hz == pytest.approx(fs, rel=1e-6)
    assert run.radial[0] == pytest.approx(9.80665, rel=1e-5)


def test_bad_file_exit_code_2(tmp_path, capsys):
    bad = tmp_path / "bad.h5"
    bad.write_bytes(b"not hdf5 at all")
    assert main(["rig", "info", str(bad)]) == 2
    assert "error" in capsys.readouterr().err
    assert main(["rig", "info", str(tmp_path / "missing.h5")]) == 2
    assert main(["rig", "simulate", "--surfaces", "lava", "--out", str(tmp_path / "x.h5")]) == 2


def test_help_texts(capsys):
    for sub in ("simulate", "import", "info"):
        with pytest.raises(SystemExit) as e:
            main(["rig", sub, "--help"])
        assert e.value.code == 0
        assert "usage" in capsys.readouterr().out
