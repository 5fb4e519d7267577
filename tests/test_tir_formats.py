"""PAC2002 / MF 5.0 files, tolerant-but-strict reading, plausibility checks, tokenizer.

The public files of ``../shared/data/tir-wild/`` (the ``shared_data`` fixture) are read
from there, never copied into the project.
"""

from __future__ import annotations

import math
import re
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tirenet.tire.magic_formula import (
    PEAK_FRICTION_RANGE,
    MagicFormula,
    TirDefaultWarning,
    TirPlausibilityWarning,
    check_plausibility,
)
from tirenet.tire.tir import (
    SAMPLE_TIR_52,
    SAMPLE_TIR_61,
    TirFormatError,
    TirWarning,
    read_tir,
)

#: Files of tir-wild that are refused, and the words their message must contain.
REFUSED = {
    "BrianN92__Pacejka-tire-model__example.tir": "UNLOADED_RADIUS",       # empty [DIMENSION]
    "DannyHsuC10__Tire-Modeling-and-Parameter-Fitting__TIR_template.tir": "PKY2 = 0",
    "jcmadsen__PacTire_Matlab__235_60_R16.tir": "MATLAB",
}
#: Files whose slip stiffness Kxk changes sign below 1.5 FZMAX, and the load [N] where it
#: does (Kxk = Fz*(PKX1 + PKX2*dfz)*exp(PKX3*dfz), the files' own coefficients; Chrono's
#: ChPac02Tire has the same Kx). Their usable load range is capped there (``max_load_n``);
#: the only finding is that one. Generic, HMMWV and Polaris change sign inside FZMIN..FZMAX,
#: CityBus between FZMAX and 1.5 FZMAX.
KXK_SIGN_CHANGE = {
    "projectchrono__chrono__Generic_Pac02Tire.tir": 51086.0,
    "projectchrono__chrono__HMMWV_Pac02Tire.tir": 51086.0,
    "projectchrono__chrono__Polaris_Pac02Tire.tir": 8545.0,
    "projectchrono__chrono__CityBus_Pac02Tire.tir": 87942.0,
}
#: Files with a combined-slip Fx of the wrong sign at large slip angles (RCX1 = 1.2568,
#: 1.1288: the weighting function Gxa = cos(RCX1*atan(...)) turns negative), and the smallest
#: |slip angle| [rad] on the test grid where it happens. Asserted, not skipped.
COMBINED_FX_FLIP = {
    "jcmadsen__PacTire_Matlab__pac2002_235_60R16.tir": 0.47,
    "projectchrono__chrono__HMMWV_pacejka.tir": 0.47,
    "projectchrono__chrono__pactest.tir": 0.47,
    "projectchrono__chrono__mf_185_80R14.tir": 1.04,
}
#: Sign checks of combined slip hold where the other slip is moderate [rad, -]: beyond,
#: Fx of the files above flips (COMBINED_FX_FLIP), and Fy at large slip ratios is
#: dominated by the slip-ratio-induced side force SVyk (also in the MF 5.2 sample).
COMBINED_ALPHA_MAX = 0.4
COMBINED_KAPPA_MAX = 0.1
#: Within about 1 % below a Kxk sign change, Kxk is near 0 and |Fx| stays small over the
#: declared slip range (peak mu_x over it < 0.3 from 0.992 of the cap for HMMWV): the
#: peak-friction check stops at this fraction of max_load_n.
NEAR_CAP = 0.98
EXPECTED_VERSIONS = {"PAC2002": 11, "5.0": 4, "6.2": 1}
#: Hang guard of the tokenizer tests [s] (the benchmark measures the real figure).
HANG_GUARD_S = 2.0


def wild_files(shared_data: Path) -> list[Path]:
    files = sorted((shared_data / "tir-wild").glob("*.tir"))
    assert len(files) == 19, "tir-wild should hold 19 .tir files (see its SOURCES.md)"
    return files


def load_quietly(path: Path) -> tuple[MagicFormula, list[warnings.WarningMessage]]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        mf = MagicFormula.from_tir(path)
    return mf, caught


# ---- every public file --------------------------------------------------------------------

def test_every_wild_file_loads_plausibly_or_is_refused_clearly(shared_data: Path) -> None:
    versions: dict[str, int] = {}
    for path in wild_files(shared_data):
        with warnings.catch_warnings():
            warnings.simplefilter("error", RuntimeWarning)   # no bare numpy warning
            if path.name in REFUSED:
                with pytest.raises(TirFormatError) as info:
                    MagicFormula.from_tir(path)
                assert str(path) in str(info.value)
                assert REFUSED[path.name] in str(info.value), str(info.value)
                continue
            mf, caught = load_quietly(path)
        versions[mf.version] = versions.get(mf.version, 0) + 1
        plaus = {f.rule for f in mf.findings}
        flip = KXK_SIGN_CHANGE.get(path.name)
        assert plaus == ({"slip_stiffness_sign"} if flip else set()), (path.name, mf.findings)
        assert all(issubclass(w.category, TirWarning | TirDefaultWarning
                              | TirPlausibilityWarning | UserWarning) for w in caught)
        assert not any(issubclass(w.category, RuntimeWarning) for w in caught)
        if flip:
            check_capped_load_range(mf, path, flip)
        else:
            assert mf.kxk_sign_change_n is None
            assert mf.max_load_n == pytest.approx(1.5 * mf.valid_ranges["fz"][1])
        check_curves(mf, path.name)
    assert versions == EXPECTED_VERSIONS


def check_capped_load_range(mf: MagicFormula, path: Path, flip: float) -> None:
    """The finding names the load; loads above it are refused naming file, load, reason;
    below it braking Fx is negative, and above it (unguarded) it would be positive."""
    assert mf.kxk_sign_change_n == pytest.approx(flip, abs=1.0)
    assert mf.max_load_n == mf.kxk_sign_change_n
    (finding,) = mf.findings
    assert f"changes sign at Fz = {flip:.0f} N" in finding.message
    assert f"loads above {flip:.0f} N are refused" in finding.message
    fzmax = mf.valid_ranges["fz"][1]
    assert ("inside the declared load range" in finding.message) == (flip < fzmax)
    assert mf.slip_stiffness(mf.max_load_n) > 0
    # at the cap itself Kxk is 0 and Fx is only the file's offset SVx (+0.8 N for CityBus)
    fz_ok = np.linspace(mf.fnomin_n, NEAR_CAP * mf.max_load_n, 40)
    assert np.all(mf.forces(-0.1, 0.0, fz_ok).fx < 0)
    above = min(1.02 * flip, 1.5 * fzmax)
    with pytest.raises(ValueError) as info:
        mf.forces(-0.1, 0.0, above)
    msg = str(info.value)
    assert str(path) in msg and f"{mf.max_load_n:g} N" in msg and "slip stiffness Kxk" in msg
    # what the cap prevents: the file's own Kx (Chrono's formula) is negative there
    c = mf.coefficients
    fz0 = c["LFZO"] * c["FNOMIN"]
    for fz_, sign in ((0.99 * flip, 1.0), (1.01 * flip, -1.0)):
        dfz = (fz_ - fz0) / fz0
        kx = fz_ * (c["PKX1"] + c["PKX2"] * dfz) * math.exp(c["PKX3"] * dfz)
        assert math.copysign(1.0, kx) == sign


def check_curves(mf: MagicFormula, name: str) -> None:
    """Finite curves over the declared ranges (camber included, pure and combined slip, loads
    up to min(FZMAX, max_load_n)); the signs of pure Fx and of the slip-angle part of pure Fy
    at every camber; a peak friction in 0.3..2.5 at every load and camber, pure and combined;
    the signs of combined Fx and Fy where the other slip is moderate; and the known flips of
    combined Fx (COMBINED_FX_FLIP) beyond."""
    r = mf.valid_ranges
    kap = np.linspace(*(r["kappa"] or (-1.0, 1.0)), 81)
    lim = 0.5 * math.pi - 0.01
    alo, ahi = r["alpha"] or (-0.3, 0.3)
    alp = np.linspace(max(alo, -lim), min(ahi, lim), 61)
    gam = np.linspace(*(r["gamma"] or (0.0, 0.0)), 5)
    assert r["gamma"] is None or gam[0] < 0 < gam[-1]
    flo, fhi = r["fz"] or (0.25 * mf.fnomin_n, 2 * mf.fnomin_n)
    fhi = min(fhi, mf.max_load_n)
    if mf.kxk_sign_change_n is not None:
        fhi = min(fhi, NEAR_CAP * mf.max_load_n)
    fz = np.linspace(max(flo, 0.05 * mf.fnomin_n), fhi, 6)
    k, a, f, g = np.meshgrid(kap, alp, fz, gam, indexing="ij")
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        comb = mf.forces(k, a, f, camber=g)
        comb_a0 = mf.forces(k, 0.0 * a, f, camber=g)
        pure_fx = mf.pure_fx(kap[:, None, None], fz[None, :, None], camber=gam[None, None, :])
        pure_fy = mf.pure_fy(alp[:, None, None], fz[None, :, None], camber=gam[None, None, :])
        fy_a0 = mf.pure_fy(0.0, fz[:, None], camber=gam[None, :])
    for v in (comb.fx, comb.fy, comb.mz, pure_fx, pure_fy):
        assert np.all(np.isfinite(v))
    # pure slip, every load and camber
    big_k = np.abs(kap) >= 0.05
    assert np.all(np.sign(pure_fx[big_k]) == np.sign(kap[big_k, None, None])), name
    big_a = np.abs(alp) >= 0.05
    # camber thrust may outweigh a small slip angle (Polaris, Sedan at 15 deg): the part
    # of Fy due to the slip angle opposes it
    assert np.all(np.sign(pure_fy[big_a] - fy_a0) == -np.sign(alp[big_a, None, None])), name
    for curve in (pure_fx, pure_fy):
        mu_peak = np.max(np.abs(curve), axis=0) / fz[:, None]
        assert np.all((mu_peak >= 0.3) & (mu_peak <= 2.5)), (name, mu_peak)
    mu_comb = np.max(np.hypot(comb.fx, comb.fy), axis=(0, 1)) / fz[:, None]
    assert np.all((mu_comb >= 0.3) & (mu_comb <= 2.5)), (name, mu_comb)
    # combined slip
    kx = (np.abs(k) >= 0.05) & (np.abs(a) <= COMBINED_ALPHA_MAX)
    assert np.all(np.sign(comb.fx[kx]) == np.sign(k[kx])), name
    ay = (np.abs(a) >= 0.05) & (np.abs(k) <= COMBINED_KAPPA_MAX)
    assert np.all(np.sign(comb.fy[ay] - comb_a0.fy[ay]) == -np.sign(a[ay])), name
    wrong_fx = (np.abs(k) >= 0.05) & (np.sign(comb.fx) != np.sign(k))
    if name in COMBINED_FX_FLIP:
        assert np.min(np.abs(a[wrong_fx])) == pytest.approx(COMBINED_FX_FLIP[name], abs=0.01)
    else:
        assert not np.any(wrong_fx), name


def test_shipped_samples_pass_the_wild_file_curve_checks() -> None:
    for path in (SAMPLE_TIR_61, SAMPLE_TIR_52):
        check_curves(MagicFormula.from_tir(path), path.name)


def test_pac2002_and_mf50_use_the_mf52_equations(tmp_path: Path) -> None:
    """A PAC2002 or FITTYP 5 file with the MF 5.2 sample's coefficients gives exactly the
    MF 5.2 forces (tirenet evaluates the three with the same equations)."""
    text = SAMPLE_TIR_52.read_text(encoding="latin-1")
    lines = [ln for ln in text.splitlines()
             if not ln.strip().upper().startswith(("FITTYP", "PROPERTY_FILE_FORMAT"))]
    body = "\n".join(lines)
    pac = body.replace("[MODEL]", "[MODEL]\nPROPERTY_FILE_FORMAT = 'PAC2002'", 1)
    mf50 = body.replace("[MODEL]", "[MODEL]\nFITTYP = 5", 1)
    ref = MagicFormula.from_tir(SAMPLE_TIR_52)
    k = np.linspace(-0.5, 0.5, 21)[:, None]
    a = np.linspace(-0.3, 0.3, 13)[None, :]
    expected = ref.forces(k, a, 5000.0, camber=0.02)
    for text_, version in ((pac, "PAC2002"), (mf50, "5.0")):
        mf = MagicFormula.from_tir(write(tmp_path, text_, name=f"{version}.tir"))
        assert mf.version == version
        assert (mf.tir.fittyp is None) == (version == "PAC2002")
        got = mf.forces(k, a, 5000.0, camber=0.02)
        for name in ("fx", "fy", "mz"):
            np.testing.assert_array_equal(getattr(got, name), getattr(expected, name))


# ---- tolerant where harmless, strict where it matters -------------------------------------

def sample61_text() -> str:
    return SAMPLE_TIR_61.read_text(encoding="latin-1")


def write(tmp_path: Path, text: str, name: str = "t.tir", encoding: str = "latin-1") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding=encoding)
    return path


def test_unused_keys_with_bad_values_load_with_a_warning(tmp_path: Path) -> None:
    text = sample61_text().replace("[INERTIA]", "[INERTIA]\nROAD_INCREMENT =\nMASS2 = kg", 1)
    path = write(tmp_path, text)
    with pytest.warns(TirWarning) as record:
        tir = read_tir(path)
    messages = [str(w.message) for w in record]
    line = text.splitlines().index("ROAD_INCREMENT =") + 1
    assert any(f":{line}:" in m and "ROAD_INCREMENT" in m for m in messages)
    assert any("MASS2" in m and "'kg'" in m for m in messages)
    assert "ROAD_INCREMENT" not in tir.sections["INERTIA"]


def test_all_problems_are_reported_at_once(tmp_path: Path) -> None:
    text = (sample61_text().replace("PCX1 ", "PCX1 = 1.5x $", 1)
            .replace("PDX1 ", "PDX1 = nan $", 1).replace("PKY1 ", "PKY1 = $", 1))
    path = write(tmp_path, text)
    with pytest.raises(TirFormatError) as info:
        read_tir(path)
    keys = [p for _, p in info.value.problems]
    assert len(keys) == 3
    for key in ("PCX1", "PDX1", "PKY1"):
        assert key in str(info.value)
    assert all(line is not None for line, _ in info.value.problems)


def test_truncated_file_is_refused_unless_defaults_are_asked_for(tmp_path: Path) -> None:
    text = sample61_text()
    cut = text[: int(0.9 * len(text))]
    cut = cut[: cut.rfind("\n") + 1]
    path = write(tmp_path, cut)
    with pytest.raises(TirFormatError, match="missing MF 6.1 coefficient") as info:
        MagicFormula.from_tir(path)
    assert "allow_defaults" in str(info.value)
    with pytest.warns(TirDefaultWarning, match="taken as 0"):
        mf = MagicFormula.from_tir(path, allow_defaults=True)
    assert np.isfinite(mf.forces(-0.1, 0.05, 4000.0).mz)


@pytest.mark.parametrize("name, version", [
    ("projectchrono__chrono__pactest.tir", "PAC2002"),
    ("projectchrono__chrono__335_65R22_5_G275MSA_40psi.tir", "5.0"),
])
def test_truncated_pac2002_and_mf50_files_are_refused(shared_data: Path, tmp_path: Path,
                                                      name: str, version: str) -> None:
    text = (shared_data / "tir-wild" / name).read_text(encoding="latin-1")
    lines = text.splitlines()
    from tirenet.tire._mf_keys import REQUIRED
    # cut the file after its last core coefficient: what is lost is strictly required
    last = max(i for i, ln in enumerate(lines) if ln.split("=")[0].strip().upper() in REQUIRED)
    path = write(tmp_path, "\n".join(lines[: last + 1]) + "\n")
    with pytest.raises(TirFormatError, match=f"missing MF {version} coefficient") as info:
        MagicFormula.from_tir(path)
    assert "allow_defaults" in str(info.value)
    missing = info.value.problem.split("coefficient(s) ")[1].split(" (")[0].split(", ")
    from tirenet.tire._mf_keys import OPTIONAL_MF5
    assert missing and not set(missing) & OPTIONAL_MF5
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        mf = MagicFormula.from_tir(path, allow_defaults=True, check=False)
    assert mf.version == version


def test_optional_mf5_coefficients_default_with_a_warning(tmp_path: Path) -> None:
    text = SAMPLE_TIR_52.read_text(encoding="latin-1").splitlines()
    drop = ("RCX1", "QBZ10")
    kept = [ln for ln in text if ln.split("=")[0].strip().upper() not in drop]
    assert len(kept) == len(text) - 2
    path = write(tmp_path, "\n".join(kept) + "\n")
    with pytest.warns(TirDefaultWarning, match="taken as 0") as record:
        mf = MagicFormula.from_tir(path)          # no allow_defaults needed
    assert any("RCX1" in str(w.message) and "QBZ10" in str(w.message) for w in record)
    assert mf.coefficients["RCX1"] == 0.0 and mf.coefficients["QBZ10"] == 0.0


def test_constructor_reports_all_its_problems(tmp_path: Path) -> None:
    text = sample61_text().splitlines()
    out = []
    for line in text:
        key = line.split("=")[0].strip().upper()
        line = {"FNOMIN": "FNOMIN = -1", "UNLOADED_RADIUS": "UNLOADED_RADIUS = 0",
                "LFZO": "LFZO = 0"}.get(key, line)
        out.append(line)
    with pytest.raises(TirFormatError) as info:
        MagicFormula.from_tir(write(tmp_path, "\n".join(out) + "\n"))
    texts = [t for _, t in info.value.problems]
    assert len(texts) == 3
    for key in ("FNOMIN", "UNLOADED_RADIUS", "LFZO"):
        assert any(t.startswith(key + " must be > 0") for t in texts), texts


def test_plausibility_reports_all_its_errors(tmp_path: Path) -> None:
    text = sample61_text().splitlines()
    out = [{"NOMPRES": "NOMPRES = 0", "INFLPRES": "INFLPRES = -1"}.get(
        ln.split("=")[0].strip().upper(), ln) for ln in text]
    path = write(tmp_path, "\n".join(out) + "\n")
    with pytest.raises(TirFormatError) as info:
        MagicFormula.from_tir(path)
    texts = [t for _, t in info.value.problems]
    assert len(texts) == 2 and all(line is not None for line, _ in info.value.problems)
    assert any("NOMPRES = 0" in t for t in texts) and any("INFLPRES = -1" in t for t in texts)
    mf = MagicFormula.from_tir(path, check=False)
    assert [f.rule for f in check_plausibility(mf)] == ["positive", "positive"]


def test_missing_coefficient_and_plausibility_errors_are_reported_together(
        tmp_path: Path) -> None:
    """Audit of the .tir checks: PEX1 removed, PKY2 = 0 and NOMPRES = 0 reported only PEX1."""
    text = sample61_text().splitlines()
    out = []
    for line in text:
        key = line.split("=")[0].strip().upper()
        if key == "PEX1":
            continue
        out.append({"PKY2": "PKY2 = 0", "NOMPRES": "NOMPRES = 0"}.get(key, line))
    with pytest.raises(TirFormatError) as info:
        MagicFormula.from_tir(write(tmp_path, "\n".join(out) + "\n"))
    texts = [t for _, t in info.value.problems]
    assert len(texts) == 3, texts
    assert "PEX1" in texts[0] and "missing MF 6.1 coefficient" in texts[0]
    assert any(t.startswith("NOMPRES = 0 must be > 0") for t in texts)
    assert any(t.startswith("PKY2 = 0") for t in texts)


def test_missing_pky2_is_not_reported_as_pky2_zero(tmp_path: Path) -> None:
    text = [ln for ln in sample61_text().splitlines()
            if ln.split("=")[0].strip().upper() not in ("PKY2", "PEX1")]
    with pytest.raises(TirFormatError) as info:
        MagicFormula.from_tir(write(tmp_path, "\n".join(text) + "\n"))
    assert "PKY2 = 0" not in str(info.value) and "PKY2" in str(info.value)


@pytest.mark.parametrize("bad", ["null_path", "directory"])
def test_bad_paths(tmp_path: Path, bad: str) -> None:
    path = tmp_path / "a\0b.tir" if bad == "null_path" else tmp_path
    with pytest.raises(TirFormatError):
        read_tir(path)


@pytest.mark.parametrize("encoding", ["utf-8-sig", "utf-16"])
def test_bom_and_utf16_files_load(tmp_path: Path, encoding: str) -> None:
    path = write(tmp_path, sample61_text(), encoding=encoding)
    assert read_tir(path).sections == read_tir(SAMPLE_TIR_61).sections


def test_binary_file_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "b.tir"
    path.write_bytes(b"[MODEL]\nFITTYP = 61\x00\x01\x02\n")
    with pytest.raises(TirFormatError, match="null byte"):
        read_tir(path)


# ---- plausibility: one test per rule -------------------------------------------------------

def edited(tmp_path: Path, old: str, new: str, base: Path = SAMPLE_TIR_61) -> Path:
    text = base.read_text(encoding="latin-1")
    assert old in text, old
    return write(tmp_path, text.replace(old, new, 1))


def set_key(tmp_path: Path, key: str, value: str, base: Path = SAMPLE_TIR_61) -> Path:
    text = base.read_text(encoding="latin-1").splitlines()
    for i, line in enumerate(text):
        if line.strip().upper().startswith(key + " ") or line.strip().upper().startswith(key + "="):
            text[i] = f"{key} = {value}"
            return write(tmp_path, "\n".join(text) + "\n")
    raise AssertionError(key)


@pytest.mark.parametrize("key", ["NOMPRES", "INFLPRES", "VERTICAL_STIFFNESS"])
def test_rule_positive(tmp_path: Path, key: str) -> None:
    path = set_key(tmp_path, key, "0")
    with pytest.raises(TirFormatError, match=f"{key} = 0 must be > 0") as info:
        MagicFormula.from_tir(path)
    assert info.value.line is not None


def test_rule_positive_fnomin(tmp_path: Path) -> None:
    with pytest.raises(TirFormatError, match="FNOMIN must be > 0"):
        MagicFormula.from_tir(set_key(tmp_path, "FNOMIN", "-1"))


def test_rule_positive_is_a_warning_where_unused(tmp_path: Path) -> None:
    path = set_key(tmp_path, "VERTICAL_STIFFNESS", "0", base=SAMPLE_TIR_52)
    with pytest.warns(TirPlausibilityWarning, match="VERTICAL_STIFFNESS = 0"):
        mf = MagicFormula.from_tir(path)
    assert [f.rule for f in mf.findings] == ["positive"]


def test_rule_pky2(tmp_path: Path) -> None:
    with pytest.raises(TirFormatError, match="PKY2 = 0"):
        MagicFormula.from_tir(set_key(tmp_path, "PKY2", "0"))


def test_rule_slip_stiffness_sign(tmp_path: Path) -> None:
    # MFeval's FSAE_Defaults-like coefficients: Kxk changes sign below FZMAX
    path = set_key(tmp_path, "PKX2", "-30")
    with pytest.warns(TirPlausibilityWarning, match="slip stiffness Kxk changes sign"):
        mf = MagicFormula.from_tir(path)
    assert "slip_stiffness_sign" in {f.rule for f in mf.findings}


def test_rule_peak_friction(tmp_path: Path) -> None:
    path = set_key(tmp_path, "PDY1", "4.5")
    with pytest.warns(TirPlausibilityWarning, match=r"peak friction mu_y .*PDY1 = 4.5"):
        mf = MagicFormula.from_tir(path)
    assert PEAK_FRICTION_RANGE == (0.1, 3.0)
    assert {f.rule for f in mf.findings} == {"peak_friction"}


def test_rule_peak_friction_covers_the_camber_range(tmp_path: Path) -> None:
    # mu_y = PDY1*(1 - PDY3*gamma^2)*...: with PDY3 = -250 it is plausible at zero camber
    # and about 3.7 at CAMMAX = 0.105 rad; a check at zero camber only would miss it
    path = set_key(tmp_path, "PDY3", "-250")
    with pytest.warns(TirPlausibilityWarning, match=r"peak friction mu_y"):
        mf = MagicFormula.from_tir(path)
    assert {f.rule for f in mf.findings} == {"peak_friction"}
    assert mf.peak_friction(mf.fnomin_n, direction="y") < 3.0
    assert mf.peak_friction(mf.fnomin_n, direction="y", camber=0.105) > 3.0


def test_rule_finite(tmp_path: Path) -> None:
    # a huge exponent: finite coefficients, overflowing forces inside the ranges
    path = set_key(tmp_path, "PKX3", "900")
    with pytest.raises(TirFormatError, match="not finite"):
        MagicFormula.from_tir(path)


def test_rule_nonzero(tmp_path: Path) -> None:
    text = SAMPLE_TIR_61.read_text(encoding="latin-1").splitlines()
    out = []
    for line in text:
        key = line.split("=")[0].strip().upper()
        if key[:2] in ("PD", "PV") and key[2:3] in ("X", "Y"):
            line = f"{key} = 0"
        out.append(line)
    with pytest.raises(TirFormatError, match="zero everywhere"):
        MagicFormula.from_tir(write(tmp_path, "\n".join(out) + "\n"))


def test_shipped_files_are_plausible() -> None:
    for path in (SAMPLE_TIR_61, SAMPLE_TIR_52):
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            mf = MagicFormula.from_tir(path)
        assert mf.findings == ()
        assert check_plausibility(mf) == []


# ---- loads far outside the range ---------------------------------------------------------

@pytest.mark.parametrize("fz", [1e300, 1e12])
def test_extreme_load_is_refused(fz: float) -> None:
    mf = MagicFormula.from_tir(SAMPLE_TIR_61)
    with pytest.raises(ValueError, match="above the largest load accepted"):
        mf.forces(-0.1, 0.1, fz)


def test_largest_accepted_load_gives_finite_correctly_signed_fx() -> None:
    for path in (SAMPLE_TIR_61, SAMPLE_TIR_52):
        mf = MagicFormula.from_tir(path)
        fz = np.linspace(mf.fnomin_n, mf.max_load_n, 50)
        fx = mf.forces(-0.1, 0.0, fz).fx
        assert np.all(np.isfinite(fx)) and np.all(fx < 0)
        assert mf.max_load_n == pytest.approx(1.5 * mf.valid_ranges["fz"][1])


# ---- tokenizer ------------------------------------------------------------------------------

def timed_read(path: Path) -> float:
    start = time.perf_counter()
    try:
        read_tir(path)
    except TirFormatError:
        pass
    return time.perf_counter() - start


@pytest.mark.parametrize("line", [
    "PCX1 = " + "1" * 16000 + "x",
    "[" + " " * 20000 + "MODEL" + " " * 20000 + "]x",
    "[" + " " * 20000 + "A" + " " * 20000,
    "{" + "a " * 20000,
    "KEY" * 10000 + " = 1",
    "'" + "$" * 20000,
    "1 " * 20000 + "x",
    "=" * 30000,
])
def test_adversarial_lines_do_not_hang(tmp_path: Path, line: str) -> None:
    path = write(tmp_path, sample61_text() + line + "\n")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TirWarning)
        assert timed_read(path) < HANG_GUARD_S


_LINE_CHARS = st.sampled_from(list("abcXYZ019_ .+-eEdD=[]{}'\"$!\t%,;:") + ["\u00e9", "\u20ac"])


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                   HealthCheck.function_scoped_fixture])
@given(lines=st.lists(st.text(_LINE_CHARS, max_size=60), max_size=8))
def test_random_lines_give_a_file_or_a_tir_format_error(tmp_path: Path, lines: list[str]) -> None:
    path = write(tmp_path, sample61_text() + "\n".join(lines) + "\n", encoding="utf-8")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TirWarning)
        try:
            tir = read_tir(path)
        except TirFormatError as exc:
            assert str(path) in str(exc)
        else:
            assert tir.version == "6.1"


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                  HealthCheck.function_scoped_fixture])
@given(token=st.text(st.sampled_from(list("0123456789.eE+-d x ")), min_size=1000, max_size=20000),
       key=st.sampled_from(["PCX1", "UNUSED_KEY", "FNOMIN"]))
def test_long_tokens_are_fast(tmp_path: Path, token: str, key: str) -> None:
    path = write(tmp_path, sample61_text().replace("[INERTIA]", f"[INERTIA]\n{key} = {token}", 1))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TirWarning)
        assert timed_read(path) < HANG_GUARD_S


@given(number=st.floats(allow_nan=False, allow_infinity=False, width=64))
@settings(max_examples=200, deadline=None)
def test_numbers_round_trip(number: float) -> None:
    from tirenet.tire.tir import _number
    for text in (repr(number), f"{number:.17e}", f"{number:.17E}".replace("E", "D")):
        value, why = _number(text)
        assert why is None and value == number


# ---- the CLI ---------------------------------------------------------------------------------

def test_tire_info_prints_the_findings(shared_data: Path, capsys: pytest.CaptureFixture) -> None:
    from tirenet.cli import main
    path = shared_data / "tir-wild" / "projectchrono__chrono__Polaris_Pac02Tire.tir"
    assert main(["tire", "info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "PAC2002" in out and "1 finding(s)" in out
    assert "slip stiffness Kxk changes sign" in out and "PKX1" in out


def test_citybus_braking_force_never_flips_silently(shared_data: Path) -> None:
    """Audit of the .tir checks: with only the 1.5 FZMAX guard, CityBus had no finding yet gave
    Fx = +27984 N at slip ratio -0.1 and 100 kN (Kxk changes sign at 87.9 kN)."""
    path = shared_data / "tir-wild" / "projectchrono__chrono__CityBus_Pac02Tire.tir"
    with pytest.warns(TirPlausibilityWarning, match="changes sign at Fz = 87942 N"):
        mf = MagicFormula.from_tir(path)
    with pytest.raises(ValueError, match="slip stiffness Kxk"):
        mf.forces(-0.1, 0.0, 100000.0)
    assert mf.forces(-0.1, 0.0, 80000.0).fx < 0
    assert mf.valid_ranges["fz"][1] < mf.max_load_n < 1.5 * mf.valid_ranges["fz"][1]


def test_tire_info_prints_the_capped_load(shared_data: Path, capsys: pytest.CaptureFixture) -> None:
    from tirenet.cli import main
    path = shared_data / "tir-wild" / "projectchrono__chrono__HMMWV_Pac02Tire.tir"
    assert main(["tire", "info", str(path)]) == 0
    out = capsys.readouterr().out
    assert re.search(r"largest load accepted \[N\] +51086 \(the file's slip stiffness Kxk", out)
    assert main(["tire", "info", str(SAMPLE_TIR_61)]) == 0
    assert re.search(r"largest load accepted \[N\] +27000 \(max_load_factor times FZMAX\)",
                     capsys.readouterr().out)


def test_tire_info_refuses_a_template_with_a_message(shared_data: Path,
                                                     capsys: pytest.CaptureFixture) -> None:
    from tirenet.cli import main
    path = shared_data / "tir-wild" / next(n for n in REFUSED if "template" in n.lower())
    assert main(["tire", "info", str(path)]) == 2
    err = capsys.readouterr().err
    assert "PKY2 = 0" in err and "Traceback" not in err


# ---- extreme inputs: a finite result or a ValueError, never a NaN or a numpy warning -------

_EXTREME = st.one_of(st.floats(-1e300, 1e300), st.sampled_from([0.0, 1e-300, -1e-300, 1e300]))


@settings(max_examples=300, deadline=None)
@given(kappa=_EXTREME, alpha=st.floats(-1.5707, 1.5707), camber=_EXTREME,
       fz=st.one_of(st.floats(1e-300, 1e5), st.sampled_from([1e-300, 1e12, 1e300])),
       which=st.sampled_from([0, 1]))
def test_extreme_inputs_give_finite_results_or_a_value_error(
        kappa: float, alpha: float, camber: float, fz: float, which: int) -> None:
    mf = _EXTREME_MODELS[which]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        try:
            r = mf.forces(kappa, alpha, fz, camber=camber)
        except ValueError as exc:
            assert "MagicFormula" in str(exc) or "fz" in str(exc) or "slip_angle" in str(exc)
        else:
            assert np.isfinite(r.fx) and np.isfinite(r.fy) and np.isfinite(r.mz)


_EXTREME_MODELS = [MagicFormula.from_tir(SAMPLE_TIR_61), MagicFormula.from_tir(SAMPLE_TIR_52)]


def test_slip_ratio_1e300_is_finite() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = _EXTREME_MODELS[0].forces(1e300, 0.1, 4000.0)
    assert np.isfinite(r.fx) and r.fx > 0


def test_with_scaling_recomputes_the_load_cap_when_lfzo_moves_it(shared_data):
    """LFZO moves the load where Kxk changes sign: a scaled copy must not keep the old cap."""
    path = shared_data / "tir-wild" / "projectchrono__chrono__HMMWV_Pac02Tire.tir"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        mf = MagicFormula.from_tir(path)
    scaled = mf.with_scaling(LFZO=0.8)
    assert scaled.max_load_n < mf.max_load_n
    assert scaled.slip_stiffness(scaled.max_load_n) > 0
    loads = np.linspace(scaled.fnomin_n, 0.98 * scaled.max_load_n, 40)
    assert np.all(scaled.forces(-0.1, 0.0, loads).fx < 0)
    with pytest.raises(ValueError, match="Kxk"):
        scaled.forces(-0.1, 0.0, 1.01 * scaled.max_load_n)
    # a factor that does not move it keeps the cap (and costs no search)
    assert mf.with_scaling(LKY=0.9).max_load_n == mf.max_load_n
